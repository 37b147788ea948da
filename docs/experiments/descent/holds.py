"""Where the descent data go: the share of measured holds near the optimum, and the search's best by budget.

For each descent dataset (``--data`` folders, one per configuration) and each task of its chains:
every measured hold (``learning.datasets.read_holds``: the task's signal over the hold's last actions
in the FDTD), its ratio to the cell's reference optimum held static in the FDTD at the same
resolution (``metric_fdtd`` of ``studies/references/optima_quick.csv``), and

- the share of holds within 1.5x of the suppression optimum (``E_sc <= 1.5 opt``), at or above
  0.85x of the focus optimum (``E_focus >= 0.85 opt``), and within 2x / at or above 0.5x (the old
  coverage measure of docs/experiments/goal_search/data_coverage.py);
- the model-free search alone: the best layout the task's chains measured after the first N episodes
  of the dataset (the FDTD budget), its measured value and its T-matrix value (``LayoutObjective``)
  over the optimum's (``--budgets``).

With ``--travel-hold`` folders (the shipped recipe's datasets) the same shares of their holds (the
mean signal 20 actions into each still stretch, as data_coverage.py reads them), for comparison.

    python docs/experiments/descent/holds.py --data ../descent/data/{P2,P4,F2}/descent100 \\
        --travel-hold ../descent/data/{P2,P4,F2}/seed{0,1,2} > holds.txt
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

import control
from control.gbo import LayoutObjective
from learning.datasets import dataset_files, read_episode, read_holds
from studies.optimum import SHIPPED

SETTLED = 20  # actions into a travel-hold still stretch (docs/experiments/goal_search/data_coverage.py)


def descent_holds(folder: Path) -> pd.DataFrame:
    rows = []
    for shard in dataset_files(folder):
        with h5py.File(shard) as f:
            episodes = sorted(int(k.split("_")[1]) for k in f.keys())
        for e in episodes:
            h = read_holds(shard, e)
            for i in range(len(h["values"])):
                rows.append(
                    dict(
                        episode=e,
                        task=h["chain"]["task"],
                        value=float(h["values"][i]),
                        kind=h["kinds"][i],
                        state=h["states"][i],
                    )
                )
    return pd.DataFrame(rows).sort_values(["episode"], kind="stable").reset_index(drop=True)


def travel_holds(folder: Path) -> np.ndarray:
    out = []
    for shard in dataset_files(folder):
        with h5py.File(shard) as f:
            names = list(f.keys())
        for name in names:
            ep = read_episode(shard, int(name.split("_")[1]))
            still, run = np.all(ep["actions"] == 0.0, axis=1), 0
            for i, s in enumerate(still):
                run = run + 1 if s else 0
                if run == SETTLED:
                    out.append([ep["E_sc"][i].mean(), ep["E_focus"][i].mean()])
    return np.array(out)


def shares(values, opt, task) -> dict:
    r = np.asarray(values) / opt
    if task == "suppress":
        return {"near (<=1.5x)": np.mean(r <= 1.5), "old (<=2x)": np.mean(r <= 2.0), "best/opt": r.min()}
    return {"near (>=0.85x)": np.mean(r >= 0.85), "old (>=0.5x)": np.mean(r >= 0.5), "best/opt": r.max()}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", nargs="+", type=Path, required=True)
    p.add_argument("--travel-hold", nargs="*", type=Path, default=[])
    p.add_argument("--reference", type=Path, default=SHIPPED)
    p.add_argument("--budgets", nargs="+", type=int, default=[24, 48, 96, 144, 192])
    p.add_argument("--out", type=Path, default=None, help="CSV of the budget curve")
    args = p.parse_args()
    ref = pd.read_csv(args.reference).set_index(["config", "task"])
    curve = []
    print("descent holds: share near the optimum (FDTD values over the optimum held static in the FDTD)")
    for folder in args.data:
        spec = json.loads((folder / "dataset.json").read_text())
        config = spec["config"]
        holds = descent_holds(folder)
        for task, g in holds.groupby("task"):
            opt = ref.loc[(config, task), "metric_fdtd"]
            s = shares(g.value, opt, task)
            print(f"{config} {task:8s} holds {len(g):5d}  " + "  ".join(f"{k} {v:.3f}" for k, v in s.items()))
            objective = LayoutObjective(control.Robot(config), task)
            sense = control.get_task(task).sense
            t_opt = ref.loc[(config, task), "metric_tmatrix"]
            for budget in args.budgets:
                seen = g[g.episode < budget]
                if seen.empty:
                    continue
                best = seen.loc[(-sense * seen.value).idxmin()]
                curve.append(
                    dict(
                        config=config,
                        task=task,
                        episodes=budget,
                        holds=len(seen),
                        measured_over_opt=best.value / opt,
                        tmatrix_over_opt=objective.value(best.state) / t_opt,
                        state=" ".join(repr(float(v)) for v in best.state),
                    )
                )
    if args.travel_hold:
        print("travel-hold holds (20 actions into each still stretch)")
        by_config = {}
        for folder in args.travel_hold:
            config = json.loads((folder / "dataset.json").read_text())["config"]
            by_config.setdefault(config, []).append(travel_holds(folder))
        for config, parts in by_config.items():
            h = np.vstack(parts)
            for task, column in (("suppress", 0), ("focus", 1)):
                s = shares(h[:, column], ref.loc[(config, task), "metric_fdtd"], task)
                print(f"{config} {task:8s} holds {len(h):5d}  " + "  ".join(f"{k} {v:.3f}" for k, v in s.items()))
    curve = pd.DataFrame(curve)
    print("the model-free search alone: its best measured layout after N episodes, over the optimum")
    print(curve.drop(columns="state").to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    if args.out:
        curve.to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
