"""The goal search's own ceiling: ``control.GoalSearch.path`` on the exact steady landscape.

The shipped goal search (256 layouts a search, half of them Gaussian about the current layout with
a fixed spread of 0.125 x the bounds' width, 5 % margin), run with ``control.SteadyOracle`` (the
T-matrix steady value) in place of a learned model: what the planner reaches when its model is
perfect. No FDTD, no receding horizon, no transit (the offline proxy of docs/experiments/goal_search,
which follows MPC's outcome to 0.76-1.27x on the shipped models). Variants: ``shipped`` (the spread
fixed) and ``adaptive`` (``adapt=True``: halved after a search that takes no goal, doubled after one
that does, between 0.01 and 0.125). The same draws for both variants (paired).

    python docs/experiments/oracle_search/run.py --stream validation --layouts 6 --out validation.csv

Writes one CSV row per (config, task, variant, start layout): ``value`` (the final layout's T-matrix
value, Pa^2 m^2), ``start_value``, ``moves``, ``solves``, ``state``; resumable (rows already in
``--out`` are kept). ``summary.py`` divides by the reference optimum.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

import control

VARIANTS = {"shipped": dict(), "adaptive": dict(adapt=True)}
TASKS = ("suppress", "focus")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--configs", nargs="+", default=["P1", "P2", "P4", "F2"])
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    p.add_argument("--variants", nargs="+", default=list(VARIANTS))
    p.add_argument("--stream", default="validation")
    p.add_argument("--layouts", type=int, default=6)
    p.add_argument("--first", type=int, default=0, help="first start layout")
    p.add_argument("--searches", type=int, default=15)
    p.add_argument("--samples", type=int, default=256)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    done = pd.read_csv(args.out) if args.out.exists() else pd.DataFrame()
    rows = done.to_dict("records")
    key = {(r["config"], r["task"], r["variant"], int(r["layout"])) for r in rows}
    for config in args.configs:
        oracle = control.SteadyOracle(config, reference_energy=1.0)  # the margin is relative: no scale needed
        robot = oracle.robot
        for task_name in args.tasks:
            task = control.get_task(task_name)
            for k in range(args.first, args.first + args.layouts):
                d0 = robot.config.initial_state(k, args.stream)
                for variant in args.variants:
                    if (config, task_name, variant, k) in key:
                        continue
                    search = control.GoalSearch(samples=args.samples, **VARIANTS[variant])
                    rng = np.random.default_rng([k, TASKS.index(task_name), 7])  # the same draws per variant
                    before = oracle.solves
                    path = search.path(oracle, task, robot, rng, 1.0, d0, args.searches)
                    values = oracle.steady(path)[:, task.channel]
                    rows.append(
                        dict(
                            config=config,
                            task=task_name,
                            variant=variant,
                            stream=args.stream,
                            layout=k,
                            start_value=float(values[0]),
                            value=float(values[-1]),
                            moves=len(path) - 1,
                            solves=oracle.solves - before,
                            spread_end=search.spread,
                            state=" ".join(repr(float(v)) for v in path[-1]),
                        )
                    )
                    pd.DataFrame(rows).to_csv(args.out, index=False)
                    print(
                        config, task_name, variant, k, f"{values[0]:.4g} -> {values[-1]:.4g}", len(path) - 1, flush=True
                    )


if __name__ == "__main__":
    main()
