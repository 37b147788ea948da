"""Long-horizon prediction (paper Fig. 3): AEM with its learned PML, without its layers, without any damping, and NODE.

Generates (or resumes) random-policy datasets of configuration R, trains the four models on
20-action windows (the protocol's, SCENARIOS.md; ``--horizon`` / ``--burn-in`` change them, a labelled
extension), then rolls each out for the whole 200-action episode (0.2 s) from held-out
initial states (episodes of the test stream, which no training dataset draws from, starting at
t = 0 from their first observation) and
measures the relative L2 error of the predicted ``E_sc`` against the FDTD truth over every step.

Writes ``prediction.csv`` / ``.md`` (tidy: config, task = predict, method in {aem, aem_nolayers, aem_nopml, node},
seed = held-out episode, training_seed, metric = relative L2 error of E_sc), ``summary.csv`` /
``.md``, ``prediction.png`` (truth and the four predictions of training seed 0 over 0.2 s, like the
paper's Fig. 3, and the error of each model) and each model's checkpoint, loss curve and
configuration under ``models/<model>/seed<k>``.

The ablations (:mod:`learning.aem`): ``aem_nolayers`` drops only the absorbing layers at the ends of the
latent domain and keeps the learned interior damping, everything else as the AEM (the issue's "without
its learned layers"); ``aem_nopml`` drops all damping, the layers and the interior profile.

Training seed ``k`` (``training_seeds`` of the preset: 3 in quick and full) trains the four models
on its own dataset, family ``seed + k`` of the training stream (``data/train/seed<k>``), from its own
initialization, as :mod:`studies.models` does for the table; every seed is evaluated on the same
held-out episodes (``data/test``), so the models can be compared paired. ``--training-seed k``
prepares seed ``k`` alone and stops: seeds run in parallel processes (or machines) into one
folder, and a last run with ``--resume`` finds them done and evaluates.

Windows longer than the protocol's (``--horizon 60 --burn-in 40``): trained on 20-action windows,
the AEM's state after a long history is one it was never scored on. Its cold-started windows are
scored after ``burn_in`` actions (6 by default), but its learned interior damping (a median 0.055 per
period on the quick models) keeps a latent field for some 36 actions: restarted cold 6 actions
before a 20-action block of a validation episode its error was 6.5 %, 40 actions before it 12.1 %
(NODE 6.6 and 6.1 %; docs/experiments/long_windows). A 60-action window whose cold starts are
scored after 40 actions (windows that start at t = 0 are scored whole) puts that history into the loss.

    python -m studies prediction --quick --out results/prediction
"""

from __future__ import annotations

import json
import time

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch

from learning.checkpoints import load_model, read_checkpoint
from learning.datasets import dataset_files, read_episode
from learning.generation import generate_dataset
from learning.training import TrainConfig, train

from ._study import Study, figure, markdown_table, module_main, presets, save_figure
from .report import save_table

#: Each model's names: its colour and label in the figure, its row in the table and, for the models
#: held to 5x the AEM's error, its name in the goals (None for the AEM itself). The keys are the models.
LABELS = {
    "aem": ("C0", "AEM (PML)", "AEM (learned PML)", None),
    "aem_nolayers": (
        "C3",
        "AEM (no layers)",
        "AEM (no layers, interior damping kept)",
        "AEM without its learned layers (interior damping kept)",
    ),
    "aem_nopml": ("C1", "AEM (no PML)", "AEM (no PML)", "AEM without its PML (no damping)"),
    "node": ("C2", "NODE", "NODE", "NODE"),
}
METHODS = tuple(LABELS)
PRESETS = presets(
    dict(
        config="R", train_episodes=96, test_episodes=8, actions=200, image_size=64, ppw=12.0, horizon=20, burn_in=6,
        epochs=12, steps_per_epoch=100, batch=16, model_preset="cpu", lr=3e-3, robot_encoder="mlp", training_seeds=3,
    ),
    # the burn-in is at most horizon - 1 in effect (learning.TrainConfig.scored_from); two training seeds:
    # the seeds' plumbing is what the smoke run tests
    smoke=dict(
        train_episodes=3, test_episodes=1, actions=24, image_size=16, ppw=8.0, horizon=4, epochs=1, steps_per_epoch=2,
        batch=4, training_seeds=2,
    ),
    full=dict(
        train_episodes=400, test_episodes=24, image_size=128, ppw=20.0, epochs=40, steps_per_epoch=400, batch=32,
        model_preset="paper", lr=1e-3,
    ),
)  # fmt: skip
# R's cylinders stay where they are and only their radii change: the robot encoder is the MLP of the
# 18 radii (the README's Fig. 3 numbers were measured with it); the table's P and F models, whose
# identical cylinders move, use the label-blind set encoder (learning.encoders).


