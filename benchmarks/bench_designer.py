"""A designer's first call: solve + TSCS + full gradient of a large lattice with the library's defaults.

Rigid cylinders r = 0.3 m on a square lattice of pitch 1 m, a plane wave at 1 kHz, called as a new
user would: ``scatter.tscs_gradient(scatter.solve(cyl, src, 1000.0, medium))``, no order, no
method, no options (issue 29): what ``scatter.tscs_and_gradient(cyl, src, 1000.0, medium)`` does,
in two steps so that the solution's method, product and GMRES iterations can be read. Each size
runs in a fresh process (its peak resident memory, ``ru_maxrss``, is
its own, and the compiled kernels' first-call compilation is counted: a designer pays it), under a
wall-clock limit; a size that does not finish, or that fails (a ``MemoryError``, a GMRES that stops
short), is reported as such with its message. The figures are from one run of this script.

    python benchmarks/bench_designer.py [--sizes 100 300 1000 3000 10000 30000] [--limit-s 3600] [--write docs/benchmarks.md]

``--write`` replaces the table between the markers ``<!-- bench_designer -->`` and
``<!-- /bench_designer -->`` of that file with this run's (with the machine, the commit and the date).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _machine import describe  # noqa: E402

_CASE = r"""
import json, resource, sys, time
t0 = time.perf_counter()
import numpy as np
import scatter
m = int(sys.argv[1])
side = int(np.ceil(np.sqrt(m)))
x = np.arange(side) * 1.0
centers = np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)[:m]
cyl = scatter.Cylinders(centers, 0.3, "rigid")
src, medium = scatter.PlaneWave(), scatter.Medium(1531.0, 1000.0)
t = time.perf_counter()
sol = scatter.solve(cyl, src, 1000.0, medium)
sigma, dc, dr = scatter.tscs_gradient(sol)
total = time.perf_counter() - t
system = sol.system
from scatter.iterative import PRODUCTS  # after the timing: loaded by the solve where it runs GMRES
PRODUCT_NAMES = {cls: name for name, cls in PRODUCTS.items()}
orders = system.orders
its = sol.iterations or {}
print(json.dumps(dict(M=m, status="ok", total_s=total, import_and_setup_s=t - t0, tscs_m=sigma,
                      order_min=int(orders.min()), order_max=int(orders.max()), unknowns=int(system.flat.size),
                      method=system.method, product=(PRODUCT_NAMES[type(system.product)] if system.method == "iterative"
                                                     else ""),
                      iterations=its.get("solve"), adjoint_iterations=its.get("adjoint 1"),
                      timings=system.timings,
                      peak_rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)))
"""


def run_case(m: int, limit_s: float) -> dict:
    argv = [sys.executable, "-c", _CASE, str(m)]
    start = time.perf_counter()
    try:
        out = subprocess.run(argv, capture_output=True, text=True, timeout=limit_s)
    except subprocess.TimeoutExpired:
        return dict(M=m, status=f"not finished in {limit_s:.0f} s", total_s=float("nan"))
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["(no message)"])[-1]
        return dict(M=m, status=f"failed: {last[:160]}", total_s=time.perf_counter() - start)
    return json.loads(out.stdout.strip().splitlines()[-1])


def markdown(table: pd.DataFrame, machine: str) -> str:
    from common.provenance import commit

    head, dirty = commit()
    lines = [
        f"Written by `python benchmarks/bench_designer.py` at commit `{head[:7]}`{' (uncommitted changes)' if dirty else ''} "
        f"on {time.strftime('%Y-%m-%d')} ({machine}); one process per size, the library's defaults "
        "(`scatter.tscs_gradient(scatter.solve(cyl, src, 1000.0, medium))`, which is "
        "`scatter.tscs_and_gradient(cyl, src, 1000.0, medium)`), compilation included.",
        "",
        "| M | status | method | product | orders | unknowns | GMRES iterations (solve / adjoint) "
        "| solve + TSCS + gradient (s) | peak memory (GB) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in table.to_dict("records"):
        orders = "" if pd.isna(r.get("order_min")) else f"{int(r['order_min'])}-{int(r['order_max'])}"
        unknowns = "" if pd.isna(r.get("unknowns")) else f"{int(r['unknowns']):,}"
        mem = "" if pd.isna(r.get("peak_rss_gb")) else f"{r['peak_rss_gb']:.2f}"
        total = "" if pd.isna(r.get("total_s")) else f"{r['total_s']:.1f}"
        its = "" if pd.isna(r.get("iterations")) else f"{int(r['iterations'])} / {int(r['adjoint_iterations'])}"
        method = "" if pd.isna(r.get("method")) else r["method"]
        product = "" if pd.isna(r.get("product")) else r["product"]
        lines.append(
            f"| {r['M']:,} | {r['status']} | {method} | {product} | {orders} | {unknowns} | {its} | {total} | {mem} |"
        )
    return "\n".join(lines)


def write_into(path: Path, block: str) -> None:
    text = path.read_text()
    start, end = "<!-- bench_designer -->", "<!-- /bench_designer -->"
    if start not in text or end not in text:
        raise ValueError(f"{path} has no {start} ... {end} markers to write the table between")
    before, rest = text.split(start, 1)
    _, after = rest.split(end, 1)
    path.write_text(f"{before}{start}\n{block}\n{end}{after}")


def main(argv=None) -> pd.DataFrame:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000, 3000, 10000, 30000])
    ap.add_argument("--limit-s", type=float, default=3600.0, help="wall-clock limit of each size's process")
    ap.add_argument("--write", type=Path, default=None, help="a markdown file with bench_designer markers")
    args = ap.parse_args(argv)
    machine = describe()
    print(f"machine: {machine}")
    rows = []
    for m in args.sizes:
        rows.append(run_case(m, args.limit_s))
        print(json.dumps(rows[-1]), flush=True)
    table = pd.DataFrame(rows)
    block = markdown(table, machine)
    print("\n" + block)
    if args.write:
        write_into(args.write, block)
    return table


if __name__ == "__main__":
    main()
