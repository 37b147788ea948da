"""Where would a fast multipole summation pay? One matrix-free translation product of the iterative
solver (``scatter._translation_kernels.translate``: every pair's ``S_jl b_l``, O(M^2 N^2)) against one
call of pyfmmlib's 2D Helmholtz FMM (``hfmm2dparttarg``, FMMLIB2D) in the proxy-circle form such a
product would take: ``P`` equivalent charges on a circle in each cylinder and ``P`` check points around
each (``P = 32`` for order ``N = 7``: the representation's aliasing error on the nearest neighbour's
check circle is about ``(0.3 / 0.7)^32 ~ 1e-12`` at spacing 1 m), so ``M P`` sources and targets.
The FMM's conversions (coefficients to charges, check values to local coefficients by FFT, the self
term) are O(M P N) and left out: the figure is a lower bound on the FMM product's cost.

Same lattice as ``bench_iterative.py`` (rigid r = 0.3 m, spacing 1 m, 1 kHz, order 7), one thread
each, both in this process (ratios measured in one run). Needs ``pip install pyfmmlib`` (not a
dependency: the solver does not use it, see docs/benchmarks.md).

    python benchmarks/bench_fmm.py [--sizes 300 1000 3000]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _machine import best_time, describe  # noqa: E402

ORDER, PROXY = 7, 32


def case(m: int, iprecs=(1, 2)) -> dict:
    import pyfmmlib

    from scatter._translation_kernels import translate
    from scatter.iterative import _pair_hankels

    k = 2 * np.pi * 1000.0 / 1531.0
    side = int(np.ceil(np.sqrt(m)))
    x = np.arange(side) * 1.0
    centers = np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)[:m]
    h01 = _pair_hankels(centers, k)
    rng = np.random.default_rng(0)
    b = rng.standard_normal((m, 2 * ORDER + 1)) + 1j * rng.standard_normal((m, 2 * ORDER + 1))
    translate(centers, h01, k, ORDER, b, False, ORDER)  # compiled before timing
    row = dict(
        M=m, proxy_points=m * PROXY, direct_s=best_time(lambda: translate(centers, h01, k, ORDER, b, False, ORDER), 2)
    )
    ang = 2 * np.pi * np.arange(PROXY) / PROXY
    ring = 0.3 * np.stack([np.cos(ang), np.sin(ang)])
    src = np.ascontiguousarray((centers.T[:, :, None] + ring[:, None, :]).reshape(2, -1))
    trg = np.ascontiguousarray((centers.T[:, :, None] + 1.0001 * ring[:, None, :]).reshape(2, -1))
    q = rng.standard_normal(src.shape[1]) + 0j
    n = trg.shape[1]
    for iprec in iprecs:

        def fmm():
            return pyfmmlib.hfmm2dparttarg(
                iprec, k, src, 1, q, 0, q, src, 0, 0, 0, n, trg, 1, np.zeros(n, complex), 0,
                np.zeros((2, n), complex), 0, np.zeros((3, n), complex),
            )  # fmt: skip

        row[f"fmm_iprec{iprec}_s"] = best_time(fmm, 2)
    return row


def main(argv=None) -> pd.DataFrame | None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[300, 1000, 3000])
    args = ap.parse_args(argv)
    try:
        import pyfmmlib  # noqa: F401
    except ImportError:
        print("pyfmmlib is not installed (pip install pyfmmlib): bench_fmm skipped")
        return None
    print(f"machine: {describe()}")
    rows = []
    for m in args.sizes:
        rows.append(case(m))
        print(rows[-1], flush=True)
    table = pd.DataFrame(rows)
    table["direct / fmm (iprec 1)"] = table.direct_s / table.fmm_iprec1_s
    print("\n" + table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return table


if __name__ == "__main__":
    main()
