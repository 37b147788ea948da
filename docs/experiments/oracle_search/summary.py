"""The goal search's ceiling per cell and variant: run.py's final values over the reference optimum.

python docs/experiments/oracle_search/summary.py validation.csv > validation_summary.txt
"""

from __future__ import annotations

import sys

import pandas as pd

from studies.optimum import SHIPPED


def main():
    runs = pd.read_csv(sys.argv[1])
    ref = pd.read_csv(sys.argv[2] if len(sys.argv) > 2 else SHIPPED).set_index(["config", "task"]).metric_tmatrix
    runs["over_opt"] = [v / ref[c, t] for c, t, v in zip(runs.config, runs.task, runs.value)]
    table = runs.pivot_table(
        index=["config", "task"], columns="variant", values="over_opt", aggfunc=["mean", "min", "max"]
    )
    moves = runs.pivot_table(index=["config", "task"], columns="variant", values="moves", aggfunc="mean")
    solves = runs.pivot_table(index=["config", "task"], columns="variant", values="solves", aggfunc="mean")
    print(f"the goal search on the exact steady landscape (control.SteadyOracle), {sys.argv[1]}: the last layout's")
    print("T-matrix value over the reference optimum (studies/references/optima_quick.csv), over the start layouts:")
    print("mean, min, max; then the mean moves and T-matrix solves per search run")
    print(table.to_string(float_format=lambda v: f"{v:.3f}"))
    print(moves.to_string(float_format=lambda v: f"{v:.1f}"))
    print(solves.to_string(float_format=lambda v: f"{v:.0f}"))
    print(f"runs per cell and variant: {runs.groupby(['config', 'task', 'variant']).size().min()}")


if __name__ == "__main__":
    main()
