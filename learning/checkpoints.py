"""Checkpoints of trained models: the model kinds, the format, the atomic write and the loader.

One owner for what a checkpoint is. A checkpoint is a ``torch.save`` dict:

- ``model`` (a key of :data:`MODELS`), ``architecture`` (:data:`learning.aem.ARCHITECTURES`),
  ``task_conditioned`` (whether the model takes the task; absent: False),
  ``preset`` (:data:`learning.model.PRESETS`), ``spec`` (the dataset's facts the model was built
  from), ``layouts`` (the initial layouts of its dataset), ``norm`` (its :class:`Normalization`),
  ``state`` (the weights), ``epoch``, ``history`` (per-epoch losses) and ``config`` (the training
  record, :class:`learning.TrainConfig` with the episode split);
- and, in ``last.pt`` and ``best.pt`` only, what resuming needs (:data:`RESUME_ONLY`): the optimizer,
  the schedule and the random generators' states. A *slim* checkpoint (a kept epoch, an exported
  model) leaves them out.

Checkpoints written before a field existed load with the defaults below: the ``"mlp"`` robot encoder,
architecture 1, the AEM's source delay at :data:`NO_DELAY`. Loading a model imports neither the
trainer, h5py nor the environment.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from .aem import AEM, AEMNoLayers, AEMNoPML
from .model import DEFAULT_ROBOT_ENCODER, LATEST_ARCHITECTURE, LatentModel, Normalization, parameter_count
from .node import NODE

__all__ = [
    "MODELS",
    "build_model",
    "load_model",
    "read_checkpoint",
    "save_checkpoint",
    "slim_checkpoint",
    "checkpoint_robot_encoder",
    "checkpoint_architecture",
    "checkpoint_task_conditioned",
    "RESUME_ONLY",
]

#: The model kinds: a checkpoint's ``model`` names one (the AEM, its two ablations, the NODE baseline).
MODELS = {"aem": AEM, "aem_nopml": AEMNoPML, "aem_nolayers": AEMNoLayers, "node": NODE}
#: What only resuming a run needs; slim checkpoints leave it out.
RESUME_ONLY = ("optimizer", "scheduler", "rng", "window_rng")
#: The robot encoder of checkpoints written before the choice existed.
ROBOT_ENCODER_BEFORE = "mlp"
#: The architecture of checkpoints written before it was recorded.
ARCHITECTURE_BEFORE = 1
#: The AEM's raw source delay in checkpoints written before it existed (softplus(-30) ~ 1e-13 periods).
NO_DELAY = -30.0


def _check_kind(name: str, where: str = "") -> str:
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r}{where}; valid models are {sorted(MODELS)}")
    return name


def build_model(
    name: str,
    spec: dict,
    norm: Normalization,
    preset: str = "cpu",
    robot_encoder: str = DEFAULT_ROBOT_ENCODER,
    architecture: int = LATEST_ARCHITECTURE,
    task_conditioned: bool = False,
) -> LatentModel:
    """A fresh model of kind ``name`` (a key of :data:`MODELS`; the error lists them) with the robot
    encoder ``robot_encoder`` (one of ``learning.encoders.ROBOT_ENCODERS``) and ``architecture``.

    The NODE gets the AEM's parameter count of the same preset, encoders and architecture as its
    budget (the same size for both, as the paper compares them). ``task_conditioned``: the model
    takes the task as an input (:class:`learning.model.LatentModel`; the NODE's budget is then the
    conditioned AEM's)."""
    cls = MODELS[_check_kind(name)]
    task = dict(task_conditioned=True) if task_conditioned else {}  # the models of before: built as they were
    if cls is NODE:

        def budget():
            return parameter_count(
                AEM(spec, norm, preset, robot_encoder=robot_encoder, architecture=architecture, **task)
            )

        return NODE(spec, norm, preset, robot_encoder=robot_encoder, architecture=architecture, budget=budget, **task)
    return cls(spec, norm, preset, robot_encoder=robot_encoder, architecture=architecture, **task)


def read_checkpoint(path, device: str = "cpu") -> dict:
    """The dict of the checkpoint file ``path`` (its tensors on ``device``), its model kind checked."""
    ck = torch.load(path, map_location=device, weights_only=False)
    _check_kind(ck.get("model"), f" in {path}")
    return ck


def save_checkpoint(path, payload: dict) -> None:
    """Write ``payload`` to ``path`` atomically (a temporary file renamed): an interrupted write
    leaves the previous checkpoint whole."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def slim_checkpoint(ck: dict) -> dict:
    """``ck`` without what only resuming needs (:data:`RESUME_ONLY`), its architecture recorded."""
    slim = {k: v for k, v in ck.items() if k not in RESUME_ONLY}
    slim.setdefault("architecture", checkpoint_architecture(ck))
    return slim


def checkpoint_robot_encoder(ck: dict) -> str:
    """The robot encoder of a loaded checkpoint, from its training configuration (``"mlp"`` for
    those written before the choice existed)."""
    return ck.get("config", {}).get("robot_encoder", ROBOT_ENCODER_BEFORE)


def checkpoint_architecture(ck: dict) -> int:
    """The architecture of a loaded checkpoint (1 for those written before it was recorded)."""
    return ck.get("architecture", ARCHITECTURE_BEFORE)


def checkpoint_task_conditioned(ck: dict) -> bool:
    """Whether a loaded checkpoint's model takes the task (False for those written before the option)."""
    return bool(ck.get("task_conditioned", False))


def model_of(ck: dict, device: str = "cpu") -> LatentModel:
    """A fresh model of the checkpoint's kind, preset, encoder, architecture and normalization
    (its weights not loaded)."""
    return build_model(
        ck["model"],
        ck["spec"],
        Normalization.from_dict(ck["norm"]),
        ck["preset"],
        checkpoint_robot_encoder(ck),
        checkpoint_architecture(ck),
        checkpoint_task_conditioned(ck),
    ).to(device)


def load_model(checkpoint, config: str | None = None, device: str = "cpu") -> LatentModel:
    """The trained model of a checkpoint file, in evaluation mode; ``config`` (a configuration name)
    must match its dataset's. ``model.dataset_layouts`` holds the initial layouts of the model's
    dataset (None in checkpoints written before they were kept)."""
    ck = read_checkpoint(checkpoint, device)
    if config is not None and ck["spec"]["config"] != config:
        raise ValueError(f"{checkpoint} was trained on configuration {ck['spec']['config']}, not {config}")
    model = model_of(ck, device)
    state = dict(ck["state"])
    if "source_delay" in model.state_dict() and "source_delay" not in state:  # written before the AEM's delay
        state["source_delay"] = torch.tensor(NO_DELAY)
    model.load_state_dict(state)
    model.eval()
    model.dataset_layouts = None if ck.get("layouts") is None else np.asarray(ck["layouts"], dtype=float)
    return model
