"""Where the iterative solver's time goes: cProfile of solve + TSCS + full gradient on the lattice of
``bench_iterative.py`` (kernels compiled on a small case first), the 14 costliest functions.

    python benchmarks/profile_iterative.py [--m 1000]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import describe  # noqa: E402

import scatter  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--m", type=int, default=1000, help="cylinders on the lattice")
    m = ap.parse_args(argv).m
    print(f"machine: {describe()}")
    side = int(np.ceil(np.sqrt(m)))
    x = np.arange(side) * 1.0
    centers = np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)[:m]
    src, medium = scatter.PlaneWave(), scatter.Medium(1531.0, 1000.0)
    small = scatter.Cylinders(centers[:4], 0.3, "rigid")
    scatter.tscs_gradient(scatter.solve(small, src, 1000.0, medium, order=7, method="iterative"))
    cyl = scatter.Cylinders(centers, 0.3, "rigid")
    profile = cProfile.Profile()
    profile.enable()
    t = time.perf_counter()
    sol = scatter.solve(cyl, src, 1000.0, medium, order=7, method="iterative")
    sol.tscs()
    t1 = time.perf_counter()
    scatter.tscs_gradient(sol)
    t2 = time.perf_counter()
    profile.disable()
    print(f"M = {m}: solve + TSCS {t1 - t:.2f} s, gradient {t2 - t1:.2f} s, iterations {sol.iterations}")
    pstats.Stats(profile, stream=sys.stdout).sort_stats("tottime").print_stats(14)


if __name__ == "__main__":
    main()