def rollout(model, episode: dict) -> np.ndarray:
    """Predicted (2, A K) signals (E_sc, E_focus in Pa^2 m^2) of a whole episode from its first
    observation and its robot trajectory, starting at t = 0."""
    p = next(model.parameters())
    with torch.no_grad():
        img = torch.as_tensor(episode["images"][:1], dtype=p.dtype, device=p.device)
        states = torch.as_tensor(episode["states"][None], dtype=p.dtype, device=p.device)
        actions = torch.as_tensor(episode["actions"][None], dtype=p.dtype, device=p.device)
        out = model(img, states, actions, torch.zeros(1, dtype=p.dtype, device=p.device))
    return out[0].cpu().numpy() * model.norm.energy


def relative_l2(pred, truth) -> float:
    return float(np.linalg.norm(pred - truth) / np.linalg.norm(truth))


def _grid(df: pd.DataFrame, method: str) -> np.ndarray:
    """(training seeds, held-out episodes) errors of one model (a folder written before training
    seeds were added holds one, seed 0)."""
    g = df[df.method == method]
    seeds = g.training_seed if "training_seed" in g else pd.Series(0, index=g.index)
    return g.assign(training_seed=seeds).pivot(index="training_seed", columns="seed", values="metric").to_numpy()


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """Per model: the mean and standard deviation of the error over every (training seed, episode),
    the spread of the per-seed means (their standard deviation, ``ddof = 1``; NaN for one seed),
    the error over the first 20 actions and of ``E_focus``."""
    rows = []
    for name, g in df.groupby("method", sort=False):
        per_seed = _grid(df, name).mean(axis=1)
        rows.append(
            {
                "method": name,
                "mean": g.metric.mean(),
                "std": g.metric.std(ddof=0),
                "seed_means_std": float(np.std(per_seed, ddof=1)) if per_seed.size > 1 else float("nan"),
                "training_seeds": per_seed.size,
                "episodes": len(g) // per_seed.size,
                "first_20_actions": g.error_first_20_actions.mean(),
                "focus": g.focus_error.mean(),
            }
        )
    return pd.DataFrame(rows)


def goals(df: pd.DataFrame) -> list[str]:
    """The prediction goals of the AEM issue, each with its 95 % interval over training seeds and
    held-out episodes (:func:`studies.intervals.ratio_interval`): the AEM's error at most 10 %, the
    AEM without its learned layers (``aem_nolayers``, the interior damping kept) and NODE at least 5x
    worse (paired by training seed and episode); the AEM without any damping (``aem_nopml``) is held
    to the same 5x, the stronger ablation of pages written before ``aem_nolayers`` was measured."""
    from .intervals import classify, ratio_interval

    methods = set(df.method)
    if "aem" not in methods:
        return []
    aem = _grid(df, "aem")
    mean = ratio_interval(aem, 1.0)
    out = [
        f"- AEM error at most 10 %: {100 * mean.ratio:.1f} % [{100 * mean.low:.1f}, {100 * mean.high:.1f}] "
        f"({classify(mean, 0.10, '<=')})"
    ]
    for name, (*_, goal) in LABELS.items():
        if goal is not None and name in methods:
            r = ratio_interval(_grid(df, name), aem)
            out.append(f"- {goal} at least 5x the AEM's error: {r.text()}x ({classify(r, 5.0, '>=')})")
    return out


