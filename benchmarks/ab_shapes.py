"""A/B of the shape T-matrix against an earlier commit, in one process, the two interleaved.

Run: ``python benchmarks/ab_shapes.py REV [--repeat N] [--out FILE]``. ``scatter/boundary_integral.py``
and ``scatter/bessel.py`` are read from ``git show REV:...`` and loaded beside the checked-out
package (the rest of ``scatter`` is the checkout's own: valid where a change touched only those two
files). Each case of :func:`bench_shapes.t_matrix_table` is computed by the old and the new module
call by call, caches cleared before each, ``N`` times; the figures are each side's fastest and their
ratio, so that the machine's drift (a shared host) falls on both alike. ``|dT|`` is the largest entry
of the two T-matrices' difference over the largest entry.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _machine import describe, report, revision  # noqa: E402
from bench_shapes import cases, clear_caches  # noqa: E402

from scatter import boundary_integral as new  # noqa: E402


def _old_modules(rev: str, folder: Path):
    """``scatter.boundary_integral`` and ``scatter.bessel`` at ``rev``, loaded as
    ``scatter._ab_boundary_integral`` (which imports ``scatter._ab_bessel``)."""

    def show(path):
        return subprocess.run(
            ["git", "show", f"{rev}:{path}"], cwd=HERE, capture_output=True, text=True, check=True
        ).stdout

    files = {
        "_ab_bessel": show("scatter/bessel.py"),
        "_ab_boundary_integral": show("scatter/boundary_integral.py").replace(
            "from .bessel import", "from ._ab_bessel import"
        ),
    }
    mods = {}
    for name, text in files.items():
        path = folder / f"{name}.py"
        path.write_text(text)
        spec = importlib.util.spec_from_file_location(f"scatter.{name}", path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[f"scatter.{name}"] = mod
        spec.loader.exec_module(mod)
        mods[name] = mod
    return mods["_ab_boundary_integral"]


def _timed(mod, curve, kind, k, interior):
    clear_caches(mod)
    t = time.perf_counter()
    tm = mod.shape_t_matrix(curve, kind, k, interior=interior)
    return time.perf_counter() - t, tm


def main(argv=None):
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("rev", help="the earlier commit")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out", type=Path, default=None, help="also write the report to this file")
    args = ap.parse_args(argv)
    lines = [
        f"A/B of the shape T-matrix: scatter.boundary_integral and scatter.bessel at {args.rev} against {revision()}",
        f"machine: {describe()}; interleaved call by call, best of {args.repeat} each, caches cleared before every call;",
        "defaults (tol 1e-10), unit circumradius; penetrable: interior sound speed 1032 m/s, equal densities.",
        "",
    ]
    ratios, worst, diff = [], 0.0, 0.0
    with tempfile.TemporaryDirectory() as tmp:
        old = _old_modules(args.rev, Path(tmp))
        for name, curve, ka, kind, k, interior in cases():
            t_old, t_new = [], []
            for _ in range(args.repeat):
                secs, tm_old = _timed(old, curve, kind, k, interior)
                t_old.append(secs)
                secs, tm_new = _timed(new, curve, kind, k, interior)
                t_new.append(secs)
            d = float(np.abs(tm_old.t - tm_new.t).max() / np.abs(tm_old.t).max())
            a, b = min(t_old), min(t_new)
            ratios.append(a / b)
            worst, diff = max(worst, b), max(diff, d)
            lines.append(
                f"{name:17s} {kind:10s} {ka:4.0f}  nodes {tm_old.nodes:4d} -> {tm_new.nodes:4d}  "
                f"{a:.4f} -> {b:.4f} s  x{a / b:.2f}  |dT| {d:.1e}"
            )
    r = np.array(ratios)
    lines.append(
        f"speed-up min {r.min():.2f}, median {np.median(r):.2f}, max {r.max():.2f}; slowest new {worst:.3f} s; "
        f"largest |dT| {diff:.1e}"
    )
    report(lines, args.out)


if __name__ == "__main__":
    main()
