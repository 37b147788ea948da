"""Dense LU against GMRES with the matrix-free product: time and peak memory as the array grows.

The case of ``bench_tmatrix.py`` scaled up: rigid cylinders r = 0.3 m on a square lattice of
spacing 1 m, a plane wave at 1 kHz, order 7 (15 unknowns per cylinder). Each (method, M) runs in
a fresh process, so its peak resident memory (``ru_maxrss``) is its own; the figures are from one
run of this script.

    python benchmarks/bench_iterative.py [--sizes 100 300 1000 3000] [--max-dense 1000] [--box 64] [--coarse auto]

``--box`` and ``--coarse`` are the iterative solver's preconditioner options (``scatter.iterative``:
cylinders per box; the coarse level's order, ``auto`` or ``none``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _machine import describe  # noqa: E402

_CASE = r"""
import json, resource, sys, time
import numpy as np
import scatter
m, method, box, coarse = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
box = box if box == "auto" else int(box)
coarse = None if coarse == "none" else coarse if coarse == "auto" else int(coarse)
options = dict(box=box, coarse=coarse) if method == "iterative" else {}
side = int(np.ceil(np.sqrt(m)))
x = np.arange(side) * 1.0
centers = np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)[:m]
cyl = scatter.Cylinders(centers, 0.3, "rigid")
src, medium = scatter.PlaneWave(), scatter.Medium(1531.0, 1000.0)
if method == "iterative":  # compile the kernels on a small case first: not part of the figure
    small = scatter.Cylinders(centers[:4], 0.3, "rigid")
    scatter.tscs_gradient(scatter.solve(small, src, 1000.0, medium, order=7, method=method))
t = time.perf_counter()
sol = scatter.solve(cyl, src, 1000.0, medium, order=7, method=method, **options)
sigma = sol.tscs()
t_solve = time.perf_counter() - t
t = time.perf_counter()
scatter.tscs_gradient(sol)
t_grad = time.perf_counter() - t
print(json.dumps(dict(M=m, method=method, unknowns=int(np.sum(2 * sol.orders + 1)), solve_tscs_s=t_solve,
                      gradient_s=t_grad, total_s=t_solve + t_grad, tscs_m=sigma,
                      iterations=None if sol.iterations is None else sol.iterations.get("solve"),
                      adjoint_iterations=None if sol.iterations is None else sol.iterations.get("adjoint 1"),
                      box=options.get("box"), coarse_order=getattr(getattr(sol.system, "coarse", None), "order", None),
                      peak_rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)))
"""


def run_case(m: int, method: str, box: int, coarse: str) -> dict:
    argv = [sys.executable, "-c", _CASE, str(m), method, str(box), coarse]
    out = subprocess.run(argv, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> pd.DataFrame:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000, 3000])
    ap.add_argument("--max-dense", type=int, default=1000, help="largest M the dense solver runs (3.6 GB at 1000)")
    ap.add_argument("--box", default="auto", help="cylinders per preconditioner box, or auto")
    ap.add_argument("--coarse", default="auto", help="the coarse level's order: auto, none or an integer")
    args = ap.parse_args(argv)
    print(f"machine: {describe()}")
    rows = []
    for m in args.sizes:
        for method in ("tmatrix", "iterative"):
            if method == "tmatrix" and m > args.max_dense:
                continue
            rows.append(run_case(m, method, args.box, args.coarse))
            print(json.dumps(rows[-1]), flush=True)
    table = pd.DataFrame(rows)
    dense = table[table.method == "tmatrix"].set_index("M")
    it = table[table.method == "iterative"].set_index("M")
    both = dense.index.intersection(it.index)
    if len(both):
        ratio = (dense.loc[both, "total_s"] / it.loc[both, "total_s"]).rename("dense / iterative time")
        print("\n" + ratio.to_string(float_format=lambda v: f"{v:.2f}"))
        agree = (abs(dense.loc[both, "tscs_m"] - it.loc[both, "tscs_m"]) / dense.loc[both, "tscs_m"]).rename(
            "TSCS rel. diff"
        )
        print(agree.to_string(float_format=lambda v: f"{v:.1e}"))
    print("\n" + table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return table


if __name__ == "__main__":
    main()
