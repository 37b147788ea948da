"""The learning curve and the goals of issue 28 from the experiment's files (prints; writes the figure).

Inputs: the offline goal-search proxy (docs/experiments/goal_search/offline.py: the search on a model
alone from test layouts, its last layout's T-matrix value over the reference optimum's) of the
shipped models (travel-hold data alone) and of the models trained on travel-hold plus descent data;
the model-free search's best layout by budget (holds.py). Per cell and model: the mean ratio over
the training seeds x layouts with its 95 % interval (``studies.intervals.ratio_interval``: layouts
by bootstrap, seeds by Student's t), the paired ratio descent / shipped, and the share of (seed,
layout) pairs whose model ranks the optimum at least level with its search's end layout.

    python docs/experiments/descent/summary.py --shipped proxy_shipped.csv --descent proxy_descent.csv \\
        --search search_curve.csv --figure learning_curve.png > summary.txt
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from studies.intervals import ratio_interval  # noqa: E402

TRAVEL_HOLD_EPISODES = 3 * 48  # the three seeds' travel-hold datasets of a configuration


def grid(df: pd.DataFrame) -> np.ndarray:
    """(seeds, layouts) of true_over_opt."""
    return df.pivot(index="training_seed", columns="layout", values="true_over_opt").to_numpy()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--shipped", type=Path, required=True)
    p.add_argument("--descent", type=Path, required=True)
    p.add_argument("--descent-episodes", type=int, default=192)
    p.add_argument("--search", type=Path, required=True)
    p.add_argument("--figure", type=Path, default=None)
    args = p.parse_args()
    shipped, descent = pd.read_csv(args.shipped), pd.read_csv(args.descent)
    search = pd.read_csv(args.search)
    rows = []
    for (config, task, model), new in descent.groupby(["config", "task", "model"]):
        old = shipped[(shipped.config == config) & (shipped.task == task) & (shipped.model == model)]
        a, b = grid(new), grid(old)
        ri_new, ri_old = ratio_interval(a, 1.0), ratio_interval(b, 1.0)
        paired = ratio_interval(a, b)
        rows.append(
            dict(
                config=config,
                task=task,
                model=model,
                shipped=f"{ri_old.ratio:.2f} [{ri_old.low:.2f}, {ri_old.high:.2f}]",
                descent=f"{ri_new.ratio:.2f} [{ri_new.low:.2f}, {ri_new.high:.2f}]",
                descent_over_shipped=f"{paired.ratio:.2f} [{paired.low:.2f}, {paired.high:.2f}]",
                ranks_opt_shipped=f"{old.ranks_optimum.mean():.2f}",
                ranks_opt_descent=f"{new.ranks_optimum.mean():.2f}",
                pred_at_opt_shipped=f"{old.pred_opt_over_true_opt.median():.2f}",
                pred_at_opt_descent=f"{new.pred_opt_over_true_opt.median():.2f}",
                _new=ri_new,
                _old=ri_old,
            )
        )
    table = pd.DataFrame(rows)
    n_layouts, n_seeds = descent.layout.nunique(), descent.training_seed.nunique()
    print(
        f"The goal search on each model alone from {n_layouts} test layouts ({n_seeds} training seeds), its last layout's"
    )
    print("T-matrix value over the reference optimum (suppress: lower is better; focus: higher), 95 % intervals;")
    print(
        "ranks_opt: share of (seed, layout) pairs whose model predicts the optimum at least as good as its end layout;"
    )
    print("pred_at_opt: the model's median prediction at the optimum over the truth there.")
    print(table.drop(columns=["_new", "_old"]).to_string(index=False))
    pairs = table.groupby(["config", "task", "model"]).apply(
        lambda g: float(g.ranks_opt_descent.astype(float).iloc[0]) >= 0.5, include_groups=False
    )
    print(f"(cell, model) pairs whose model ranks the optimum level in most pairs: {int(pairs.sum())} of {len(pairs)}")
    print()
    print("The model-free search alone (descent chains, measured in the FDTD): its best layout's T-matrix value")
    print("over the optimum's after N episodes of the descent dataset (both tasks' chains share them)")
    print(search.drop(columns="state").to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    if args.figure:
        cells = sorted(table[["config", "task"]].drop_duplicates().itertuples(index=False))
        fig, axes = plt.subplots(2, len(cells) // 2, figsize=(4 * len(cells) // 2, 7), squeeze=False)
        x0, x1 = TRAVEL_HOLD_EPISODES, TRAVEL_HOLD_EPISODES + args.descent_episodes
        for ax, (config, task) in zip(axes.T.ravel(), cells):
            for model, colour, dx in (("aem", "C0", -4), ("node", "C1", 4)):
                r = table[(table.config == config) & (table.task == task) & (table.model == model)]
                if r.empty:
                    continue
                r = r.iloc[0]
                for x, ri in ((x0, r._old), (x1, r._new)):
                    ax.errorbar(
                        x + dx, ri.ratio, [[ri.ratio - ri.low], [ri.high - ri.ratio]], fmt="o", color=colour, capsize=3
                    )
                ax.plot(
                    [x0 + dx, x1 + dx],
                    [r._old.ratio, r._new.ratio],
                    color=colour,
                    label=f"{model.upper()}-search (proxy)",
                )
            s = search[(search.config == config) & (search.task == task)]
            ax.plot(s.episodes, s.tmatrix_over_opt, "k--s", ms=4, label="model-free search alone")
            ax.axhline(1.0, color="0.5", lw=0.8)
            ax.axhline(1.5 if task == "suppress" else 0.85, color="g", lw=0.8, ls=":", label="goal")
            if task == "suppress":
                ax.set_yscale("log")
            ax.set_title(f"{config} {task}")
            ax.set_xlabel("FDTD episodes (200 actions each)")
            ax.set_ylabel("T-matrix value / optimum")
        axes[0, 0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(args.figure, dpi=110)


if __name__ == "__main__":
    main()
