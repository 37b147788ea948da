"""Why the AEM of the prediction study loses the long horizon, and what longer windows do (configuration R).

Both parts use only the *validation* episodes of training seed 0's dataset (the 19 episodes its
trainings held out), never the study's test episodes:

    python docs/experiments/long_windows/run.py restart PRED   # PRED: a prediction-study folder (20-action models)
    python docs/experiments/long_windows/run.py tune PRED RUNS  # RUNS: where the variants' trainings go

``restart``: the relative L2 error of E_sc over 20-action blocks (actions 60-180) predicted (a) warm,
from the observation at the block's start, (b) cold, started at rest 6 actions before the block and
(c) 40 actions before it; and the whole 200-action open-loop rollout from t = 0. ``tune``: the
200-action error of seed 0's AEM as trained by the study (20-action windows, burn-in 6) and of
variants trained on the same data and split: fine-tuned from it on 60-action windows scored after
40 actions when cold (3 epochs, lr 1e-3) or on 100-action windows after 80, and trained from scratch
on 60 / 40 with the study's recipe otherwise (12 epochs, lr 3e-3), with a tenth (the default) or a
third of the windows starting at t = 0.
"""

import json
import sys
from pathlib import Path

import h5py
import numpy as np
import torch

from learning.checkpoints import load_model
from learning.datasets import dataset_files, read_episode
from learning.training import train
from studies.prediction import PRESETS, relative_l2, rollout

torch.set_num_threads(1)
SEED = 0
RECIPE = PRESETS["quick"]


def validation_episodes(pred: Path) -> list[dict]:
    val = set(json.loads((pred / "models" / "aem" / f"seed{SEED}" / "config.json").read_text())["val_episodes"])
    eps = []
    for shard in dataset_files(pred / "data" / "train" / f"seed{SEED}"):
        with h5py.File(shard, "r") as f:
            eps += [read_episode(shard, int(e)) for e in f.attrs["episodes"] if int(e) in val]
    return eps


def window(net, ep, s, h, cold):
    t = lambda x: torch.as_tensor(np.asarray(x, dtype=np.float32))  # noqa: E731
    with torch.no_grad():
        out = net(
            t(ep["images"][s : s + 1]),
            t(ep["states"][s : s + h + 1])[None],
            t(ep["actions"][s : s + h])[None],
            t([ep["times"][s, 0] - net.spec["dt"]]),
            torch.tensor([cold]),
        )
    return out[0, 0].numpy() * net.norm.energy


def restart(pred: Path) -> None:
    eps = validation_episodes(pred)
    nets = {
        name: load_model(pred / "models" / name / f"seed{SEED}" / "best.pt", config="R") for name in ("aem", "node")
    }
    with torch.no_grad():
        sigma = nets["aem"].sigma()[nets["aem"].readout_mask.bool()]  # the interior, outside the absorbing layers
    print(
        f"the AEM's learned damping sigma between the absorbing layers, per period: median {float(sigma.median()):.3f}, "
        f"range {float(sigma.min()):.3f}-{float(sigma.max()):.3f} (amplitude e-folds in 2 / sigma periods)"
    )
    print(f"{len(eps)} validation episodes of training seed {SEED}; mean relative L2 error of E_sc")
    print("| model | warm, 20 actions | cold 6 actions before | cold 40 actions before | 200 actions from t = 0 |")
    print("| --- | --- | --- | --- | --- |")
    for name, net in nets.items():
        res = {"warm": [], 6: [], 40: []}
        for ep in eps:
            truth = ep["E_sc"]
            k = truth.shape[1]
            for a in range(60, truth.shape[0] - 20, 20):
                tr = truth[a : a + 20].ravel()
                res["warm"].append(relative_l2(window(net, ep, a, 20, False), tr))
                for b in (6, 40):
                    res[b].append(relative_l2(window(net, ep, a - b, 20 + b, True)[b * k :], tr))
        whole = np.mean([relative_l2(rollout(net, ep)[0], ep["E_sc"].ravel()) for ep in eps])
        print(
            f"| {name} | " + " | ".join(f"{100 * np.mean(v):.1f} %" for v in res.values()) + f" | {100 * whole:.1f} % |"
        )


VARIANTS = {  # name: (horizon, burn_in, epochs, lr, fine-tuned from the study's model, early_fraction)
    "finetune_h60": (60, 40, 3, 1e-3, True, 0.1),
    "finetune_h100": (100, 80, 3, 1e-3, True, 0.1),
    "scratch_h60": (60, 40, RECIPE["epochs"], RECIPE["lr"], False, 0.1),
    # a third of the windows from the switch-on: does the first-20 error come back?
    "scratch_h60_early30": (60, 40, RECIPE["epochs"], RECIPE["lr"], False, 0.3),
}


def tune(pred: Path, runs: Path) -> None:
    eps = validation_episodes(pred)
    study = pred / "models" / "aem" / f"seed{SEED}" / "best.pt"
    rows = [("study (20 / 6, 12 epochs)", study, None)]
    for name, (h, b, epochs, lr, finetune, early) in VARIANTS.items():
        net, history = train(
            pred / "data" / "train" / f"seed{SEED}",
            runs / name,
            "aem",
            preset=RECIPE["model_preset"],
            horizon=h,
            burn_in=b,
            epochs=epochs,
            steps_per_epoch=RECIPE["steps_per_epoch"],
            batch=RECIPE["batch"],
            lr=lr,
            early_fraction=early,
            seed=SEED,
            resume=True,  # a finished run is loaded as it is
            robot_encoder=RECIPE["robot_encoder"],
            init_from=str(study) if finetune else None,
            threads=1,
            progress=False,
        )
        label = f"{name} ({h} / {b}, {epochs} epochs" + (f", early fraction {early})" if early != 0.1 else ")")
        rows.append((label, runs / name / "best.pt", sum(x["seconds"] for x in history)))
    print(f"AEM, {len(eps)} validation episodes of training seed {SEED}: relative L2 error of E_sc over 200 actions")
    print("| AEM trained on (horizon / burn-in) | error, mean ± std over episodes | first 20 actions | training time |")
    print("| --- | --- | --- | --- |")
    for label, path, seconds in rows:
        net = load_model(path, config="R")
        preds = [rollout(net, ep)[0] for ep in eps]
        errs = [relative_l2(p, ep["E_sc"].ravel()) for p, ep in zip(preds, eps)]
        first = [relative_l2(p[: ep["E_sc"][:20].size], ep["E_sc"][:20].ravel()) for p, ep in zip(preds, eps)]
        cost = "" if seconds is None else f"{seconds / 60:.1f} min"
        print(
            f"| {label} | {100 * np.mean(errs):.1f} % ± {100 * np.std(errs):.1f} % | {100 * np.mean(first):.0f} % | {cost} |"
        )


if __name__ == "__main__":
    if sys.argv[1] == "restart":
        restart(Path(sys.argv[2]))
    else:
        tune(Path(sys.argv[2]), Path(sys.argv[3]))
