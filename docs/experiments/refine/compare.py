"""Random shooting's plan refined by 10 Adam steps through the AEM (``--refine 10``) against none, paired
runs on validation layouts (docs/experiments/refine/results.md).

    python docs/experiments/refine/compare.py    # reads r0.csv and r10.csv beside it
"""

from pathlib import Path

import pandas as pd

from studies.intervals import ratio_interval

HERE = Path(__file__).resolve().parent
KEY = ["config", "task", "training_seed", "seed"]


def main() -> None:
    a, b = pd.read_csv(HERE / "r0.csv"), pd.read_csv(HERE / "r10.csv")
    pairs = a[KEY + ["metric"]].merge(b[KEY + ["metric"]], on=KEY, suffixes=("_r0", "_r10"))
    pairs["ratio"] = pairs.metric_r10 / pairs.metric_r0
    print(pairs.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for task, g in pairs.groupby("task"):
        # the table's interval (studies.intervals): training seeds x runs, paired by seed and run; the
        # 6 pairs are 3 training seeds x 2 layouts, not 6 independent draws
        grid = g.pivot_table(index="training_seed", columns="seed", values=["metric_r10", "metric_r0"])
        iv = ratio_interval(grid["metric_r10"].to_numpy(), grid["metric_r0"].to_numpy())
        print(
            f"{task}: mean r10 / mean r0 {iv.ratio:.3f}, 95 % interval [{iv.low:.3f}, {iv.high:.3f}] "
            f"({iv.seeds} training seeds x {iv.runs} layouts, studies.intervals.ratio_interval)"
        )
    print(
        f"planning time per action: {a.plan_s_per_action.mean():.3f} s (r0), {b.plan_s_per_action.mean():.3f} s (r10)"
    )


if __name__ == "__main__":
    main()
