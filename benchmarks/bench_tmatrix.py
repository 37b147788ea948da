"""T-matrix speed: the 100-cylinder lattice (M = 100, order 7), and a scaling table.

Run: ``make bench`` (or ``python benchmarks/bench_tmatrix.py [--repeat N]``). Every figure is the
best of N repeats measured in this run; ratios are taken between figures of this run only.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import describe  # noqa: E402

import scatter  # noqa: E402

MEDIUM = scatter.Medium(1531.0, 1000.0)
FREQ = 1000.0


def lattice(m: int) -> scatter.Cylinders:
    side = int(round(np.sqrt(m)))
    x = np.arange(side) * 1.0
    centers = np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)[:m]
    return scatter.Cylinders(centers, 0.3, "rigid")


def best(fun, repeat):
    """Fastest of ``repeat`` calls and that call's result."""
    runs = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fun()
        runs.append((time.perf_counter() - t, out))
    return min(runs, key=lambda r: r[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    src = scatter.PlaneWave()
    print(f"machine: {describe()}")

    cyl = lattice(100)
    t_solve, sol = best(lambda: (lambda s: (s, s.tscs()))(scatter.solve(cyl, src, FREQ, MEDIUM, order=7)), args.repeat)
    t_grad, _ = best(lambda: scatter.tscs_and_gradient(cyl, src, FREQ, MEDIUM, order=7), args.repeat)
    unknowns = int(np.sum(2 * sol[0].orders + 1))
    print(f"\nM = 100 rigid r = 0.3 lattice, plane wave, f = 1 kHz, order 7 ({unknowns} unknowns)")
    print(f"  solve + TSCS:              {t_solve:.3f} s   (goal < 0.5 s)")
    print(f"  TSCS + full gradient:      {t_grad:.3f} s   ({3 * len(cyl)} parameters)")
    print(f"  gradient / solve ratio:    {t_grad / t_solve:.2f}     (goal < 1.5)")

    rows = []
    for m in (1, 4, 16, 64, 256):
        cyl = lattice(m)
        reps = args.repeat if m < 256 else max(1, args.repeat // 2)
        t_total, sol = best(lambda: scatter.solve(cyl, src, FREQ, MEDIUM, order=7), reps)
        t_g, _ = best(lambda: scatter.tscs_gradient(sol), reps)
        rows.append(
            dict(
                M=m,
                unknowns=int(np.sum(2 * sol.orders + 1)),
                assembly_s=sol.timings["assembly"],
                solve_s=sol.timings["solve"],
                gradient_s=t_g,
                total_solve_s=t_total,
            )
        )
    table = pd.DataFrame(rows)
    print("\nScaling (rigid lattice, spacing 1 m, order 7); gradient = TSCS + adjoint + all 3M derivatives")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4f}"))
    return table


if __name__ == "__main__":
    main()