def _figure(curves: dict, times, truth, errors: pd.DataFrame, out) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), gridspec_kw={"width_ratios": [2, 1]})
    ax = axes[0]
    # the ablations' oscillations would hide the truth and the AEM: those two are drawn on top
    ax.plot(times, truth, color="k", lw=1.2, label="FDTD (truth)", zorder=5)
    for name, pred in curves.items():
        top = name in ("aem", "node")
        ax.plot(
            times,
            pred,
            color=LABELS[name][0],
            lw=0.9,
            label=LABELS[name][1],
            zorder=4 if top else 2,
            alpha=1 if top else 0.6,
        )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("E_sc (Pa$^2$ m$^2$)")
    ax.set_ylim(0, 2.5 * np.max(truth))
    ax.set_title("held-out episode, 200 actions (training seed 0)")
    ax.legend(fontsize=8, loc="upper left")
    ax = axes[1]
    for name in curves:
        g = errors[errors.method == name]
        ax.errorbar(
            [LABELS[name][1].replace(" (", "\n(")],
            [g.metric.mean()],
            yerr=[g.metric.std(ddof=0)],
            fmt="o",
            color=LABELS[name][0],
        )
    ax.axhline(0.10, ls="--", color="0.5", lw=0.8, label="goal of the AEM: 10 %")
    ax.set_ylabel("relative L2 error of E_sc, 200 actions")
    ax.set_yscale("log")
    seeds = errors.training_seed.nunique() if "training_seed" in errors else 1
    ax.set_title(f"mean +- std, {seeds} training seed(s) x {errors.seed.nunique()} held-out episodes", fontsize=9)
    ax.legend(fontsize=8, loc="upper right")
    save_figure(fig, out / "prediction.png", dpi=110, tight=True)


