"""Paired summary of an active-rounds run's ``scores.csv``: each variant against the shipped model.

Per (config, task, model): the geometric mean over training seeds and validation layouts of the final
layout's value over the optimum's, and each variant's paired ratio to the shipped model's (same
seed, layout and task) with a +-2 standard-error interval on the mean log ratio (pairs treated as
independent). Focusing: above 1 is better; suppression: below 1 is better.

    python docs/experiments/active_rounds/summarize.py p2_scores.csv > p2_summary.txt
"""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd


def main():
    d = pd.read_csv(sys.argv[1])
    if "config" not in d:
        d["config"] = "P2"
    d["log"] = np.log(d.true_over_opt)
    keys = ["config", "task", "model"]
    print("geometric mean of the final layout's value over the optimum's:")
    print(d.groupby([*keys, "variant"]).log.mean().apply(np.exp).unstack("variant").round(3).to_string())
    p = d.pivot_table(index=[*keys, "training_seed", "layout"], columns="variant", values="log")
    print("\npaired ratio to the shipped model [+-2 SE], n pairs:")
    for v in [c for c in p.columns if c != "shipped"]:
        for key, x in (p[v] - p["shipped"]).groupby(keys):
            x = x.dropna()
            se = x.std(ddof=1) / np.sqrt(len(x))
            print(
                f"{' '.join(key):22s} {v:11s} {np.exp(x.mean()):.2f} [{np.exp(x.mean() - 2 * se):.2f}, "
                f"{np.exp(x.mean() + 2 * se):.2f}]  n={len(x)}"
            )


if __name__ == "__main__":
    main()
