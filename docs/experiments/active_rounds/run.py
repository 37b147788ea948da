"""Active rounds: data where the model's goal search goes, then fine-tuning (hand experiment).

docs/experiments/goal_search found that MPC stops short of the GBO optimum because the models prefer
layouts that are in truth 3-5x worse (P2, P4 suppression), and that the goal search run on a model
alone (``control.GoalSearch.path``) is 0.76-1.27x MPC's outcome per cell and model. A round here:

1. from 16 training-stream layouts (family ``2000 + 100 r + k``, apart from every dataset's), half
   per task, the current model's goal search on the model alone (15 searches of 256 layouts) gives
   the layouts it moves through;
2. an FDTD travel-hold episode (200 actions) travels through them and then about the last one
   (spread 0.05 of the bounds' width), holding each 20-40 actions (``learning`` data policy
   ``goal_path``);
3. the current model is fine-tuned 4 epochs (lr 1e-3, the on-policy round's) on its own dataset
   joined with every round's episodes so far.

The control (``same_data``) fine-tunes as many epochs on the model's own dataset alone. Each model is
then scored by the offline goal search from validation layouts 0..L-1 (the tuning stream; T-matrix
value of the final layout over the GBO optimum's, read from a table run's ``optimum`` file).

    python docs/experiments/active_rounds/run.py --configs P2 --seeds 0 1 --rounds 2 --out ../active \\
        --optima ../table3s/runs > out.txt

Resumes: finished datasets and trainings are reused (``generate_dataset`` / ``train`` resume).
Writes ``scores.csv`` (one row per model, task and start layout) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

MODELS_DIR = Path(__file__).resolve().parents[3] / "studies" / "checkpoints" / "quick"
TASKS = ("suppress", "focus")


def chain(
    base: Path,
    config,
    name,
    k,
    rounds,
    out: Path,
    episodes,
    searches,
    samples,
    spread,
    epochs,
    lr,
    steps=None,
    active=True,
    log_weight=None,
):
    """Every round of one model and training seed, and its control -> {label: checkpoint}."""
    import torch

    from learning.generation import generate_dataset
    from learning.training import train

    torch.set_num_threads(1)
    entry = json.loads((base / "MANIFEST.json").read_text())["models"][f"{config}/{name}/seed{k}"]
    own = entry["training"]["data"]
    own = list(own) if isinstance(own, list) else [own]  # a model trained on joined datasets keeps them all
    keep = ("preset", "horizon", "steps_per_epoch", "batch", "early_fraction", "cold_fraction", "burn_in")
    recipe = {key: entry["training"][key] for key in (*keep, "robot_encoder", "log_weight", "architecture")}
    if steps:  # a smoke run of the wiring
        recipe["steps_per_epoch"] = steps
    if log_weight is not None:  # the fine-tuning's weight of the log-energy term instead of the recipe's
        recipe["log_weight"] = log_weight
    spec = entry["dataset"]
    current = control = base / entry["file"]
    found, data = {"shipped": str(current)}, list(own)
    for r in range(1, rounds + 1):
        fits = []  # (label, start, datasets), the active fit first
        if active:
            folder = out / "data" / config / name / f"seed{k}" / f"round{r}"
            generate_dataset(
                config,
                folder,
                episodes,
                seed=2000 + 100 * r + k,
                stream="train",
                image_size=spec["image_size"],
                points_per_wavelength=spec["points_per_wavelength"],
                actions=spec["actions"],
                workers=1,
                progress=False,
                policy="goal_path",
                policy_options=dict(
                    model=str(current), tasks=list(TASKS), searches=searches, samples=samples, spread=spread
                ),
            )
            data.append(str(folder))
            fits.append((f"active{r}", current, list(data)))
        fits.append((f"same_data{r}", control, list(own)))  # the control: fine-tuning on the model's own dataset
        for label, start, sets in fits:
            run = out / "training" / config / name / f"seed{k}" / label
            train(
                sets,
                run,
                name,
                epochs=epochs,
                lr=lr,
                seed=k,
                resume=True,
                progress=False,
                threads=1,
                init_from=str(start),
                **recipe,
            )
            found[label] = str(run / "best.pt")
        control = Path(found[f"same_data{r}"])
        if active:
            current = Path(found[f"active{r}"])
    return found


def score(config, name, k, label, path, layouts, searches, samples, optima: Path):
    """Rows of the offline goal search's outcome from validation layouts 0..layouts-1."""
    import torch

    import control
    from control.gbo import LayoutObjective
    from learning.checkpoints import load_model
    from studies.table1 import optimum_layout

    torch.set_num_threads(1)
    robot = control.Robot(config)
    model = load_model(path, config=config)
    rows = []
    for t, task_name in enumerate(TASKS):
        task = control.get_task(task_name)
        obj = LayoutObjective(robot, task_name)
        t_opt = obj.value(optimum_layout(optima, config, task_name))
        for j in range(layouts):
            d0 = robot.config.initial_state(j, "validation")
            with torch.no_grad():
                path_ = control.GoalSearch(samples=samples).path(
                    model, task, robot, np.random.default_rng([j, k, t]), float(model.reference_energy), d0, searches
                )
            rows.append(
                dict(
                    config=config,
                    model=name,
                    training_seed=k,
                    variant=label,
                    task=task_name,
                    layout=j,
                    true_over_opt=obj.value(path_[-1]) / t_opt,
                    moves=len(path_) - 1,
                )
            )
    return rows


def main():
    from joblib import Parallel, delayed

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--configs", nargs="+", default=["P2"])
    p.add_argument("--base", type=Path, default=MODELS_DIR, help="the round-0 models folder (default the shipped)")
    p.add_argument("--models", nargs="+", default=["aem", "node"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--searches", type=int, default=15)
    p.add_argument("--samples", type=int, default=256)
    p.add_argument("--spread", type=float, default=0.05)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--steps", type=int, default=None, help="batches per epoch (default: the recipe's)")
    p.add_argument("--layouts", type=int, default=6, help="validation start layouts of the score")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--control-only", action="store_true", help="only the same_data chain (no active data)")
    p.add_argument("--log-weight", type=float, default=None, help="fine-tune with this log-energy weight")
    p.add_argument("--optima", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "config.json").write_text(json.dumps(vars(args), default=str, indent=1))
    jobs = [(config, name, k) for config in args.configs for name in args.models for k in args.seeds]
    chains = Parallel(n_jobs=args.workers)(
        delayed(chain)(
            args.base,
            config,
            name,
            k,
            args.rounds,
            args.out,
            args.episodes,
            args.searches,
            args.samples,
            args.spread,
            args.epochs,
            args.lr,
            args.steps,
            not args.control_only,
            args.log_weight,
        )
        for config, name, k in jobs
    )
    todo = [(*job, label, path) for job, found in zip(jobs, chains) for label, path in found.items()]
    rows = Parallel(n_jobs=args.workers)(
        delayed(score)(config, name, k, label, path, args.layouts, args.searches, args.samples, args.optima)
        for config, name, k, label, path in todo
    )
    df = pd.DataFrame([r for rs in rows for r in rs])
    df.to_csv(args.out / "scores.csv", index=False)
    # geometric means over seeds and layouts: the outcome is a ratio
    g = df.assign(log=np.log(df.true_over_opt)).groupby(["config", "task", "model", "variant"]).log.mean().apply(np.exp)
    print(g.unstack("variant").round(3).to_string())


if __name__ == "__main__":
    main()