def _options(ap) -> None:
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address for the dataset generation")
    ap.add_argument(
        "--training-seed",
        type=int,
        default=None,
        help="prepare only this training seed's dataset and models, then stop (seeds can run in parallel processes "
        "into the same --out with --resume); a run without it evaluates every seed",
    )
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads of the training (default: torch's)")


def _configure(cfg: dict, args) -> dict:
    try:  # the training's own check of the windows
        TrainConfig(horizon=cfg["horizon"], burn_in=cfg["burn_in"])
    except ValueError as e:
        raise ValueError(f"--horizon {cfg['horizon']} / --burn-in {cfg['burn_in']}: {e}") from e
    if args.training_seed is not None and not 0 <= args.training_seed < cfg["training_seeds"]:
        raise ValueError(
            f"--training-seed must be one of the preset's training seeds 0..{cfg['training_seeds'] - 1}; got {args.training_seed}"
        )
    return dict(device=args.device, **cfg)


def _run(run) -> pd.DataFrame:
    args, cfg, out, timings = run.args, run.cfg, run.out, run.timings
    ks = range(cfg["training_seeds"]) if args.training_seed is None else [args.training_seed]
    parts = [
        (f"train seed {k}", out / "data" / "train" / f"seed{k}", cfg["train_episodes"], args.seed + k, "train")
        for k in ks
    ]
    if args.training_seed is None:
        parts.append(("test", out / "data" / "test", cfg["test_episodes"], args.seed, "test"))
    gen = dict(image_size=cfg["image_size"], points_per_wavelength=cfg["ppw"], actions=cfg["actions"], progress=True)
    gen.update(workers=args.workers, scheduler=args.scheduler)
    for part, folder, n, seed, stream in parts:
        t = time.perf_counter()
        generate_dataset(cfg["config"], folder, n, seed=seed, stream=stream, **gen)
        # the cost the files record (a resumed stage keeps the time it took when it ran)
        timings[f"dataset {part} (s)"] = json.loads((folder / "dataset.json").read_text()).get(
            "generation_wall_s", time.perf_counter() - t
        )
    for k in ks:
        for name in METHODS:
            folder = out / "models" / name / f"seed{k}"
            t = time.perf_counter()
            # resume=True: a finished run is loaded and left as it is, an interrupted one continues
            train(
                out / "data" / "train" / f"seed{k}",
                folder,
                name,
                preset=cfg["model_preset"],
                horizon=cfg["horizon"],
                burn_in=cfg["burn_in"],
                epochs=cfg["epochs"],
                steps_per_epoch=cfg["steps_per_epoch"],
                batch=cfg["batch"],
                lr=cfg["lr"],
                seed=args.seed + k,
                resume=True,
                device=args.device,
                robot_encoder=cfg["robot_encoder"],
                threads=args.threads,
            )
            history = read_checkpoint(folder / "last.pt")["history"]
            timings[f"training {name} seed {k} (s)"] = (
                sum(h.get("seconds", 0.0) for h in history) or time.perf_counter() - t
            )
    if args.training_seed is not None:
        print(
            f"training seed {args.training_seed}: dataset and models ready under {out}; run without --training-seed to evaluate"
        )
        return pd.DataFrame()
    models = {
        (name, k): load_model(out / "models" / name / f"seed{k}" / "best.pt", config=cfg["config"], device=args.device)
        for k in ks
        for name in METHODS
    }
    rows, curves = [], {}
    shards = dataset_files(out / "data" / "test")
    first = None
    for shard in shards:
        import h5py

        with h5py.File(shard, "r") as f:
            episodes = [int(e) for e in f.attrs["episodes"]]
        for e in episodes:
            ep = read_episode(shard, e)
            truth = ep["E_sc"].ravel()
            steps = 20 * ep["E_sc"].shape[1]
            for (name, k), model in models.items():
                pred = rollout(model, ep)
                rows.append(
                    {
                        "config": cfg["config"],
                        "task": "predict",
                        "method": name,
                        "training_seed": k,
                        "seed": e,
                        "metric": relative_l2(pred[0], truth),
                        "error_first_20_actions": relative_l2(pred[0][:steps], truth[:steps]),
                        "focus_error": relative_l2(pred[1], ep["E_focus"].ravel()),
                    }
                )
                if first is None and k == 0:
                    curves[name] = pred[0]  # the figure shows the first held-out episode, training seed 0
            if first is None:
                first, times, truth_curve = e, ep["times"].ravel(), truth
    df = pd.DataFrame(rows)
    save_table(df, out, "prediction")
    md = save_table(summarize(df), out, "summary")
    _figure(curves, times, truth_curve, df, out)
    keys = ("config", "train_episodes", "test_episodes", "epochs", "horizon", "burn_in", "training_seeds")
    run.write_results(**{k: cfg[k] for k in keys}, timings=timings)
    print(md)
    return df


def render(page) -> str:
    """The results page of a prediction folder, from ``prediction.csv`` and ``results.json``."""
    meta, df = page.meta, page.csv("prediction.csv")
    rows = []
    for r in summarize(df).itertuples():
        spread = "n/a (1 seed)" if r.training_seeds < 2 else f"{100 * r.seed_means_std:.1f} %"
        rows.append(
            f"{LABELS[r.method][2] if r.method in LABELS else r.method} | {100 * r.mean:.1f} % ± {100 * r.std:.1f} % | {spread} | "
            f"{100 * r.first_20_actions:.0f} % | {100 * r.focus:.1f} % | {r.training_seeds} x {r.episodes}"
        )
    # pages written before the options existed trained on the protocol's windows
    horizon, burn_in = meta.get("horizon", 20), meta.get("burn_in", 6)
    burn_in = TrainConfig(horizon=horizon, burn_in=burn_in).scored_from  # what the loss applied
    windows = f"{horizon}-action windows"
    if (horizon, burn_in) != (20, 6):
        windows += (
            f" (cold-started windows scored after {burn_in} actions; the protocol's windows have 20 actions, the "
            "study's default burn-in 6)"
        )
    return page.markdown(
        "Long-horizon prediction",
        page.provenance(
            f" Configuration {meta['config']}: {meta['train_episodes']} random-policy training episodes per training "
            f"seed (each seed its own family of the training stream), models trained on {windows} for "
            f"{meta['epochs']} epochs, then rolled out open loop over the whole 200-action episode from t = 0 on "
            f"{meta['test_episodes']} episodes of the test stream; computed from `prediction.csv` by "
            "`studies.prediction.render`."
        ),
        markdown_table(
            "model | rel. L2 error of E_sc over 200 actions (mean ± std) | std of the training seeds' means | over "
            "the first 20 actions | E_focus, 200 actions | training seeds x held-out episodes",
            rows,
        ),
        "Goals (95 % intervals over training seeds and held-out episodes; one training seed: over episodes only):",
        goals(df),
        f"Cost: {', '.join(f'{k} {v / 60:.1f} min' for k, v in meta.get('timings', {}).items())}.",
        figure("prediction.png"),
        aside="; paper Fig. 3",
    )


STUDY = Study(
    "prediction",
    __doc__,
    PRESETS,
    _run,
    render,
    ("prediction.csv", "prediction.png"),
    options=_options,
    configure=_configure,
    overrides=dict(
        horizon="actions per training window (default: the preset's 20, the protocol's; longer: a labelled extension)",
        burn_in="actions after which a cold-started training window is scored (default: the preset's 6)",
    ),
    workers="dataset generation processes",
)
main = STUDY.main

if __name__ == "__main__":
    module_main(__spec__)
