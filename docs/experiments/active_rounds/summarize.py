"""Paired summary of an active-rounds run's ``scores.csv``: each variant against the shipped model.

Per (config, task, model): the geometric mean over training seeds and validation layouts of the final
layout's value over the optimum's, and each variant's paired ratio to the shipped model's (same
seed, layout and task) with a +-2 standard-error interval on the mean log ratio (pairs treated as
independent, which the layouts of one trained model are not), and the same ratio per training seed
(the spread that matters). Focusing: above 1 is better; suppression: below 1 is better.

    python docs/experiments/active_rounds/summarize.py p2_scores.csv > p2_summary.txt
    python docs/experiments/active_rounds/summarize.py ../goal_search/ablation.csv --baseline recipe
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd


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
    p = d.pivot_table(index=[*keys, "training_seed", "layout"], columns="variant", values="log")
    print(f"\npaired ratio to {args.baseline} [+-2 SE], n pairs; then per training seed:")
    for v in [c for c in p.columns if c != args.baseline]:
        for key, x in (p[v] - p[args.baseline]).groupby(keys):
            x = x.dropna()
            se = x.std(ddof=1) / np.sqrt(len(x))
            seeds = x.groupby("training_seed").mean().apply(np.exp)
            print(
                f"{' '.join(key):22s} {v:11s} {np.exp(x.mean()):.2f} [{np.exp(x.mean() - 2 * se):.2f}, "
                f"{np.exp(x.mean() + 2 * se):.2f}]  n={len(x)}  seeds: {' '.join(f'{r:.2f}' for r in seeds)}"
            )


if __name__ == "__main__":
    main()
