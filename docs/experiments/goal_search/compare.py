"""The offline goal search (``offline.py``) against the MPC runs of the same models and layouts.

Per (cell, model), the mean over training seeds and test layouts 0-2 of the offline search's final
layout (T-matrix value over the optimum's) beside MPC's steady-state metric over the optimum's (the
FDTD, the 3-layout table's ``table1.csv``), and Spearman's rank correlation of the two over the
(cell, model) pairs of each task: does the proxy order models as MPC does?

    python docs/experiments/goal_search/compare.py shipped.csv docs/results/table1_quick_3layouts/table1.csv
"""

from __future__ import annotations

import sys

import pandas as pd
from scipy.stats import spearmanr


def main():
    offline = pd.read_csv(sys.argv[1])
    table = pd.read_csv(sys.argv[2])
    opt = table[table.method == "optimum"].set_index(["config", "task"]).metric
    mpc = table[table.method.isin(["aem", "node"])].copy()
    mpc["mpc_over_opt"] = mpc.metric / [opt[c, t] for c, t in zip(mpc.config, mpc.task)]
    mpc = mpc.groupby(["config", "task", "method"]).mpc_over_opt.mean().rename_axis(["config", "task", "model"])
    off = offline.groupby(["config", "task", "model"])[["true_over_opt", "start_over_opt", "moves"]].mean()
    both = off.join(mpc, how="inner")
    print(both.round(2).to_string())
    dev = both.true_over_opt / both.mpc_over_opt
    print(f"proxy / MPC per (cell, model): {dev.min():.2f} to {dev.max():.2f}")
    runs = table[table.method.isin(["aem", "node"])].run_wall_s
    print(f"an MPC run in the FDTD: {runs.mean():.0f} s mean, {runs.median():.0f} s median over {len(runs)} runs")
    for task, g in both.groupby(level="task"):
        rho = spearmanr(g.true_over_opt, g.mpc_over_opt).statistic
        print(f"{task}: Spearman(offline, MPC) = {rho:.2f} over {len(g)} (cell, model) pairs")


if __name__ == "__main__":
    main()
