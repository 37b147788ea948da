"""Is MPC's gap to the GBO optimum the model's or the goal search's? (hand experiment)

For every cell of the comparison table and every shipped quick model (3 training seeds, AEM and
NODE), the model's steady prediction at rest (the goal search's score, ``GoalSearch.steady_values``)
is compared with the T-matrix value (``control.gbo.LayoutObjective.value``, the truth the landscape
study uses) at

- the GBO optimum of the cell (best of 12 starts; its layout from the table run's file),
- the layout each of the model's MPC runs ended at (test layouts 0-2 of the 3-layout table),
- ``--samples`` feasible layouts uniform in the bounds (``np.random.default_rng(0)``, the same for every model).

Printed per cell and model (mean over training seeds): the share of the uniform samples the model
predicts better than the optimum (0: the model ranks the optimum first), the same share by the truth,
the truth at the model's best-predicted sample over the truth's best sample and over the optimum
(what a search of that many samples can find through this model), and the model's predicted value at
its own end layouts over its prediction at the optimum (below 1 for suppression: the model prefers
where it ended, i.e. the model, not the search, keeps MPC from the optimum), the truth there over the
optimum, and the model's calibration (its prediction in Pa^2 m^2 over the truth) at the optimum and
at its end layouts.

    python docs/experiments/goal_search/run.py ../table3s/runs --samples 1024 > out.txt
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

import control
from control.gbo import LayoutObjective
from control.goal import GoalSearch
from learning.checkpoints import load_model
from studies.table1 import optimum_layout

CONFIGS, TASKS, MODELS = ("P1", "P2", "P4", "F2"), ("suppress", "focus"), ("aem", "node")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", type=Path, help="the runs/ folder of a table1 study (3 test layouts)")
    p.add_argument("--models", type=Path, default=Path("studies/checkpoints/quick"))
    p.add_argument("--samples", type=int, default=1024)
    p.add_argument("--layouts", type=int, default=3)
    args = p.parse_args()
    torch.set_num_threads(1)
    manifest = json.loads((args.models / "MANIFEST.json").read_text())["models"]
    search = GoalSearch()
    obs = {"image": np.zeros((3, 64, 64), np.float32)}  # unused by a cold prediction
    print(
        "cell       model  P(pred<opt)  P(true<opt)  true@predbest/truebest  true@predbest/opt  "
        "pred(end)/pred(opt)  true(end)/opt  pred/true@opt  pred/true@end"
    )
    for cfg in CONFIGS:
        robot = control.Robot(cfg)
        rng = np.random.default_rng(0)
        samples = search.layouts(robot, rng, args.samples)
        for task_name in TASKS:
            task = control.get_task(task_name)
            obj = LayoutObjective(robot, task_name)
            d_opt = optimum_layout(args.runs, cfg, task_name)
            truth = np.array([obj.value(d) for d in samples])
            t_opt = obj.value(d_opt)
            lower = lambda v: task.objective(np.asarray(v))  # noqa: E731  (lower is better)
            for name in MODELS:
                rows = []
                for entry in sorted(
                    (e for e in manifest.values() if e.get("config") == cfg and e.get("model") == name),
                    key=lambda e: int(e["training_seed"]),
                ):
                    model = load_model(args.models / entry["file"], config=cfg)
                    ends = [
                        np.array(
                            json.loads(
                                (
                                    args.runs / f"{cfg}_{task_name}_{name}_t{entry['training_seed']}_{k:02d}.json"
                                ).read_text()
                            )["states"][-1]
                        )
                        for k in range(args.layouts)
                    ]
                    states = np.vstack([d_opt[None], np.array(ends), samples])
                    with torch.no_grad():
                        pred = search.steady_values(
                            model, obs, states, 0.0, task.channel, float(model.reference_energy), robot
                        )
                    p_opt, p_end, p_s = pred[0], pred[1 : 1 + len(ends)], pred[1 + len(ends) :]
                    t_end = np.array([obj.value(d) for d in ends])
                    best = int(np.argmin(lower(p_s)))
                    rows.append(
                        [
                            np.mean(lower(p_s) < lower(p_opt)),
                            np.mean(lower(truth) < lower(t_opt)),
                            truth[best] / truth[int(np.argmin(lower(truth)))],
                            truth[best] / t_opt,
                            np.mean(p_end) / p_opt,
                            np.mean(t_end) / t_opt,
                            p_opt * float(model.reference_energy) / t_opt,
                            np.mean(p_end * float(model.reference_energy) / t_end),
                        ]
                    )
                r = np.mean(rows, axis=0)
                print(
                    f"{cfg} {task_name:8s} {name:5s}  {r[0]:11.3f}  {r[1]:11.3f}  {r[2]:22.2f}  {r[3]:17.2f}  "
                    f"{r[4]:19.2f}  {r[5]:13.2f}  {r[6]:13.2f}  {r[7]:13.2f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
