"""Training of AEM / NODE on windows of a dataset, with checkpoints, resume and a loss curve.

    python -m learning train --data results/data/R --model aem --out results/models/R-aem [--quick]
        [--preset cpu|paper] [--horizon 20] [--burn-in 6] [--epochs N] [--batch B] [--lr LR] [--warmup 0] [--seed S]
        [--resume] [--device cpu|cuda] [--task-conditioned]

Loss: mean squared error of the normalized signals ``E_sc / E_ref`` and ``E_focus / E_ref`` over
every FDTD step of the window (no consistency terms: the AEM's latent is not free, it is the
solution of the latent wave equation, and NODE gets the same loss), plus ``--log-weight`` times
the mean squared error of ``log(mean + 1e-3)`` of each window's mean signals (a relative error;
validation scores the MSE alone, so validation losses stay comparable across settings). Validation episodes are held
out whole. ``last.pt`` is written (atomically) after every epoch and ``best.pt`` on a new best
validation loss; a non-finite loss stops training with a message and leaves both untouched.
"""

from __future__ import annotations

import argparse
import json
import math
import numbers
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset

from common.progress import progress_bar
from common.provenance import versions

from .aem import ARCHITECTURES
from .checkpoints import (
    MODELS,
    build_model,
    checkpoint_architecture,
    checkpoint_robot_encoder,
    checkpoint_task_conditioned,
    read_checkpoint,
    save_checkpoint,
    slim_checkpoint,
)
from .encoders import ROBOT_ENCODERS, check_robot_encoder
from .model import DEFAULT_ROBOT_ENCODER, LATEST_ARCHITECTURE, PRESETS, LatentModel, Normalization, parameter_count
from .windows import WindowDataset

__all__ = ["train", "TrainConfig", "split_episodes", "evaluate_loss"]

QUICK = dict(epochs=6, steps_per_epoch=60, batch=16)
LOG_FLOOR = 1e-3  # E / E_ref added inside the log-energy term: far below the optima's 0.03
FULL = dict(epochs=40, steps_per_epoch=400, batch=32)


def split_episodes(episodes, val_fraction: float, seed: int):
    rng = np.random.default_rng(seed)
    eps = np.array(sorted(episodes))
    rng.shuffle(eps)
    n_val = max(1, int(round(val_fraction * len(eps)))) if len(eps) > 1 else 0
    return sorted(eps[n_val:].tolist()), sorted(eps[:n_val].tolist())


def _loss(
    model: LatentModel,
    batch,
    device,
    norm: Normalization,
    cold_fraction: float = 0.0,
    burn_in: int = 0,
    generator=None,
    log_weight: float = 0.0,
):
    """MSE of the normalized signals; a share ``cold_fraction`` of the windows starts from the latent
    state at rest (and at t = 0 always: there is no field yet) and is scored after ``burn_in``
    actions only, so the source-driven response to the robot, not the encoded state, must carry them."""
    t0 = batch["t0"].to(device)
    b = len(t0)
    cold = t0 <= 0.0
    if cold_fraction > 0:
        cold = cold | (torch.rand(b, generator=generator) < cold_fraction).to(device)
    args = (batch["images"].to(device), batch["states"].to(device), batch["actions"].to(device), t0, cold)
    # a task-conditioned model gets each window's task (its episode's); the others predict as they always did
    conditioned = getattr(model, "task_conditioned", False)  # a module of the protocol before takes no task
    pred = model(*args, task=batch["task"].to(device)) if conditioned else model(*args)
    target = torch.stack([batch["E_sc"], batch["E_focus"]], dim=1).to(device) / norm.energy
    err = (pred - target) ** 2
    steps = err.shape[-1]
    k = steps // batch["actions"].shape[1]
    mask = torch.ones(b, steps, device=device)
    warm_up = cold & (t0 > 0.0)  # a cold start mid-episode is wrong until the latent field settles
    mask[warm_up, : burn_in * k] = 0.0
    # a batch of mid-episode cold starts only would have no scored step: 0/0 is not a loss
    mse = (err * mask[:, None]).sum() / (2 * mask.sum()).clamp(min=1.0)
    if not log_weight:
        return mse
    # relative error of each window's mean signal: an absolute MSE on E / E_ref barely weighs the
    # errors at the optima (0.03-0.3 E_ref), where the goal search and the planner decide
    scored = mask.sum(dim=1).clamp(min=1.0)[:, None]  # (B, 1)
    mean_pred = (pred * mask[:, None]).sum(dim=-1) / scored
    mean_true = (target * mask[:, None]).sum(dim=-1) / scored
    keep = (mask.sum(dim=1) > 0)[:, None].expand_as(mean_true)
    rel = (torch.log(mean_pred + LOG_FLOOR) - torch.log(mean_true + LOG_FLOOR))[keep]
    return mse + log_weight * (rel * rel).mean() if rel.numel() else mse


