"""What AEM and NODE share: presets, normalization, the prediction interface.

A model maps (sensor frames before the first action, robot states at the action boundaries,
actions, start time) to the normalized signals ``E_sc / E_ref`` and ``E_focus / E_ref`` at every
FDTD step of the horizon (``E_ref``: the dataset's steady mean of ``E_sc``). ``predict`` is the
protocol MPC plans over: physical units in and out.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from control.families import fixed_task, get_family
from control.scenarios import get_configuration

from .encoders import check_robot_encoder
from .latent import resampling_matrix

__all__ = [
    "LatentModel",
    "Normalization",
    "PRESETS",
    "parameter_count",
    "LATEST_ARCHITECTURE",
    "DEFAULT_ROBOT_ENCODER",
    "TASK_SIZE",
    "fixed_task_vector",
]

#: The task vector's length: ``(xs, ys, x_min, x_max, y_min, y_max)`` m (:meth:`control.families.TaskSpec.vector`).
TASK_SIZE = 6

#: The architecture of new models (:data:`learning.aem.ARCHITECTURES`); a checkpoint records its own,
#: those written before the record are architecture 1.
LATEST_ARCHITECTURE = 3

#: Model sizes. ``cpu``: small enough to train in minutes on 2 cores; ``paper``: the paper's scale
#: (128 x 128 images, 1024 latent elements, about 2.7 M parameters for the AEM).
PRESETS = {
    "cpu": dict(nodes=32, modes=16, channels=(16, 32, 64), hidden=192, robot_hidden=128, latent_steps=8),
    "paper": dict(
        nodes=1024, modes=256, channels=(32, 64, 128, 128, 128), hidden=600, robot_hidden=512, latent_steps=16
    ),
}


#: The robot encoder of new models (``learning.encoders.ROBOT_ENCODERS``); checkpoints written before
#: the choice existed load with ``"mlp"``. ``"pairs"`` (the cylinders and their ordered pairs) since it
#: measured ahead of ``"cylinders"`` on the same data (docs/experiments/relational).
DEFAULT_ROBOT_ENCODER = "pairs"


class Normalization:
    """Scales that bring images and energies to O(1): fixed per dataset (from its training part)
    and stored in checkpoints so that a model sees the same units everywhere."""

    def __init__(self, image: float, energy: float, state_lo, state_hi, rate: float):
        self.image, self.energy, self.rate = float(image), float(energy), float(rate)
        self.state_lo, self.state_hi = np.asarray(state_lo, float), np.asarray(state_hi, float)

    def as_dict(self) -> dict:
        return {
            "image": self.image,
            "energy": self.energy,
            "state_lo": self.state_lo.tolist(),
            "state_hi": self.state_hi.tolist(),
            "rate": self.rate,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Normalization":
        return cls(d["image"], d["energy"], d["state_lo"], d["state_hi"], d["rate"])


def fixed_task_vector(spec: dict) -> np.ndarray:
    """(6,) float64 the task of a dataset's episodes that record none, and a model's default task (m).

    A dataset without a task family ran the paper's fixed task in a ``suppress`` environment, so it
    stands for ``fixed_task("suppress").vector()``: the source at (-10, 0) and Omega as the region
    (its ``E_focus`` column integrates over the quadrant all the same; the vector names the region
    of the task's own signal). A model trained on a family's data defaults to that family's task
    in the paper's fixed world (for ``focus``: the quadrant)."""
    family = spec.get("family")
    task = "suppress" if family is None else get_family(family).task
    return fixed_task(task).vector()


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


class LatentModel(nn.Module):
    """Base: holds the dataset facts and normalization, converts inputs, exposes ``predict``.

    ``task_conditioned``: the model takes the task (its source position and signal region, the
    (B, 6) vector of :meth:`control.families.TaskSpec.vector` in m, divided inside by the half-width
    of Omega) as an input; every prediction method takes an optional ``task`` and defaults to
    :func:`fixed_task_vector`. A model that is not task-conditioned (every checkpoint written
    before the option) checks a task's shape and predicts for its fixed task whatever task is passed.
    """

    name = "latent"

    def __init__(
        self,
        spec: dict,
        norm: Normalization,
        preset: str,
        robot_encoder: str = DEFAULT_ROBOT_ENCODER,
        architecture: int = LATEST_ARCHITECTURE,
        task_conditioned: bool = False,
    ):
        super().__init__()
        if not isinstance(task_conditioned, (bool, np.bool_)):
            raise ValueError(f"task_conditioned is True (the task is an input) or False; got {task_conditioned!r}")
        self.task_conditioned = bool(task_conditioned)
        self.architecture = int(architecture)
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; valid presets are {sorted(PRESETS)}")
        self.robot_encoder = check_robot_encoder(robot_encoder)
        self.spec = {k: spec[k] for k in ("config", "frames", "image_size", "steps_per_action", "state_size", "dt")}
        # where the training data came from (older datasets record no stream)
        self.spec.update({k: spec[k] for k in ("dataset_version", "stream", "seed", "episodes", "family") if k in spec})
        self.norm, self.preset = norm, preset
        self.size = dict(PRESETS[preset])
        self.register_buffer("state_lo", torch.tensor(norm.state_lo, dtype=torch.float32))
        self.register_buffer("state_hi", torch.tensor(norm.state_hi, dtype=torch.float32))
        self.steps_per_action = int(spec["steps_per_action"])  # FDTD steps: the outputs' sampling
        self.latent_steps = int(self.size["latent_steps"])  # latent steps per action
        self._resample = {}
        self.log_scale = nn.Parameter(torch.zeros(2))  # output scale per signal (set by calibrate)
        self.world = _world(spec)  # the world of the dataset's configuration
        self.periods_per_action = float(spec["steps_per_action"] * spec["dt"] * self.world.frequency)
        self.ramp_periods = float(self.world.ramp_periods)
        self.task_scale = float(self.world.half_width)  # m: a task vector over it lies in [-1, 1]
        default = torch.tensor(fixed_task_vector(spec), dtype=torch.float32)
        self.register_buffer("default_task", default, persistent=False)

    def checked_task(self, task, batch: int) -> torch.Tensor:
        """(B, 6) task in m on the model's device: ``task`` (6,) or (B, 6), or None (the default task);
        a ValueError names the shape a task must have."""
        if task is None:
            return self.default_task.expand(batch, -1)
        t = torch.as_tensor(np.asarray(task) if not isinstance(task, torch.Tensor) else task)
        t = t.to(dtype=self.default_task.dtype, device=self.default_task.device)
        if not (t.shape == (TASK_SIZE,) or (t.ndim == 2 and t.shape[1] == TASK_SIZE and t.shape[0] in (1, batch))):
            raise ValueError(
                f"a task is the vector (xs, ys, x_min, x_max, y_min, y_max) in m, of shape ({TASK_SIZE},) or one "
                f"per sequence ({batch}, {TASK_SIZE}); got shape {tuple(t.shape)}"
            )
        if not bool(torch.isfinite(t).all()):
            raise ValueError(f"a task's source and region must be finite m; got {t.tolist()}")
        return t.expand(batch, -1)

    def normalized_task(self, task: torch.Tensor) -> torch.Tensor:
        """(B, 6) task in m -> over the half-width of Omega (15 m): O(1) network inputs."""
        return task / self.task_scale

    def normalized_state(self, states: torch.Tensor) -> torch.Tensor:
        return 2 * (states - self.state_lo) / (self.state_hi - self.state_lo) - 1

    @torch.no_grad()
    def calibrate(self, batch, burn_in: int) -> None:
        """Data-dependent initialization of the output scale: match the mean of the cold-start
        prediction after ``burn_in`` actions to the batch's mean normalized signals (the latent
        energy's scale is otherwise arbitrary, and a badly scaled start trains slowly)."""
        p = next(self.parameters())
        b = len(batch["t0"])
        cold = torch.ones(b, dtype=torch.bool, device=p.device)
        args = (
            batch["images"].to(p.device),
            batch["states"].to(p.device),
            batch["actions"].to(p.device),
            batch["t0"].to(p.device),
            cold,
        )
        pred = self(*args, task=self.checked_task(batch.get("task"), b)) if self.task_conditioned else self(*args)
        k = pred.shape[-1] // batch["actions"].shape[1]
        target = torch.stack([batch["E_sc"], batch["E_focus"]], dim=1).to(p.device) / self.norm.energy
        want, have = target[..., burn_in * k :].mean(dim=(0, 2)), pred[..., burn_in * k :].mean(dim=(0, 2))
        ratio = want / have.clamp(min=1e-30)
        # a channel the model predicts (almost) nothing for, e.g. windows that end before a distant
        # source's wave arrives (a task-conditioned model's delay), says nothing of the scale: leave it
        # (the shipped data need factors up to ~4e5, from predictions ~1e-6: those are kept)
        ratio = torch.where(have > 1e-12, ratio, torch.ones_like(ratio))
        self.log_scale += torch.log(ratio.clamp(min=1e-30))

    def to_output_steps(self, latent_signals: torch.Tensor, n_actions: int) -> torch.Tensor:
        """(B, S, h L + 1) latent samples -> (B, S, h K) at the FDTD steps (linear interpolation),
        times the output scale."""
        key = (n_actions, latent_signals.dtype, latent_signals.device)
        if key not in self._resample:
            self._resample[key] = resampling_matrix(
                n_actions, self.latent_steps, self.steps_per_action, latent_signals.dtype
            ).to(latent_signals.device)
        return torch.exp(self.log_scale)[:, None] * (latent_signals @ self._resample[key])

    def forward(self, images, states, actions, t0, cold=None, task=None):
        """(B, F, S, S) Pa, (B, h+1, n) m, (B, h, n) m/s, (B,) s -> (B, 2, h K) normalized signals.

        ``cold`` (B,) bool starts those samples from the latent state at rest instead of the
        encoded one: exact at t = 0 (no field yet), and the training's cold-start term. ``task``
        (B, 6) m (a task-conditioned model; None: the default task); models that are not
        task-conditioned take none."""
        raise NotImplementedError

    @property
    def reference_energy(self) -> float:
        """``E_ref`` (Pa^2 m^2): the unit of the normalized signals (MPC costs use it)."""
        return self.norm.energy

    def predict_torch(
        self, observation, robot_state, actions, t0: float = 0.0, cold: bool = False, task=None
    ) -> torch.Tensor:
        """Differentiable :meth:`predict`: ``actions`` a torch tensor (B, H, n) m/s, ``robot_state`` (n,)
        or (B, n) m, ``cold`` and ``task`` as in :meth:`predict` -> (B, 2, H K) Pa^2 m^2 (differentiable
        in ``task`` too, for a task-conditioned model given a tensor)."""
        image = observation["image"] if isinstance(observation, dict) else observation
        p = next(self.parameters())
        acts = actions.to(dtype=p.dtype, device=p.device)
        b = acts.shape[0]
        interval = self.periods_per_action / self.world.frequency
        d0 = torch.as_tensor(np.asarray(robot_state), dtype=p.dtype, device=p.device)
        if d0.ndim == 2 and d0.shape[0] != b:
            raise ValueError(
                f"{d0.shape[0]} robot states for {b} action sequences: pass one state (n,) or one per sequence (B, n)"
            )
        d0 = d0.expand(b, -1)[:, None] if d0.ndim == 1 else d0[:, None]  # (B, 1, n)
        states = torch.cat([d0, d0 + interval * torch.cumsum(acts, dim=1)], dim=1)
        img = torch.as_tensor(np.asarray(image), dtype=p.dtype, device=p.device)
        img = img[None] if img.ndim == 3 else img  # one observation: encoded once for all B sequences
        t = torch.full((b,), float(t0), dtype=p.dtype, device=p.device)
        cold = torch.full((b,), bool(cold) or float(t0) <= 0.0, device=p.device)  # before the source: no field
        task = self.checked_task(task, b)  # checked for every model; only a task-conditioned one reads it
        if self.task_conditioned:
            return self(img, states, acts, t, cold, task=task.to(p.dtype)) * self.norm.energy
        return self(img, states, acts, t, cold) * self.norm.energy

    @torch.no_grad()
    def predict(self, observation, robot_state, actions, t0: float = 0.0, cold: bool = False, task=None) -> np.ndarray:
        """MPC protocol: ``observation`` {"image": (F, S, S)} or the frames, ``robot_state`` (n,) or one
        per sequence (B, n), ``actions`` (H, n) or (B, H, n) m/s, ``t0`` the current time (s) -> signals
        (B, 2, H K) in Pa^2 m^2 (E_sc, E_focus) at the FDTD steps. The states follow ``d' = a`` from
        ``robot_state``. ``cold``: start from the latent state at rest instead of the encoded
        observation (the response of a layout on its own, as the goal search asks; always so at t <= 0).
        ``task``: the task vector (6,) or one per sequence (B, 6) in m (``observation["task"]`` of a
        family environment; the planners pass it), None for the model's default task; a model that
        is not task-conditioned ignores it."""
        acts = torch.as_tensor(np.asarray(actions, dtype=np.float32))
        if acts.ndim == 2:
            acts = acts[None]
        return self.predict_torch(observation, robot_state, acts, t0, cold, task).cpu().numpy()


def _world(spec: dict):
    """The world of a dataset's configuration (frequency, source ramp): a model's time axis."""
    return get_configuration(spec["config"]).world
