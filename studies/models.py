"""Trained models for the studies: shipped checkpoints with a manifest, or trained on the spot.

A models folder holds ``<config>/<model>.pt`` (a slim checkpoint: weights, dataset facts,
normalization, training configuration and history; no optimizer state) and ``MANIFEST.json``,
which says for each checkpoint how it was produced: the dataset's specification
(``dataset.json``), the training configuration, the best validation loss, the file's SHA-256 and
the commands that reproduce it. ``studies/checkpoints/quick`` ships with the project and serves
``python -m studies table1 --quick``; ``--retrain`` (or ``--full``) trains new ones in the output
folder with the same functions (:func:`train_models`).
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import torch

from learning.datasets import generate_dataset
from learning.model import DEFAULT_ROBOT_ENCODER
from learning.train import load_model, train
from scatter.provenance import versions

__all__ = ["SHIPPED", "train_models", "export_models", "load_models", "check_model", "file_sha256"]

#: Checkpoints that ship with the project, one folder per study preset.
SHIPPED = Path(__file__).parent / "checkpoints"


def file_sha256(path) -> str:
    """SHA-256 of a file (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _commit() -> str | None:
    """The git commit of the code, if it runs from a checkout."""
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def _commands(config: str, name: str, data: dict, training: dict) -> list[str]:
    gen = (f"python -m learning generate --config {config} --out data/{config} --episodes {data['episodes']} "
           f"--seed {data['seed']} --image-size {data['image_size']} --ppw {data['points_per_wavelength']:g} "
           f"--workers {data['workers']}")
    fit = (f"python -m learning train --data data/{config} --model {name} --out models/{config}/{name} "
           f"--preset {training['preset']} --horizon {training['horizon']} --epochs {training['epochs']} "
           f"--steps-per-epoch {training['steps_per_epoch']} --batch {training['batch']} --lr {training['lr']:g} "
           f"--seed {training['seed']} --robot-encoder {training.get('robot_encoder', 'mlp')}")
    return [gen, fit]


def export_models(runs: dict, dest, notes: str | None = None) -> Path:
    """Write slim checkpoints and ``MANIFEST.json`` to ``dest``.

    Args:
        runs: ``{(config, model): (training folder, dataset folder)}``; the training folder holds
            ``best.pt`` and ``config.json`` (:func:`learning.train`), the dataset folder ``dataset.json``.
        dest: the models folder to write.
        notes: free text kept in the manifest (how the code differed, if it did).
    """
    dest = Path(dest)
    manifest = {"format": 1, "written_by": "studies.models.export_models", "versions": versions(),
                "commit": _commit(), "notes": notes, "models": {}}
    for (config, name), (folder, data) in sorted(runs.items()):
        ck = torch.load(Path(folder) / "best.pt", map_location="cpu", weights_only=False)
        slim = {k: ck[k] for k in ("model", "preset", "spec", "norm", "state", "epoch", "history", "config")}
        path = dest / config / f"{name}.pt"
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        torch.save(slim, tmp)
        tmp.replace(path)
        spec = json.loads((Path(data) / "dataset.json").read_text())
        training = dict(ck["config"])
        for k in ("train_episodes", "val_episodes"):
            training.pop(k, None)
        vals = [h["val"] for h in ck["history"] if h.get("val") is not None]
        manifest["models"][f"{config}/{name}"] = {
            "file": f"{config}/{name}.pt", "sha256": file_sha256(path), "config": config, "model": name,
            "parameters": training.get("parameters"), "best_validation_mse": min(vals) if vals else None,
            "epochs_trained": len(ck["history"]), "dataset": {k: v for k, v in spec.items() if k != "versions"},
            "training": training, "commands": _commands(config, name, spec, training),
        }
    (dest / "MANIFEST.json").write_text(json.dumps(manifest, indent=2, default=str))
    return dest


def check_model(model, config: str, image_size: int, dt: float, source: str) -> None:
    """Refuse a model whose dataset does not match the environment a study runs it in."""
    spec = model.spec
    if spec["config"] != config:
        raise ValueError(f"{source} was trained on configuration {spec['config']}, not {config}")
    if int(spec["image_size"]) != int(image_size) or abs(float(spec["dt"]) - float(dt)) > 1e-12 * max(dt, 1.0):
        raise ValueError(f"{source} was trained on {spec['image_size']} px images with an FDTD step of {spec['dt']} s; "
                         f"this study runs {image_size} px at {dt} s: retrain (--retrain) or pass matching --models")


def load_models(folder, configs, names, *, image_size: int, dt: float, device: str = "cpu") -> dict:
    """``{(config, name): (path, sha256)}`` of the checkpoints of a models folder, each checked
    against its manifest entry (SHA-256) and, loaded, against the study's environment
    (:func:`check_model`)."""
    folder = Path(folder)
    manifest_path = folder / "MANIFEST.json"
    if not manifest_path.exists():
        raise FileNotFoundError(f"{manifest_path} not found: {folder} is not a models folder (train with --retrain)")
    manifest = json.loads(manifest_path.read_text())["models"]
    models = {}
    for config in configs:
        for name in names:
            key = f"{config}/{name}"
            if key not in manifest:
                raise FileNotFoundError(f"{manifest_path} has no {key} model (it lists {sorted(manifest)}); "
                                        "train one with --retrain")
            path = folder / manifest[key]["file"]
            if not path.exists():
                raise FileNotFoundError(f"{path} is listed in {manifest_path} but missing")
            sha = file_sha256(path)
            if sha != manifest[key]["sha256"]:
                raise ValueError(f"{path} does not match its SHA-256 in {manifest_path}: the file was changed")
            check_model(load_model(path, device=device), config, image_size, dt, str(path))
            models[(config, name)] = (path, sha)
    return models


def train_models(out, configs, names, *, data: dict, training: dict, seed: int = 0, workers: int = 2,
                 scheduler: str | None = None, device: str = "cpu", progress: bool = True) -> Path:
    """Generate (or resume) each configuration's random-policy dataset under ``out/data`` and train
    (or resume) each model under ``out/training``; export them to ``out/models`` (returned).

    Args:
        data: ``episodes, actions, image_size, points_per_wavelength`` of the datasets.
        training: ``preset, horizon, epochs, steps_per_epoch, batch, lr`` (and ``robot_encoder``) of
            :func:`learning.train`.
    """
    out = Path(out)
    runs = {}
    for config in configs:
        folder = out / "data" / config
        generate_dataset(config, folder, data["episodes"], seed=seed, image_size=data["image_size"],
                         points_per_wavelength=data["points_per_wavelength"], actions=data.get("actions"),
                         workers=workers, scheduler=scheduler, progress=progress)
        for name in names:
            run = out / "training" / config / name
            # resume=True: a finished run is loaded and left as it is, an interrupted one continues
            train(folder, run, name, preset=training["preset"], horizon=training["horizon"], epochs=training["epochs"],
                  steps_per_epoch=training["steps_per_epoch"], batch=training["batch"], lr=training["lr"], seed=seed,
                  resume=True, device=device, progress=progress,
                  robot_encoder=training.get("robot_encoder", DEFAULT_ROBOT_ENCODER))
            runs[(config, name)] = (run, folder)
    dest = out / "models"
    if dest.exists():
        shutil.rmtree(dest)
    return export_models(runs, dest)
