"""A model-free baseline: soft actor-critic (stable-baselines3) on the FDTD environment.

    python -m learning sac --config P2 --task suppress [--family suppress] [--smoke | --quick | --full]
        [--budget N] [--seed S] --out DIR

SAC learns from the environment's reward alone (``task sense x`` the interval's mean signal,
Pa^2 m^2): no model, T-matrix, GBO or optimum. It trains on layouts of the ``train`` stream and,
with a family, on the family's ``train`` tasks only, so every test layout and test task stays
held out. Its budget is counted in environment actions (FDTD action intervals of 1 ms), the unit
of the learned models' datasets: ``--quick`` spends the 48 000 actions of a quick model's data
(its 48 travel-hold + 192 descent episodes of 200 actions, ``studies.table1``), ``--full`` the
118 400 of a full model's (400 + 192 episodes).

What SAC sees (:class:`Preprocessing`, the same map in training and in :class:`SACPolicy`):

- ``state``: the robot state mapped to [-1, 1] by the configuration's bounds;
- ``task`` (family environments): the task vector (m) divided by Omega's half-width, 15 m;
- ``image``: the sensor frames block-averaged to ``image_pixels`` x ``image_pixels`` and squashed
  by ``tanh(p / image_scale)`` (``image_scale`` in Pa), flattened by SB3's ``CombinedExtractor``
  into the actor's and critics' MLPs. Not a CNN: the replay buffer keeps every transition's
  observation twice (before and after), and the env's 3 x 64 x 64 float frames (48 KB) would make
  the quick budget's buffer 4.7 GB, whose checkpoint a resume must also write; 16 x 16 keeps 3 KB
  (0.3 GB). In a world of a fixed task the state determines the steady signal the metric scores;
  the pooled frames keep where the field's energy lies (the transient's front, the shadow) at
  1.9 m per pixel, not the 1.53 m wavelength's phase. SB3's ``NatureCNN`` wants uint8 images.

Actions are SAC's [-1, 1] mapped linearly onto the box ``+-max_rate`` m/s (gymnasium's
``RescaleAction``: -1 -> -250 m/s, +1 -> +250 m/s), projected by the environment as any policy's.
The reward is divided by a fixed energy scale (Pa^2 m^2) measured before training: the mean task
signal of uniformly random actions over the second half of ``scale_episodes`` episodes from
training layouts (training tasks for a family; for 200 actions the steady window 0.10-0.20 s), so
a random policy's reward is about ``task sense`` per action. Those episodes are FDTD actions too
and are recorded beside the budget (``calibration_actions``), not counted in it.

Files of a run folder: ``config.json`` (the settings, the measured scale, versions, commit), the
checkpoints ``checkpoints/<actions>/`` (model and replay buffer, every ``checkpoint_every``
actions; ``checkpoint.json`` names the latest, written last and atomically), ``policy.json``
(the observation and action maps) and, once the budget is spent, ``model.zip`` and
``summary.json`` (actions, wall time, actions per second; written last: a run is finished when it
exists). Rerunning the same command resumes
from the latest checkpoint (the actions after it are lost, the step counter continues) until the
budget is spent; other settings in the same folder are refused.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from common.progress import progress_bar
from common.provenance import commit, machine, portable, versions
from control.families import get_family
from control.scenarios import WORLD, get_configuration
from control.tasks import get_task

__all__ = [
    "SACConfig",
    "PRESETS",
    "Preprocessing",
    "SACObservation",
    "sac_env",
    "measure_scale",
    "train_sac",
    "SACPolicy",
]

#: The budgets of the presets, environment actions: a quick model's data (48 travel-hold and 192
#: descent episodes of 200 actions, ``studies.table1``) and a full model's (400 + 192).
QUICK_BUDGET = (48 + 192) * 200
FULL_BUDGET = (400 + 192) * 200
_FORMAT = 1


@dataclass(frozen=True)
class SACConfig:
    """Settings of a SAC run (written to ``config.json``).

    Attributes:
        budget: environment actions (1 ms FDTD action intervals) SAC trains on.
        learning_starts: actions of uniformly random exploration before the first update.
        buffer_size: transitions the replay buffer holds (``None``: the whole budget).
        batch_size: transitions per gradient step; learning_rate: Adam's; gamma: the discount per
            action (0.98: a horizon of about 50 ms, the time the scattered field takes to settle);
            tau: the target networks' Polyak rate.
        train_freq: actions between updates; gradient_steps: gradient steps per update.
        net_arch: hidden widths of the actor's and each critic's MLP.
        image_pixels: side of the pooled sensor image (must divide ``image_size``); image_scale: Pa
            of the ``tanh`` squashing of its pixels (0.25 Pa: P2's frames pooled 64 -> 16 pixels are
            about 0.1 Pa, at most 0.5 Pa; the incident field is 1 Pa at the origin).
        reward_scale: Pa^2 m^2 the reward is divided by; ``None``: measured (:func:`measure_scale`)
            over ``scale_episodes`` random episodes of training layouts.
        checkpoint_every: actions between checkpoints (model and replay buffer).
        seed: of the networks, the exploration and the drawn training layouts (and tasks).
        points_per_wavelength, image_size, episode_actions: the environment's grid, sensor image
            (pixels) and episode length (actions; ``None``: the world's 200).
    """

    budget: int = QUICK_BUDGET
    learning_starts: int = 1000
    buffer_size: int | None = None
    batch_size: int = 256
    learning_rate: float = 3e-4
    gamma: float = 0.98
    tau: float = 0.005
    train_freq: int = 1
    gradient_steps: int = 1
    net_arch: tuple = (256, 256)
    image_pixels: int = 16
    image_scale: float = 0.25
    reward_scale: float | None = None
    scale_episodes: int = 1
    checkpoint_every: int = 5000
    seed: int = 0
    points_per_wavelength: float = 20.0
    image_size: int = 64
    episode_actions: int | None = None

    def __post_init__(self):
        def whole(name, low):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}; got {v!r}")
            object.__setattr__(self, name, int(v))

        for name in ("budget", "learning_starts", "batch_size", "train_freq", "gradient_steps", "image_pixels"):
            whole(name, 0 if name == "learning_starts" else 1)
        for name in ("scale_episodes", "checkpoint_every", "image_size"):
            whole(name, 1)
        whole("seed", 0)
        if self.budget < self.learning_starts:
            raise ValueError(
                f"the budget of {self.budget} actions is below learning_starts = {self.learning_starts} actions of "
                "random exploration: SAC would never update; raise the budget or lower learning_starts"
            )
        if self.buffer_size is not None:
            whole("buffer_size", 1)
        if self.episode_actions is not None:
            whole("episode_actions", 2)
        for name, low, high in (("learning_rate", 0.0, math.inf), ("gamma", 0.0, 1.0), ("tau", 0.0, 1.0)):
            v = float(getattr(self, name))
            if not (low < v <= high and math.isfinite(v)):
                raise ValueError(f"{name} must lie in ({low}, {high}]; got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)
        arch = tuple(int(w) for w in self.net_arch)
        if not arch or min(arch) < 1:
            raise ValueError(f"net_arch must be one or more positive layer widths; got {self.net_arch!r}")
        object.__setattr__(self, "net_arch", arch)
        if not (float(self.image_scale) > 0 and math.isfinite(self.image_scale)):
            raise ValueError(f"image_scale must be a positive pressure in Pa; got {self.image_scale!r}")
        if self.reward_scale is not None and not (float(self.reward_scale) > 0 and math.isfinite(self.reward_scale)):
            raise ValueError(
                f"reward_scale must be a positive energy in Pa^2 m^2 (or None: measured); got {self.reward_scale!r}"
            )
        if not float(self.points_per_wavelength) >= 8:
            raise ValueError(
                f"points_per_wavelength must be >= 8 (the FDTD's resolution); got {self.points_per_wavelength}"
            )
        if self.image_size % self.image_pixels:
            raise ValueError(
                f"image_pixels = {self.image_pixels} must divide the sensor image of {self.image_size} pixels "
                "(block averages of whole pixels)"
            )

    @property
    def buffer(self) -> int:
        """Transitions the replay buffer holds."""
        return self.budget if self.buffer_size is None else self.buffer_size

    def settings(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}


#: ``--smoke`` (a coarse grid, 10-action episodes: seconds), ``--quick`` (a quick model's data budget
#: on the default grid) and ``--full`` (a full model's, on the full models' grid).
PRESETS = {
    "smoke": SACConfig(
        budget=300, learning_starts=100, batch_size=32, net_arch=(64, 64), image_pixels=8, checkpoint_every=100,
        points_per_wavelength=8.0, image_size=16, episode_actions=10,
    ),
    "quick": SACConfig(),
    "full": SACConfig(budget=FULL_BUDGET, image_size=128, checkpoint_every=10000),
}  # fmt: skip


# -- what SAC sees ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Preprocessing:
    """The map from the environment's observation to SAC's, and from SAC's action to m/s.

    Attributes:
        lower, upper: the robot state's bounds (m), mapped to -1 and +1.
        max_rate: m/s of an action component at +-1.
        frames, image_size: the environment's sensor frames and their side (pixels).
        image_pixels: side of the pooled image; image_scale: Pa of its ``tanh``.
        task: whether the observation carries the family's task vector (m, divided by ``half_width``).
    """

    lower: tuple
    upper: tuple
    max_rate: float
    frames: int
    image_size: int
    image_pixels: int
    image_scale: float
    task: bool = False
    half_width: float = WORLD.half_width

    def __post_init__(self):
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if lo.shape != hi.shape or lo.ndim != 1 or not (hi > lo).all():
            raise ValueError(
                f"the state bounds must be two vectors with upper > lower (m); got {self.lower}, {self.upper}"
            )
        object.__setattr__(self, "lower", tuple(lo.tolist()))
        object.__setattr__(self, "upper", tuple(hi.tolist()))
        if self.image_size % self.image_pixels:
            raise ValueError(
                f"image_pixels = {self.image_pixels} must divide the sensor image of {self.image_size} pixels"
            )

    @classmethod
    def of(cls, env, cfg: SACConfig) -> "Preprocessing":
        """The maps of a :class:`control.WaveEnv` under ``cfg``."""
        return cls(
            tuple(env.robot.lower),
            tuple(env.robot.upper),
            float(env.robot.max_rate),
            env.n_frames,
            env.image_size,
            cfg.image_pixels,
            cfg.image_scale,
            env.family is not None,
            float(env.world.half_width),
        )

    def space(self) -> spaces.Dict:
        n, p = len(self.lower), self.image_pixels
        out = {
            "image": spaces.Box(-1.0, 1.0, shape=(self.frames, p, p), dtype=np.float32),
            "state": spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32),
        }
        if self.task:
            out["task"] = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        return spaces.Dict(out)

    def observation(self, obs: dict) -> dict:
        """SAC's observation of the environment's ``obs`` (see the module docstring)."""
        image = np.asarray(obs["image"], dtype=np.float64)
        if image.shape != (self.frames, self.image_size, self.image_size):
            raise ValueError(
                f"the sensor image must be ({self.frames}, {self.image_size}, {self.image_size}) pixels; got {image.shape}"
            )
        if ("task" in obs) != self.task:
            raise ValueError(
                "this policy was trained on a family's tasks and the observation carries no task (a fixed-task environment)"
                if self.task
                else "this policy was trained on the fixed task; the observation carries a family's task (family=None to evaluate it)"
            )
        p, k = self.image_pixels, self.image_size // self.image_pixels
        pooled = image.reshape(self.frames, p, k, p, k).mean(axis=(2, 4))
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        state = 2.0 * (np.asarray(obs["state"], dtype=np.float64) - lo) / (hi - lo) - 1.0
        out = {
            "image": np.tanh(pooled / self.image_scale).astype(np.float32),
            "state": np.clip(state, -1.0, 1.0).astype(np.float32),
        }
        if self.task:
            out["task"] = np.clip(np.asarray(obs["task"], dtype=np.float64) / self.half_width, -1, 1).astype(np.float32)
        return out

    def action(self, u) -> np.ndarray:
        """m/s of SAC's action ``u`` in [-1, 1] (gymnasium's ``RescaleAction`` map: +-1 -> +-max_rate)."""
        u = np.clip(np.asarray(u, dtype=np.float64), -1.0, 1.0)
        return self.max_rate * u

    def to_json(self) -> dict:
        return dataclasses.asdict(self) | {"lower": list(self.lower), "upper": list(self.upper)}


class SACObservation(gym.ObservationWrapper):
    """The environment seen through :class:`Preprocessing`."""

    def __init__(self, env, prep: Preprocessing):
        super().__init__(env)
        self.prep = prep
        self.observation_space = prep.space()

    def observation(self, observation):
        return self.prep.observation(observation)


class TrainingStreams(gym.Wrapper):
    """Every reset on the ``train`` layout stream and, for a family, the ``train`` task stream
    (gymnasium's and SB3's automatic resets pass no options): training never sees a test layout or task."""

    def reset(self, *, seed=None, options=None):
        options = dict(options or {})
        for key in ("stream", "task_stream"):
            if options.setdefault(key, "train") != "train":
                raise ValueError(f"SAC trains on the train stream only; got options[{key!r}] = {options[key]!r}")
        return self.env.reset(seed=seed, options=options)


class ScaledReward(gym.RewardWrapper):
    """The reward divided by ``scale`` (Pa^2 m^2): about the task's sense per action for a random policy."""

    def __init__(self, env, scale: float):
        super().__init__(env)
        self.scale = float(scale)

    def reward(self, reward):
        return float(reward) / self.scale


