"""The MPC table of the pairs models against the shipped models' re-based table, paired.

Both tables ran the protocol's 12 test layouts x 3 training seeds (the same layouts, the same
training-seed index; a ``--new`` table of fewer layouts is paired with the same layouts of
``--shipped``); per cell and method the ratio of means new / shipped with its 95 % interval
(``studies.intervals.ratio_interval``: layouts by bootstrap, seeds by Student's t), and each one's
ratio to the reference optimum (the same reference in both).

    python docs/experiments/relational/mpc_compare.py --new mpc/table1.csv \\
        --shipped docs/results/table1_quick_12layouts_rebased/table1.csv > mpc_compare.txt
    python docs/experiments/relational/mpc_compare.py \\
        --new docs/results/table1_quick_12layouts_descent/table1.csv \\
        --shipped docs/results/table1_quick_12layouts_rebased/table1.csv > mpc_compare_shipped.txt
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from studies.intervals import ratio_interval


def grid(df: pd.DataFrame):
    return df.pivot(index="training_seed", columns="seed", values="metric").sort_index().to_numpy()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--new", type=Path, required=True)
    p.add_argument("--shipped", type=Path, required=True)
    args = p.parse_args()
    new, old = pd.read_csv(args.new), pd.read_csv(args.shipped)
    rows = []
    for (config, task, method), g in new[new.method.isin(["aem", "node"])].groupby(["config", "task", "method"]):
        o = old[(old.config == config) & (old.task == task) & (old.method == method) & old.seed.isin(g.seed)]
        opt = float(new[(new.config == config) & (new.task == task) & (new.method == "optimum")].metric.iloc[0])
        ri = ratio_interval(grid(g), grid(o))
        rows.append(
            dict(
                config=config,
                task=task,
                method=method,
                shipped_over_opt=f"{o.metric.mean() / opt:.2f}",
                pairs_descent_over_opt=f"{g.metric.mean() / opt:.2f}",
                new_over_shipped=f"{ri.ratio:.2f} [{ri.low:.2f}, {ri.high:.2f}]",
                runs=f"{g.training_seed.nunique()} x {g.seed.nunique()}",
            )
        )
    print("MPC in the FDTD, 12 test layouts x 3 training seeds: the pairs + descent models against the shipped")
    print("(travel-hold, cylinders) ones; ratios to the reference optimum (suppress: lower is better), and the")
    print("paired ratio of means new / shipped with its 95 % interval.")
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
