"""The learning curve's table and figure: the proxy's ratio to the optimum against the FDTD episodes.

Inputs: one goal-search proxy CSV per descent budget (docs/experiments/goal_search/offline.py on the
models of ``run.py``, and on the shipped models for the full 192-episode set), as ``BUDGET=CSV``;
and the descent chains' own curve (docs/experiments/descent/search_curve.csv: the best layout the
task's chains measured after the set's first N episodes, its T-matrix value over the optimum's).
The x axis is the FDTD episodes behind one trained model: its seed's 48 travel-hold episodes plus
the b descent episodes. The model-free search is read at the same count of the descent set's
episodes (48 + b: the chains' best after that many; the curve's last point at or before it, 192
where the set ends sooner: then the search had fewer episodes than the models, which the comparison
favours).

Per cell, model and budget: the mean over training seeds x start layouts with its 95 % interval
(``studies.intervals.ratio_interval``: layouts by bootstrap, seeds by Student's t), and the paired
ratio to budget 0 (the same starts and draws: offline.py seeds its generator by layout, training
seed and task).

    python docs/experiments/learning_curve/summary.py 0=proxy_b0.csv 48=proxy_b48.csv 96=proxy_b96.csv \\
        192=../relational/proxy_pairs.csv --search ../descent/search_curve.csv \\
        --figure learning_curve.png > summary.txt
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from studies.intervals import ratio_interval
from studies.table1 import _QUICK

TRAVEL_HOLD = _QUICK["data"]["episodes"]  # each training seed's own travel-hold set: the recipe's, one owner
MODELS = {"aem": "AEM", "node": "NODE"}


def grid(df: pd.DataFrame) -> np.ndarray:
    """(seeds, layouts) of true_over_opt."""
    return df.pivot(index="training_seed", columns="layout", values="true_over_opt").to_numpy()


def search_at(curve: pd.DataFrame, config: str, task: str, episodes: int) -> tuple[float, int]:
    """The chains' best T-matrix ratio after ``episodes`` of the descent set (or its last point) -> (ratio, N)."""
    c = curve[(curve.config == config) & (curve.task == task)].sort_values("episodes")
    c = c[c.episodes <= episodes]
    last = c.iloc[-1]
    return float(last.tmatrix_over_opt), int(last.episodes)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("proxies", nargs="+", help="BUDGET=CSV, one per descent budget (0 = travel-hold alone)")
    p.add_argument("--search", type=Path, required=True, help="descent/search_curve.csv")
    p.add_argument("--figure", type=Path)
    args = p.parse_args()
    sets = {}
    for item in args.proxies:
        budget, _, path = item.partition("=")
        if not path or not budget.isdigit():
            raise SystemExit(f"expected BUDGET=CSV (e.g. 96=proxy_b96.csv); got {item!r}")
        sets[int(budget)] = pd.read_csv(path)
    budgets = sorted(sets)
    if budgets[0] != 0:
        raise SystemExit("the curve's paired ratios need budget 0 (the travel-hold set alone)")
    curve = pd.read_csv(args.search)
    rows = []
    for (config, task, model), base in sets[0].groupby(["config", "task", "model"]):
        for b in budgets:
            df = sets[b]
            df = df[(df.config == config) & (df.task == task) & (df.model == model) & df.layout.isin(base.layout)]
            mean = ratio_interval(grid(df), 1.0)
            paired = ratio_interval(grid(df), grid(base))
            found, at = search_at(curve, config, task, TRAVEL_HOLD + b)
            rows.append(
                dict(
                    config=config,
                    task=task,
                    model=model,
                    descent=b,
                    fdtd_episodes=TRAVEL_HOLD + b,
                    mean=mean.ratio,
                    low=mean.low,
                    high=mean.high,
                    over_b0=paired.ratio,
                    over_b0_low=paired.low,
                    over_b0_high=paired.high,
                    ranks_optimum=df.ranks_optimum.mean(),
                    search=found,
                    search_episodes=at,
                )
            )
    table = pd.DataFrame(rows)
    n_layouts, n_seeds = sets[0].layout.nunique(), sets[0].training_seed.nunique()
    print(f"The goal search on each model alone from {n_layouts} test layouts x {n_seeds} training seeds: its last")
    print("layout's T-matrix value over the reference optimum (suppress: lower is better; focus: higher), mean")
    print("and 95 % interval; over_b0: paired ratio to the same model trained on the travel-hold set alone;")
    print("ranks_optimum: share of (seed, layout) whose model predicts the optimum at least as good as its end")
    print("layout; search: the descent chains' best measured layout after search_episodes of the descent set.")
    with pd.option_context("display.width", 200, "display.float_format", "{:.2f}".format):
        print(table.to_string(index=False))
    if args.figure:
        figure(table, args.figure)


def figure(table: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    cells = table[["config", "task"]].drop_duplicates().sort_values(["task", "config"], ascending=[False, True])
    fig, axes = plt.subplots(1, len(cells), figsize=(3.6 * len(cells), 3.4), squeeze=False)
    for ax, (_, (config, task)) in zip(axes[0], cells.iterrows()):
        cell = table[(table.config == config) & (table.task == task)]
        for i, (model, label) in enumerate(MODELS.items()):
            m = cell[cell.model == model].sort_values("fdtd_episodes")
            x = m.fdtd_episodes + (i - 0.5) * 4  # side by side, not on top of each other
            ax.errorbar(
                x,
                m["mean"],
                yerr=[m["mean"] - m.low, m.high - m["mean"]],
                marker="o",
                capsize=3,
                label=f"{label} (goal search on the model)",
            )
        s = cell[cell.model == "aem"].sort_values("fdtd_episodes")  # at its own episodes (<= the models')
        ax.plot(s.search_episodes, s.search, "k--s", label="model-free search (descent chains' best)")
        ax.axhline(1.0, color="0.5", lw=0.8)
        goal = 1.5 if task == "suppress" else 0.85
        ax.axhline(goal, color="tab:red", lw=0.8, ls=":", label=f"goal ({goal}x)")
        if task == "suppress":
            ax.set_yscale("log")
            ax.yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            top = 1.15 * float(cell.high.max())
            ax.set_yticks([t for t in (1, 1.5, 2, 3, 5, 10, 20, 50) if t <= top])
            ax.set_ylim(min(0.8, 0.9 * float(cell.low.min())), top)
        ax.set_title(f"{config} {task}")
        ax.set_xlabel("FDTD episodes behind a model")
        ax.set_ylabel("T-matrix value / optimum")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


if __name__ == "__main__":
    main()