def _check_names(config, task, family):
    get_configuration(config)
    t = get_task(task)
    if family is not None and get_family(family).task != t.name:
        raise ValueError(f"family {family!r} holds {get_family(family).task} tasks; the task asked for is {t.name}")


def base_env(config: str, task: str, family, cfg: SACConfig, incident_cache: bool = True):
    """The :class:`control.WaveEnv` of ``cfg``'s grid, sensor image and episode length."""
    from control.env import WaveEnv

    return WaveEnv(
        config,
        task,
        family=family,
        points_per_wavelength=cfg.points_per_wavelength,
        image_size=cfg.image_size,
        episode_actions=cfg.episode_actions,
        incident_cache=incident_cache,
    )


def measure_scale(env, episodes: int, seed: int) -> float:
    """The mean task signal (Pa^2 m^2) of uniformly random actions over the second half of
    ``episodes`` episodes of ``env`` from training layouts (and, for a family, training tasks):
    measured on the FDTD, the reward's scale."""
    rng = np.random.default_rng([seed, 31])
    column = env.task.column
    means = []
    for e in range(int(episodes)):
        options = {"run": int(rng.integers(0, 2**31 - 1)), "stream": "train"}
        if env.family is not None:
            options.update(task=int(rng.integers(0, env.family.count("train"))), task_stream="train")
        env.reset(seed=int(seed) + e, options=options)
        rate = env.robot.max_rate
        signal = []
        for i in range(env.episode_actions):
            _, _, _, _, info = env.step(rng.uniform(-rate, rate, env.robot.size))
            if i >= env.episode_actions // 2:
                signal.append(info[column])
        means.append(float(np.mean(np.concatenate(signal))))
    scale = float(np.mean(means))
    if not (scale > 0 and math.isfinite(scale)):
        raise RuntimeError(
            f"the random policy's mean {column} is {scale} Pa^2 m^2: no reward scale (the field never arrived?)"
        )
    return scale


