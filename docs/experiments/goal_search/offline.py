"""The goal search run on a model alone, scored by the T-matrix: a cheap proxy of MPC's outcome.

``control.GoalSearch`` without the environment: from a start layout, ``--searches`` times, the
model's cold steady prediction at rest (``GoalSearch.steady_values``) is taken at the current layout
and at ``--samples`` feasible layouts (half uniform in the bounds, half Gaussian about the current one,
the search's defaults), and the layout moves to the best one if it beats the current one by the
search's margin (5 %): ``control.GoalSearch.path``. (The outputs beside this script were written by
its own copy of that loop, at commit ``2b9a4c4``; rerun through ``path``, P1's 24 rows of
``shipped.csv`` came out identical.) No transit, no receding-horizon refinement, no FDTD: what is left is what the
model's landscape lets a search find. The final layout's T-matrix value (``LayoutObjective.value``)
is divided by the cell's GBO optimum (best of 12 starts, its layout read from a table run's
``optimum`` file).

    # the shipped models from test layouts 0-2 (checks the proxy against the 3-layout table's MPC runs)
    python docs/experiments/goal_search/offline.py --models studies/checkpoints/quick --stream test \\
        --optima docs/results/table1_quick_3layouts/table1.csv --out shipped.csv > shipped.txt
    # ablation variants from validation layouts (the tuning stream)
    python docs/experiments/goal_search/offline.py --ablation ../abl_run/out/training --configs P2 \\
        --variants recipe on_policy same_data --stream validation \\
        --optima docs/results/table1_quick_3layouts/table1.csv --out ablation.csv > ablation.txt

Writes one CSV row per (config, task, variant, model, training seed, start layout): ``true_over_opt``
(suppress: above 1 is worse; focus: below 1 is worse), ``pred_over_true`` at the final layout (the
model's calibration where its search ends), ``pred_opt_over_true_opt`` (its calibration at the optimum),
``ranks_optimum`` (whether it predicts the optimum at least as good as its final layout; columns added
at issue 28) and ``moves`` (the searches that moved).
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


def search(model, robot, task, d0, rng, searches: int, samples: int) -> tuple[np.ndarray, int]:
    """The goal search's sequence of moves on the model alone (``GoalSearch.path``) -> (final layout, moves)."""
    with torch.no_grad():
        path = GoalSearch(samples=samples).path(model, task, robot, rng, float(model.reference_energy), d0, searches)
    return path[-1], len(path) - 1


def models_of(args):
    """(config, variant, model name, training seed, path) of every model asked for."""
    if args.models:
        manifest = json.loads((args.models / "MANIFEST.json").read_text())["models"]
        for e in sorted(manifest.values(), key=lambda e: (e["config"], e["model"], int(e["training_seed"]))):
            if e["config"] in args.configs:
                yield e["config"], "shipped", e["model"], int(e["training_seed"]), args.models / e["file"]
    else:
        for cfg in args.configs:
            for variant in args.variants:
                for name in ("aem", "node"):
                    for run in sorted((args.ablation / cfg / variant / name).glob("seed*")):
                        if (run / "best.pt").exists():
                            yield cfg, variant, name, int(run.name[4:]), run / "best.pt"


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--models", type=Path, help="a models folder with MANIFEST.json")
    src.add_argument("--ablation", type=Path, help="an ablation study's training/ folder")
    p.add_argument("--variants", nargs="+", default=["recipe"])
    p.add_argument("--configs", nargs="+", default=["P1", "P2", "P4", "F2"])
    p.add_argument("--stream", default="validation")
    p.add_argument("--layouts", type=int, default=3, help="start layouts 0..N-1 of --stream")
    p.add_argument("--searches", type=int, default=15)
    p.add_argument("--samples", type=int, default=256)
    p.add_argument("--optima", type=Path, required=True, help="a table study's table1.csv, or its runs/ folder")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    torch.set_num_threads(1)
    rows, objectives, optima = [], {}, {}
    for cfg, variant, name, seed, path in models_of(args):
        robot = control.Robot(cfg)
        model = load_model(path, config=cfg)
        for task_name in TASKS:
            task = control.get_task(task_name)
            if (cfg, task_name) not in objectives:
                obj = LayoutObjective(robot, task_name)
                objectives[cfg, task_name] = obj
                optima[cfg, task_name] = obj.value(optimum_layout(args.optima, cfg, task_name))
            obj, t_opt = objectives[cfg, task_name], optima[cfg, task_name]
            for k in range(args.layouts):
                d0 = robot.config.initial_state(k, args.stream)
                rng = np.random.default_rng([k, seed, TASKS.index(task_name)])
                d, moves = search(model, robot, task, d0, rng, args.searches, args.samples)
                truth = obj.value(d)
                obs = {"image": np.zeros((3, 64, 64), np.float32)}
                d_opt = optimum_layout(args.optima, cfg, task_name)
                with torch.no_grad():
                    pred, pred_opt = GoalSearch().steady_values(
                        model, obs, np.stack([d, d_opt]), 0.0, task.channel, float(model.reference_energy), robot
                    ) * float(model.reference_energy)
                rows.append(
                    dict(
                        config=cfg,
                        task=task_name,
                        variant=variant,
                        model=name,
                        training_seed=seed,
                        layout=k,
                        true_over_opt=truth / t_opt,
                        start_over_opt=obj.value(d0) / t_opt,
                        pred_over_true=pred / truth,
                        pred_opt_over_true_opt=pred_opt / t_opt,
                        # the model ranks the optimum at least level with where its search ended
                        ranks_optimum=bool(task.objective(pred_opt) <= task.objective(pred)),
                        moves=moves,
                    )
                )
            df = pd.DataFrame(rows[-args.layouts :])
            print(
                f"{cfg} {task_name:8s} {variant:12s} {name:4s} seed {seed}: true/opt {df.true_over_opt.mean():.2f}, "
                f"pred/true {df.pred_over_true.mean():.2f}, moves {df.moves.mean():.1f}",
                flush=True,
            )
        pd.DataFrame(rows).to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