def _cause(net: LatentModel, batch) -> str:
    """Why a loss is not finite, in the user's terms: the data, the parameters or the prediction."""
    bad = [k for k in ("images", "states", "actions", "E_sc", "E_focus") if not torch.isfinite(batch[k]).all()]
    if bad:
        return f"the batch's {', '.join(bad)} hold non-finite values (regenerate the dataset)"
    params = [n for n, p in net.named_parameters() if not torch.isfinite(p).all()]
    if params:
        return (
            f"the parameters {', '.join(params[:4])} became non-finite in the last optimizer step (lower --lr, "
            "or raise the gradient clipping)"
        )
    return (
        "the prediction overflowed with finite parameters and data: the latent state grew without bound within "
        "the window (lower --lr or --horizon)"
    )


@dataclass(frozen=True)
class TrainConfig:
    """Options of a training run (written to ``config.json``, with the episode split and the
    parameter count).

    Attributes:
        model: a key of ``MODELS``; preset: a key of ``learning.model.PRESETS``.
        horizon: actions per training window; epochs, steps_per_epoch, batch: the optimization's size.
        lr: Adam's learning rate (cosine schedule down to lr / 20).
        warmup: optimizer steps over which the rate first rises linearly from lr / warmup to lr
            (0, the default: none). Adam's first steps are sign steps of the full rate, before its
            second-moment estimate exists (Liu et al. 2020, "On the variance of the adaptive
            learning rate and beyond", Sec. 3): on the P2 data a fresh architecture-3 AEM's loss
            goes 0.23 -> 2.8 after two steps and is back after five; a warm-up of 50 steps
            removes the spike, but left the best validation MSE higher in 4 of 4 paired quick runs
            at 50 steps (docs/experiments/warmup/results.md), so the shipped recipe has none.
        val_fraction: share of whole episodes held out for validation; seed: of the split, the
            initialization and the draws.
        early_fraction: share of windows drawn among those that start at t = 0 (the source
            switching on); cold_fraction: share predicted from the latent state at rest, scored
            after ``burn_in`` actions (at most ``horizon - 1``: every window keeps a scored action).
        robot_encoder: a key of ``learning.encoders.ROBOT_ENCODERS``.
        log_weight: weight of the log-energy term of the loss (0: the MSE alone).
        architecture: the AEM's (a key of :data:`learning.aem.ARCHITECTURES`; NODE has one).
        keep_epochs: also keep every epoch's weights (``epoch<k>.pt``, slim: no optimizer), for a
            checkpoint chosen afterwards by another criterion than the validation MSE.
        init_from: a checkpoint whose weights and normalization a fresh run starts from (no
            calibration; a fine-tuning round, for example on on-policy data), or None.
        task_conditioned: train a model that takes the task (each window's episode's task vector,
            :class:`learning.model.LatentModel`), for the data of a task family; it needs the
            ``pairs`` robot encoder.
        device: ``cpu`` or ``cuda``.
    """

    model: str = "aem"
    preset: str = "cpu"
    horizon: int = 20
    epochs: int = 6
    steps_per_epoch: int = 60
    batch: int = 16
    lr: float = 3e-3
    warmup: int = 0
    val_fraction: float = 0.2
    seed: int = 0
    early_fraction: float = 0.1
    cold_fraction: float = 0.5
    burn_in: int = 6
    robot_encoder: str = DEFAULT_ROBOT_ENCODER
    log_weight: float = 0.0
    architecture: int = LATEST_ARCHITECTURE
    keep_epochs: bool = False
    init_from: str | None = None
    device: str = "cpu"
    task_conditioned: bool = False

    def __post_init__(self):
        if self.model not in MODELS:
            raise ValueError(f"unknown model {self.model!r}; valid models are {sorted(MODELS)}")
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; valid presets are {sorted(PRESETS)}")
        check_robot_encoder(self.robot_encoder)
        for name in ("horizon", "epochs", "steps_per_epoch", "batch"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be a positive integer; got {getattr(self, name)}")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"the learning rate must be finite and > 0; got {self.lr}")
        if isinstance(self.warmup, bool) or not isinstance(self.warmup, numbers.Integral) or self.warmup < 0:
            raise ValueError(f"warmup is a number of optimizer steps, an integer >= 0 (0: none); got {self.warmup!r}")
        for name in ("val_fraction", "early_fraction", "cold_fraction"):
            if not 0 <= getattr(self, name) < 1:
                raise ValueError(f"{name} is a share of windows or episodes, in [0, 1); got {getattr(self, name)}")
        if int(self.burn_in) < 0:
            raise ValueError(f"burn_in must be >= 0 actions; got {self.burn_in}")
        if not (math.isfinite(self.log_weight) and self.log_weight >= 0):
            raise ValueError(f"log_weight must be finite and >= 0 (0: the MSE alone); got {self.log_weight}")
        if self.architecture not in ARCHITECTURES:
            raise ValueError(
                f"unknown architecture {self.architecture!r}; valid architectures are {sorted(ARCHITECTURES)}"
            )
        if self.device not in ("cpu", "cuda"):
            raise ValueError(f"device must be 'cpu' or 'cuda'; got {self.device!r}")
        if not isinstance(self.task_conditioned, bool):
            raise ValueError(f"task_conditioned is True (the task is an input) or False; got {self.task_conditioned!r}")
        if self.task_conditioned and self.robot_encoder != "pairs":
            raise ValueError(
                "a task-conditioned model needs the 'pairs' robot encoder, which places the task's source relative "
                f"to the cylinders; got robot_encoder {self.robot_encoder!r}"
            )

    @property
    def scored_from(self) -> int:
        """Actions after which a cold window is scored (a cold window keeps at least one)."""
        return min(int(self.burn_in), int(self.horizon) - 1)


@dataclass
class _Run:
    """What an epoch loop carries: the model, its optimizer and schedule, the history so far."""

    net: LatentModel
    norm: Normalization
    opt: torch.optim.Optimizer
    sched: torch.optim.lr_scheduler.LRScheduler
    history: list
    start_epoch: int
    windows: torch.Generator


def learning_rate_factor(step: int, total: int, warmup: int) -> float:
    """The learning rate at optimizer step ``step`` (0, 1, ...) over ``lr``: a linear rise over the
    first ``warmup`` steps, ``(step + 1) / warmup``, times the cosine decay to ``1 / 20`` over
    ``total`` steps, ``r + (1 - r) (1 + cos(pi min(step, total) / total)) / 2`` with ``r = 1 / 20``
    (Loshchilov & Hutter 2017, SGDR, eq. 5; with ``warmup = 0`` the schedule of the runs written
    before the warm-up, which used ``CosineAnnealingLR``)."""
    rise = 1.0 if step >= warmup else (step + 1) / warmup
    r = 1.0 / 20
    return rise * (r + (1 - r) * 0.5 * (1 + math.cos(math.pi * min(step, total) / total)))


def optimizer(cfg: TrainConfig, net) -> tuple[torch.optim.Optimizer, torch.optim.lr_scheduler.LRScheduler]:
    """Adam at ``cfg.lr`` over ``net``'s parameters and its schedule (:func:`learning_rate_factor`,
    stepped once per optimizer step): the one place a run's optimizer is built."""
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    total, warmup = max(1, cfg.epochs * cfg.steps_per_epoch), int(cfg.warmup)
    return opt, torch.optim.lr_scheduler.LambdaLR(opt, lambda step: learning_rate_factor(step, total, warmup))


def _fresh(cfg: TrainConfig, out: Path, spec: dict, train_set) -> _Run:
    """A new run: normalization from the training episodes, calibrated initial output scale."""
    if (out / "config.json").exists() and (out / "last.pt").exists():
        raise ValueError(f"{out} already holds a training run; pass --resume or choose another --out")
    torch.manual_seed(cfg.seed)
    if cfg.init_from is not None:
        return _started_from(cfg, spec)
    norm = train_set.normalization()
    net = _built(cfg, spec, norm)
    picks = torch.randint(len(train_set), (64,), generator=torch.Generator().manual_seed(cfg.seed)).tolist()
    net.calibrate(next(iter(DataLoader(Subset(train_set, picks), batch_size=64))), cfg.scored_from)
    return _Run(net, norm, *optimizer(cfg, net), [], 0, torch.Generator().manual_seed(cfg.seed))


def _built(cfg: TrainConfig, spec: dict, norm: Normalization) -> LatentModel:
    """A fresh model of the run's kind, preset, encoder, architecture and conditioning, on its device."""
    net = build_model(cfg.model, spec, norm, cfg.preset, cfg.robot_encoder, cfg.architecture, cfg.task_conditioned)
    return net.to(cfg.device)


def _check_conditioning(cfg: TrainConfig, ck: dict, path, advice: str) -> None:
    """A ValueError if the checkpoint ``ck`` (file ``path``) and the run differ in task conditioning."""
    if checkpoint_task_conditioned(ck) != cfg.task_conditioned:
        said = {True: "a task-conditioned", False: "a fixed-task (not task-conditioned)"}
        raise ValueError(
            f"{path} holds {said[checkpoint_task_conditioned(ck)]} model; this run trains {said[cfg.task_conditioned]} "
            f"one: {advice}, or set task_conditioned={checkpoint_task_conditioned(ck)}"
        )


def _started_from(cfg: TrainConfig, spec: dict) -> _Run:
    """A fresh run from the weights and normalization of ``cfg.init_from`` (checked like a resume)."""
    ck = read_checkpoint(cfg.init_from, cfg.device)
    mine = (cfg.model, spec["config"], cfg.robot_encoder, cfg.architecture)
    theirs = (ck["model"], ck["spec"]["config"], checkpoint_robot_encoder(ck), checkpoint_architecture(ck))
    if mine != theirs:
        raise ValueError(
            f"{cfg.init_from} holds a {theirs[0]} model of configuration {theirs[1]} with the {theirs[2]!r} robot "
            f"encoder, architecture {theirs[3]}; this run trains {mine[0]} on {mine[1]} with {mine[2]!r}, "
            f"architecture {mine[3]}: start from a matching checkpoint"
        )
    _check_conditioning(cfg, ck, cfg.init_from, "start from a checkpoint that matches")
    norm = Normalization.from_dict(ck["norm"])
    net = _built(cfg, spec, norm)
    net.load_state_dict(ck["state"])
    return _Run(net, norm, *optimizer(cfg, net), [], 0, torch.Generator().manual_seed(cfg.seed))


def _resumed(cfg: TrainConfig, last: Path, spec: dict) -> _Run:
    """The run of ``last.pt``, checked against ``cfg``: model, configuration, robot encoder,
    architecture and windows (horizon, burn-in)."""
    ck = read_checkpoint(last, cfg.device)
    if ck["spec"]["config"] != spec["config"] or ck["model"] != cfg.model:
        raise ValueError(
            f"{last} holds a {ck['model']} model of configuration {ck['spec']['config']}; this run "
            f"trains {cfg.model} on {spec['config']}: choose another --out"
        )
    if checkpoint_robot_encoder(ck) != cfg.robot_encoder:
        raise ValueError(
            f"{last} holds a model with the {checkpoint_robot_encoder(ck)!r} robot encoder; this run "
            f"asks for {cfg.robot_encoder!r}: train into another folder (--out), or ask for that "
            "encoder (learning train --robot-encoder; a study's training preset)"
        )
    if checkpoint_architecture(ck) != cfg.architecture:
        raise ValueError(
            f"{last} holds an architecture-{checkpoint_architecture(ck)} model; this run asks for architecture "
            f"{cfg.architecture}: train into another folder (--out), or pass --architecture {checkpoint_architecture(ck)}"
        )
    _check_conditioning(cfg, ck, last, "train into another folder (--out)")
    # the windows are what the loss scores: a resumed run on other windows would be recorded as one it is not
    trained = ck.get("config", {})  # checkpoints written before the record hold no configuration
    for key, flag in (("horizon", "--horizon"), ("burn_in", "--burn-in")):
        if key in trained and trained[key] != getattr(cfg, key):
            raise ValueError(
                f"{last} was trained with {key} {trained[key]}; this run asks for {getattr(cfg, key)}: train into "
                f"another folder (--out), or pass {flag} {trained[key]}"
            )
    norm = Normalization.from_dict(ck["norm"])
    net = _built(cfg, spec, norm)
    missing = sorted(set(net.state_dict()) - set(ck["state"]))
    if missing:
        raise ValueError(
            f"{last} was written by an older {cfg.model} without {', '.join(missing)}; it can be "
            "loaded for prediction (load_model) but not resumed: train into another --out"
        )
    net.load_state_dict(ck["state"])
    opt, sched = optimizer(cfg, net)
    opt.load_state_dict(ck["optimizer"])
    if "scheduler" in ck:  # the step count (runs written with CosineAnnealingLR: the same closed form)
        sched.last_epoch = int(ck["scheduler"]["last_epoch"])
        sched.base_lrs = [group["initial_lr"] for group in opt.param_groups]  # the checkpoint's rate
        for group, base, factor in zip(opt.param_groups, sched.base_lrs, sched.lr_lambdas):
            group["lr"] = base * factor(sched.last_epoch)
        sched._last_lr = [group["lr"] for group in opt.param_groups]
    torch.set_rng_state(ck["rng"])
    windows = torch.Generator().manual_seed(cfg.seed)
    if "window_rng" in ck:  # the window draws go on where they stopped (older checkpoints restart them)
        windows.set_state(ck["window_rng"])
    return _Run(net, norm, opt, sched, ck["history"], ck["epoch"] + 1, windows)


def train(
    data,
    out,
    model: str = "aem",
    *,
    config: TrainConfig | None = None,
    resume: bool = False,
    progress: bool = True,
    threads: int | None = None,
    **options,
):
    """Train a model on the dataset folder ``data`` (or a list of folders, joined); checkpoints and
    figures go to ``out``.

    The run's options: ``config`` (a :class:`TrainConfig`), or its fields as keyword ``options``
    with ``model`` (validated by TrainConfig), not both. ``resume``: continue the
    run of ``out/last.pt`` if there is one (a finished run is loaded and left as it is); otherwise
    a fresh run, which refuses a folder that already holds one. ``threads``: torch's CPU threads.

    Returns:
        ``(model, history)`` with history a list of per-epoch dicts (train / validation loss, time).
    """
    if config is not None and options:
        raise ValueError(f"pass a TrainConfig or its fields ({sorted(options)}), not both")
    cfg = config if config is not None else TrainConfig(model=model, **options)
    if cfg.device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda asked but no CUDA device is available; use --device cpu")
    if threads:
        torch.set_num_threads(threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    full = WindowDataset(data, horizon=cfg.horizon)
    train_eps, val_eps = split_episodes(full.episodes(), cfg.val_fraction, cfg.seed)
    train_set = WindowDataset(data, horizon=cfg.horizon, episodes=train_eps)
    val_set = (
        WindowDataset(data, horizon=cfg.horizon, episodes=val_eps, stride=max(1, cfg.horizon // 2)) if val_eps else None
    )
    last = out / "last.pt"
    run = _resumed(cfg, last, full.spec) if resume and last.exists() else _fresh(cfg, out, full.spec, train_set)
    record = dict(
        data=[str(d) for d in data] if isinstance(data, (list, tuple)) else str(data),
        **asdict(cfg),
        train_episodes=train_eps,
        val_episodes=val_eps,
        parameters=parameter_count(run.net),
    )
    (out / "config.json").write_text(json.dumps(record, indent=2))
    (out / "versions.json").write_text(json.dumps(versions(), indent=2))
    # what the model saw: the held-out checks compare these initial layouts against the evaluation's
    layouts = full.initial_layouts().tolist()
    _fit(cfg, run, out, full.spec, layouts, record, train_set, val_set, progress)
    if not (out / "best.pt").exists() and last.exists():
        save_checkpoint(out / "best.pt", read_checkpoint(last))
    run.net.eval()
    return run.net, run.history


def _fit(cfg: TrainConfig, run: _Run, out: Path, spec, layouts, record, train_set, val_set, progress) -> None:
    """The epochs from ``run.start_epoch``: checkpoints after each, ``best.pt`` on a new best."""
    net, norm, opt, sched, history, gen = run.net, run.norm, run.opt, run.sched, run.history, run.windows
    last = out / "last.pt"
    best = min((h["val"] for h in history if h.get("val") is not None), default=math.inf)
    starts = torch.tensor([i for i, (_, _, s) in enumerate(train_set.index) if s == 0], dtype=torch.long)
    for epoch in range(run.start_epoch, cfg.epochs):
        t0 = time.perf_counter()
        net.train()
        picks = torch.randint(len(train_set), (cfg.steps_per_epoch * cfg.batch,), generator=gen)
        if cfg.early_fraction > 0 and starts.numel():  # windows from t = 0 (the source switching on)
            early = torch.rand(len(picks), generator=gen) < cfg.early_fraction
            picks[early] = starts[torch.randint(len(starts), (int(early.sum()),), generator=gen)]
        picks = picks.tolist()
        loader = DataLoader(Subset(train_set, picks), batch_size=cfg.batch, shuffle=False)
        losses = []
        bar = progress_bar(
            progress, cfg.steps_per_epoch, f"{cfg.model} epoch {epoch + 1}/{cfg.epochs}", "batch", leave=False
        )
        for b in loader:
            loss = _loss(net, b, cfg.device, norm, cfg.cold_fraction, cfg.scored_from, gen, cfg.log_weight)
            if not torch.isfinite(loss):
                bar.close()
                raise FloatingPointError(
                    f"non-finite training loss at epoch {epoch + 1}: {_cause(net, b)}; stopped. "
                    f"The last good checkpoint is {last if last.exists() else 'none (first epoch)'}"
                )
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
            opt.step()
            sched.step()
            losses.append(float(loss.detach()))
            bar.update(1)
            bar.set_postfix(loss=f"{losses[-1]:.4g}")
        bar.close()
        val = evaluate_loss(net, val_set, cfg.device, norm, cfg.batch) if val_set is not None else None
        history.append(
            {
                "epoch": epoch + 1,
                "train": float(np.mean(losses)),
                "val": val,
                "seconds": time.perf_counter() - t0,
                "windows_per_s": len(picks) / (time.perf_counter() - t0),
            }
        )
        payload = {
            "model": cfg.model,
            "architecture": net.architecture,
            **({"task_conditioned": True} if net.task_conditioned else {}),  # absent: not (as before the option)
            "preset": cfg.preset,
            "spec": spec,
            "layouts": layouts,
            "norm": norm.as_dict(),
            "state": net.state_dict(),
            "optimizer": opt.state_dict(),
            "scheduler": sched.state_dict(),
            "epoch": epoch,
            "history": history,
            "config": dict(record),
            "rng": torch.get_rng_state(),
            "window_rng": gen.get_state(),
        }
        save_checkpoint(last, payload)
        if cfg.keep_epochs:
            save_checkpoint(out / f"epoch{epoch + 1:02d}.pt", slim_checkpoint(payload))
        if val is not None and val < best:
            best = val
            save_checkpoint(out / "best.pt", payload)
        _loss_figure(history, out / "loss.png", cfg.model)


@torch.no_grad()
def evaluate_loss(net, dataset, device, norm, batch) -> float:
    net.eval()
    losses, counts = [], []
    for b in DataLoader(dataset, batch_size=batch):
        losses.append(float(_loss(net, b, device, norm)) * len(b["t0"]))
        counts.append(len(b["t0"]))
    net.train()
    return sum(losses) / max(1, sum(counts))


def _loss_figure(history, path: Path, model: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [h["epoch"] for h in history]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.semilogy(ep, [h["train"] for h in history], "o-", label="train")
    if any(h["val"] is not None for h in history):
        ax.semilogy(ep, [h["val"] for h in history], "s-", label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE of normalized signals")
    ax.set_title(model)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, type=Path, nargs="+", help="dataset folder(s), joined")
    ap.add_argument("--model", default="aem", help=f"one of {sorted(MODELS)}")
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--robot-encoder", default=DEFAULT_ROBOT_ENCODER, help=f"one of {sorted(ROBOT_ENCODERS)}")
    ap.add_argument("--quick", action="store_const", dest="size", const="quick")
    ap.add_argument("--full", action="store_const", dest="size", const="full")
    ap.add_argument("--horizon", type=int, default=20)
    ap.add_argument(
        "--burn-in",
        type=int,
        default=6,
        help="actions after which a cold-started window is scored (at most horizon - 1 in effect)",
    )
    ap.add_argument("--epochs", type=int)
    ap.add_argument("--steps-per-epoch", type=int)
    ap.add_argument("--batch", type=int)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--warmup", type=int, default=0, help="optimizer steps of the learning rate's linear rise")
    ap.add_argument("--log-weight", type=float, default=0.0, help="weight of the log-energy term (0: MSE alone)")
    ap.add_argument(
        "--architecture", type=int, default=LATEST_ARCHITECTURE, help="the AEM's (learning.aem.ARCHITECTURES)"
    )
    ap.add_argument("--keep-epochs", action="store_true", help="keep every epoch's weights (epoch<k>.pt)")
    ap.add_argument(
        "--task-conditioned", action="store_true", help="the model takes each episode's task (a family dataset's)"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    args = ap.parse_args(argv)
    size = FULL if args.size == "full" else QUICK
    opts = {
        k: getattr(args, k) if getattr(args, k) is not None else size[k] for k in ("epochs", "steps_per_epoch", "batch")
    }
    _, history = train(
        args.data[0] if len(args.data) == 1 else args.data,
        args.out,
        args.model,
        preset=args.preset,
        horizon=args.horizon,
        burn_in=args.burn_in,
        lr=args.lr,
        warmup=args.warmup,
        seed=args.seed,
        resume=args.resume,
        device=args.device,
        robot_encoder=args.robot_encoder,
        log_weight=args.log_weight,
        architecture=args.architecture,
        keep_epochs=args.keep_epochs,
        task_conditioned=args.task_conditioned,
        **opts,
    )
    print(json.dumps(history[-1]))


if __name__ == "__main__":
    main()
