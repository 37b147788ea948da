"""Does the goal search exploit the model's errors? The search on one model against the search on the
three training seeds' models together (their mean, or the pessimistic one: the worst member per
layout), from test layouts 0-5, scored by the T-matrix (hand experiment, the offline proxy of
docs/experiments/goal_search/offline.py).

    python docs/experiments/descent/ensemble.py --models ../descent/models --config P2 --out ensemble_P2.csv
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
import torch

import control
from control.gbo import LayoutObjective
from control.goal import GoalSearch
from learning.checkpoints import load_model
from studies.table1 import optimum_layout

TASKS = ("suppress", "focus")


class Ensemble:
    """The members' predictions combined per layout: ``mean``, or ``worst`` (the largest E_sc and the
    smallest E_focus of the members: a goal must look good to every seed)."""

    def __init__(self, members, reduce: str):
        self.members, self.reduce = members, reduce
        self.reference_energy = float(np.mean([float(m.reference_energy) for m in members]))

    def predict(self, observation, robot_state, actions, t0=0.0, cold=False):
        p = np.stack([np.asarray(m.predict(observation, robot_state, actions, t0=t0, cold=cold)) for m in self.members])
        if self.reduce == "mean":
            return p.mean(axis=0)
        return np.stack([p[:, :, 0].max(axis=0), p[:, :, 1].min(axis=0)], axis=1)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--models", type=Path, required=True)
    p.add_argument("--config", required=True)
    p.add_argument("--model", default="aem")
    p.add_argument("--layouts", type=int, default=6)
    p.add_argument("--optima", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    torch.set_num_threads(1)
    manifest = json.loads((args.models / "MANIFEST.json").read_text())["models"]
    files = sorted(
        args.models / e["file"] for e in manifest.values() if e["config"] == args.config and e["model"] == args.model
    )
    members = [load_model(f, config=args.config) for f in files]
    robot = control.Robot(args.config)
    rows = []
    for task_name in TASKS:
        task = control.get_task(task_name)
        obj = LayoutObjective(robot, task_name)
        t_opt = obj.value(optimum_layout(args.optima, args.config, task_name))
        for variant, model in [
            ("seed0", members[0]),
            ("mean", Ensemble(members, "mean")),
            ("worst", Ensemble(members, "worst")),
        ]:
            for k in range(args.layouts):
                d0 = robot.config.initial_state(k, "test")
                rng = np.random.default_rng([k, 0, TASKS.index(task_name)])  # offline.py's draws for seed 0
                with torch.no_grad():
                    path = GoalSearch(samples=256).path(model, task, robot, rng, model.reference_energy, d0, 15)
                rows.append(
                    dict(
                        config=args.config,
                        task=task_name,
                        variant=variant,
                        layout=k,
                        true_over_opt=obj.value(path[-1]) / t_opt,
                        moves=len(path) - 1,
                    )
                )
            df = pd.DataFrame(rows)
            print(
                task_name,
                variant,
                f"{df[(df.task == task_name) & (df.variant == variant)].true_over_opt.mean():.2f}",
                flush=True,
            )
    pd.DataFrame(rows).to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
