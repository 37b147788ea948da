"""Random shooting's plan refined by 10 Adam steps through the AEM (``--refine 10``) against none, paired
runs on validation layouts (docs/experiments/refine/results.md).

    python docs/experiments/refine/compare.py    # reads r0.csv and r10.csv beside it
"""

from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
KEY = ["config", "task", "training_seed", "seed"]


def main() -> None:
    a, b = pd.read_csv(HERE / "r0.csv"), pd.read_csv(HERE / "r10.csv")
    pairs = a[KEY + ["metric"]].merge(b[KEY + ["metric"]], on=KEY, suffixes=("_r0", "_r10"))
    pairs["ratio"] = pairs.metric_r10 / pairs.metric_r0
    print(pairs.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for task, g in pairs.groupby("task"):
        r = np.log(g.ratio)
        half = 2.571 * r.std(ddof=1) / np.sqrt(len(r))  # Student's t, 5 degrees of freedom, 95 %
        lo, hi = np.exp(r.mean() - half), np.exp(r.mean() + half)
        print(
            f"{task}: geometric mean of r10 / r0 {np.exp(r.mean()):.3f}, 95 % interval [{lo:.3f}, {hi:.3f}], n {len(r)}"
        )
    print(
        f"planning time per action: {a.plan_s_per_action.mean():.3f} s (r0), {b.plan_s_per_action.mean():.3f} s (r10)"
    )


if __name__ == "__main__":
    main()
