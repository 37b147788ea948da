"""Paired summary of an active-rounds run's ``scores.csv``: each variant against the shipped model.

Per (config, task, model): the geometric mean over training seeds and validation layouts of the final
layout's value over the optimum's, and each variant's paired ratio to the shipped model's (same
seed, layout and task) as a ratio of means with the table's 95 % interval
(``studies.intervals.ratio_interval``: training seeds by Student's t, layouts by bootstrap, paired by
seed and layout), and the same ratio per training seed. Focusing: above 1 is better; suppression:
below 1 is better.

    python docs/experiments/active_rounds/summarize.py p2_scores.csv > p2_summary.txt
    python docs/experiments/active_rounds/summarize.py ../goal_search/ablation.csv --baseline recipe
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

from studies.intervals import ratio_interval


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("scores")
    p.add_argument("--baseline", default="shipped", help="the variant the others are paired with")
    args = p.parse_args()
    d = pd.read_csv(args.scores)
    if "config" not in d:
        d["config"] = "P2"
    d["log"] = np.log(d.true_over_opt)
    keys = ["config", "task", "model"]
    print("geometric mean of the final layout's value over the optimum's:")
    print(d.groupby([*keys, "variant"]).log.mean().apply(np.exp).unstack("variant").round(3).to_string())
    variants = sorted(set(d.variant) - {args.baseline})
    print(f"\nratio of means to {args.baseline} [95 %], training seeds x layouts; then per training seed:")
    for key, g in d.groupby(keys):
        p = g.pivot_table(index=["training_seed", "layout"], columns="variant", values="true_over_opt")
        for v in variants:
            if v not in p:
                continue
            x = p[[v, args.baseline]].dropna()
            a = x[v].unstack("layout").dropna(axis=1)  # (seeds, layouts) of the pairs both hold
            b = x[args.baseline].unstack("layout")[a.columns]
            iv = ratio_interval(a.to_numpy(), b.to_numpy())
            seeds = a.mean(axis=1) / b.mean(axis=1)
            print(
                f"{' '.join(key):22s} {v:11s} {iv.text()}  {iv.seeds} seeds x {iv.runs} layouts  "
                f"seeds: {' '.join(f'{r:.2f}' for r in seeds)}"
            )


if __name__ == "__main__":
    main()
