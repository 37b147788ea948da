"""The relational robot encoder against the Deep Sets one, on the same data, scored by the proxy.

Inputs: the offline goal-search proxy (docs/experiments/goal_search/offline.py: the search on a model
alone from test layouts, its last layout's T-matrix value over the reference optimum's) of three
model sets trained on the same data: the shipped models (travel-hold data, ``cylinders`` encoder),
the descent experiment's (travel-hold plus descent data, ``cylinders``) and this experiment's
(travel-hold plus descent data, ``pairs``). The same start layouts and draws (offline.py seeds its
generator by layout, training seed and task), so the ratios are paired. Per cell and model: the mean
over training seeds x layouts with its 95 % interval (``studies.intervals.ratio_interval``), the
paired ratio pairs / cylinders, and the share of (seed, layout) pairs that rank the optimum at least
level with the search's end layout.

    python docs/experiments/relational/summary.py --shipped ../descent/proxy_shipped.csv \\
        --cylinders ../descent/proxy_descent.csv --pairs proxy_pairs.csv > summary.txt
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from studies.intervals import ratio_interval


def grid(df: pd.DataFrame):
    """(seeds, layouts) of true_over_opt."""
    return df.pivot(index="training_seed", columns="layout", values="true_over_opt").to_numpy()


def fmt(ri) -> str:
    return f"{ri.ratio:.2f} [{ri.low:.2f}, {ri.high:.2f}]"


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--shipped", type=Path, required=True)
    p.add_argument("--cylinders", type=Path, required=True)
    p.add_argument("--pairs", type=Path, required=True)
    args = p.parse_args()
    sets = {k: pd.read_csv(getattr(args, k)) for k in ("shipped", "cylinders", "pairs")}
    rows = []
    for (config, task, model), new in sets["pairs"].groupby(["config", "task", "model"]):
        pick = {
            k: df[(df.config == config) & (df.task == task) & (df.model == model) & df.layout.isin(new.layout)]
            for k, df in sets.items()
        }
        row = dict(config=config, task=task, model=model)
        for k, df in pick.items():
            row[k] = fmt(ratio_interval(grid(df), 1.0))
        row["pairs_over_cylinders"] = fmt(ratio_interval(grid(pick["pairs"]), grid(pick["cylinders"])))
        for k in ("cylinders", "pairs"):
            row[f"ranks_opt_{k}"] = f"{pick[k].ranks_optimum.mean():.2f}"
            row[f"pred_at_opt_{k}"] = f"{pick[k].pred_opt_over_true_opt.median():.2f}"
        rows.append(row)
    table = pd.DataFrame(rows)
    n_layouts, n_seeds = sets["pairs"].layout.nunique(), sets["pairs"].training_seed.nunique()
    print(f"The goal search on each model alone from {n_layouts} test layouts x {n_seeds} training seeds: its last")
    print("layout's T-matrix value over the reference optimum (suppress: lower is better; focus: higher), 95 %")
    print("intervals. shipped: travel-hold data, cylinders encoder; cylinders: + descent data, cylinders encoder;")
    print("pairs: + descent data, pairs encoder. ranks_opt: share of (seed, layout) pairs whose model predicts")
    print("the optimum at least as good as its end layout; pred_at_opt: median prediction at the optimum / truth.")
    print(table.to_string(index=False))


if __name__ == "__main__":
    main()
