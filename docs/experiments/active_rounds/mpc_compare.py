"""MPC in the FDTD with the fine-tuned AEM (``same_data1``) against the shipped AEM, paired runs on
P2's validation layouts 0-1 (focusing, 3 training seeds). The shipped AEM's runs are those of
``docs/experiments/refine/r0.csv`` (the same models, layouts and planner; the table's runs reproduce
to the last digit across commits).

    python docs/experiments/active_rounds/mpc_compare.py > mpc_compare.txt
"""

from pathlib import Path

import numpy as np
import pandas as pd

from studies.intervals import ratio_interval

HERE = Path(__file__).resolve().parent
KEY = ["config", "task", "training_seed", "seed"]


def main() -> None:
    base = pd.read_csv(HERE.parent / "refine" / "r0.csv")
    new = pd.read_csv(HERE / "mpc_same_data1.csv")
    new = new[new.method == "aem"]
    pairs = base[KEY + ["metric"]].merge(new[KEY + ["metric"]], on=KEY, suffixes=("_shipped", "_same_data1"))
    pairs["ratio"] = pairs.metric_same_data1 / pairs.metric_shipped
    print(pairs.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    proxy = pd.read_csv(HERE / "longer_scores.csv")
    proxy = proxy[(proxy.config == "P2") & (proxy.task == "focus") & proxy.layout.isin(pairs.seed)]
    pp = proxy.pivot_table(index=["training_seed", "layout"], columns="variant", values="true_over_opt")
    ratio = np.log(pp.same_data1 / pp.shipped)
    print(
        f"the proxy on the same {len(ratio)} pairs: geometric mean of same_data1 / shipped {np.exp(ratio.mean()):.3f}"
    )
    # the table's interval (studies.intervals): 3 training seeds x 2 layouts, paired by seed and layout
    grid = pairs.pivot_table(index="training_seed", columns="seed", values=["metric_same_data1", "metric_shipped"])
    iv = ratio_interval(grid["metric_same_data1"].to_numpy(), grid["metric_shipped"].to_numpy())
    print(
        f"focus: mean same_data1 / mean shipped {iv.ratio:.3f}, 95 % interval [{iv.low:.3f}, {iv.high:.3f}] "
        f"({iv.seeds} training seeds x {iv.runs} layouts, studies.intervals.ratio_interval)"
    )


if __name__ == "__main__":
    main()