def sac_env(config: str, task: str, family, cfg: SACConfig, scale: float, incident_cache: bool = True):
    """The training environment: :class:`control.WaveEnv` on the train streams, SAC's observation,
    actions in [-1, 1] and the reward divided by ``scale`` (Pa^2 m^2). Returns ``(env, prep)``."""
    from gymnasium.wrappers import RescaleAction

    base = base_env(config, task, family, cfg, incident_cache)
    prep = Preprocessing.of(base, cfg)
    env = ScaledReward(SACObservation(TrainingStreams(base), prep), scale)
    return RescaleAction(env, -1.0, 1.0), prep


# -- the run folder --------------------------------------------------------------------------------
def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def _latest(out: Path) -> tuple[int, Path] | None:
    pointer = out / "checkpoint.json"
    if not pointer.exists():
        return None
    rec = json.loads(pointer.read_text())
    return int(rec["actions"]), out / rec["folder"]


def _save_checkpoint(model, out: Path, wall_s: float) -> None:
    steps = int(model.num_timesteps)
    folder = out / "checkpoints" / f"{steps:08d}"
    tmp = folder.with_name(folder.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    model.save(tmp / "model.zip")
    model.save_replay_buffer(tmp / "replay.pkl")
    shutil.rmtree(folder, ignore_errors=True)
    os.replace(tmp, folder)
    old = _latest(out)
    _write_json(out / "checkpoint.json", {"actions": steps, "folder": str(folder.relative_to(out)), "wall_s": wall_s})
    if old is not None and old[1] != folder:
        shutil.rmtree(old[1], ignore_errors=True)


def _record(config, task, family, cfg: SACConfig) -> dict:
    return {"format": _FORMAT, "config": config, "task": get_task(task).name, "family": family, "sac": cfg.settings()}


def _callbacks(bar, extra=None):
    """SB3 callbacks: one that moves ``bar`` each action, then ``extra``."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    class Bar(BaseCallback):
        def _on_step(self) -> bool:
            bar.update(1)
            return True

    return CallbackList([Bar()] + ([extra] if extra is not None else []))


def train_sac(
    config: str,
    task: str,
    family=None,
    out=None,
    cfg: SACConfig | None = None,
    progress: bool = True,
    incident_cache: bool = True,
    callback=None,
):
    """Train SAC on ``config`` and ``task`` (and ``family``'s training tasks) for ``cfg.budget``
    actions in folder ``out``, or resume the run there; returns the trained :class:`SACPolicy`.

    Args:
        config: configuration name; task: ``suppress`` or ``focus``; family: a task family of the
            task (:data:`control.families.FAMILIES` key) or ``None`` (the paper's fixed task).
        out: the run folder (see the module docstring); a folder of other settings is refused.
        cfg: the settings (default ``PRESETS["quick"]``).
        incident_cache: keep the incident field on disk between processes.
        callback: an extra SB3 callback (tests interrupt a run with one).
    """
    cfg = PRESETS["quick"] if cfg is None else cfg
    _check_names(config, task, family)
    if out is None:
        raise ValueError("train_sac needs an output folder (out=...)")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = _record(config, task, family, cfg)
    meta = out / "config.json"
    if meta.exists():
        old = json.loads(meta.read_text())
        there = {k: v for k, v in old.items() if k != "sac"} | {f"sac.{k}": v for k, v in old.get("sac", {}).items()}
        asked = {k: v for k, v in record.items() if k != "sac"} | {f"sac.{k}": v for k, v in record["sac"].items()}
        diff = [k for k in asked if there.get(k) != asked[k]]
        if diff:
            raise ValueError(
                f"{meta} describes another SAC run: "
                + ", ".join(f"{k}: {there.get(k)!r} there, {asked[k]!r} asked" for k in diff)
                + "; choose another folder or the same settings"
            )
        scale, calibration = old["reward_scale"], old.get("calibration_actions", 0)
    else:
        if cfg.reward_scale is None:
            probe = base_env(config, task, family, cfg, incident_cache)
            scale, calibration = (
                measure_scale(probe, cfg.scale_episodes, cfg.seed),
                cfg.scale_episodes * probe.episode_actions,
            )
            del probe
        else:
            scale, calibration = float(cfg.reward_scale), 0
        head, dirty = commit()
        meta_data = record | {
            "reward_scale": scale,
            "reward_scale_source": "given"
            if cfg.reward_scale is not None
            else "measured: random actions, train layouts",
            "calibration_actions": calibration,
            "versions": versions() | {"stable_baselines3": _sb3_version()},
            "commit": head,
            "dirty": dirty,
            "machine": machine(),
            "command": portable(sys.argv),
        }
        _write_json(meta, meta_data)

    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import DummyVecEnv

    latest = _latest(out)
    if (out / "summary.json").exists() and (out / "model.zip").exists():
        return SACPolicy.load(out)  # a finished run (its summary is written last): loaded, not trained further
    env, prep = sac_env(config, task, family, cfg, scale, incident_cache)
    _write_json(out / "policy.json", prep.to_json())
    venv = DummyVecEnv([lambda: env])
    if latest is None:
        model = SAC(
            "MultiInputPolicy",
            venv,
            learning_rate=cfg.learning_rate,
            buffer_size=cfg.buffer,
            learning_starts=cfg.learning_starts,
            batch_size=cfg.batch_size,
            tau=cfg.tau,
            gamma=cfg.gamma,
            train_freq=cfg.train_freq,
            gradient_steps=cfg.gradient_steps,
            policy_kwargs=dict(net_arch=list(cfg.net_arch)),
            seed=cfg.seed,
            device="cpu",
            verbose=0,
        )
        done, wall = 0, 0.0
    else:
        done, folder = latest
        model = SAC.load(folder / "model.zip", env=venv, device="cpu")
        model.load_replay_buffer(folder / "replay.pkl")
        wall = float(json.loads((out / "checkpoint.json").read_text()).get("wall_s", 0.0))
        model.set_random_seed(cfg.seed + 7919 * done)  # fresh layouts and noise after the resume point
        if int(model.num_timesteps) != done:
            raise RuntimeError(f"checkpoint {folder} holds {model.num_timesteps} actions, its record says {done}")
    torch.set_num_threads(1)
    bar = progress_bar(progress, cfg.budget, f"SAC {config} {task}{' family' if family else ''}", "action")
    bar.update(done)
    callbacks = _callbacks(bar, callback)
    start = time.perf_counter()
    try:
        while model.num_timesteps < cfg.budget:
            chunk = min(
                cfg.checkpoint_every - model.num_timesteps % cfg.checkpoint_every, cfg.budget - model.num_timesteps
            )
            model.learn(total_timesteps=chunk, reset_num_timesteps=False, callback=callbacks)
            _save_checkpoint(model, out, wall + time.perf_counter() - start)
    finally:
        bar.close()
    here = time.perf_counter() - start
    model.save(out / "model.tmp.zip")
    os.replace(out / "model.tmp.zip", out / "model.zip")
    summary = {
        "actions": int(model.num_timesteps),
        "budget": cfg.budget,
        "calibration_actions": calibration,
        "replay_transitions": int(model.replay_buffer.size()),
        "wall_s": wall + here,
        "actions_this_process": int(model.num_timesteps) - done,
        "actions_per_s_this_process": (int(model.num_timesteps) - done) / max(here, 1e-9),
        "machine": machine(),
    }
    _write_json(out / "summary.json", summary)
    return SACPolicy(model, prep)


def _sb3_version() -> str | None:
    from importlib import metadata

    try:
        return metadata.version("stable-baselines3")
    except metadata.PackageNotFoundError:
        return None


# -- the trained policy ----------------------------------------------------------------------------
class SACPolicy:
    """A trained SAC actor as a policy of :func:`control.evaluate`: ``act(obs, info)`` maps the
    environment's observation through :class:`Preprocessing` and returns the actor's mean action
    (deterministic) in m/s."""

    name = "sac"

    def __init__(self, model, prep: Preprocessing):
        self.model, self.prep = model, prep

    @classmethod
    def load(cls, path) -> "SACPolicy":
        """The policy of a finished run folder (its ``model.zip`` and ``policy.json``), or of a
        ``model.zip`` file: the run's or a checkpoint's (``checkpoints/<actions>/model.zip``)."""
        from stable_baselines3 import SAC

        path = Path(path)
        model_file = path / "model.zip" if path.is_dir() else path
        # a run folder, its model.zip, or a checkpoint's (checkpoints/<actions>/model.zip)
        maps = [
            f / "policy.json" for f in (model_file.parent, *model_file.parents[1:3]) if (f / "policy.json").exists()
        ]
        if not model_file.exists() or not maps:
            raise ValueError(
                f"{path} holds no finished SAC run (model.zip and policy.json); rerun its training command to resume it, "
                "or pass a checkpoint's model.zip"
            )
        prep = json.loads(maps[0].read_text())
        return cls(SAC.load(model_file, device="cpu"), Preprocessing(**prep))

    def reset(self, run=None) -> None:
        pass

    def act(self, obs, info=None) -> np.ndarray:
        u, _ = self.model.predict(self.prep.observation(obs), deterministic=True)
        return self.prep.action(u)


# -- command line ----------------------------------------------------------------------------------
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", required=True)
    ap.add_argument("--task", required=True)
    ap.add_argument("--family", default=None, help="a task family of the task: train on its training tasks")
    size = ap.add_mutually_exclusive_group()
    for name in PRESETS:
        size.add_argument(f"--{name}", action="store_const", dest="size", const=name)
    ap.add_argument("--budget", type=int, help="environment actions (default the preset's)")
    ap.add_argument("--ppw", type=float, help="FDTD points per wavelength (default the preset's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    cfg = PRESETS[args.size or "quick"]
    changes = {"seed": args.seed}
    if args.budget is not None:
        changes["budget"] = args.budget
    if args.ppw is not None:
        changes["points_per_wavelength"] = args.ppw
    try:
        cfg = dataclasses.replace(cfg, **changes)
        train_sac(args.config, args.task, args.family, args.out, cfg, progress=not args.no_progress)
    except ValueError as e:
        ap.error(str(e))
    print(args.out / "model.zip")


if __name__ == "__main__":
    main()
