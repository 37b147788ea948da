"""Trained models for the studies: shipped checkpoints with a manifest, or trained on the spot.

A models folder holds ``<config>/<model>-seed<k>.pt``, one per training seed ``k`` (a slim
checkpoint: weights, dataset facts and initial layouts, normalization, training configuration and
history; no optimizer state) and ``MANIFEST.json``, which says for each checkpoint how it was
produced: the dataset's specification (``dataset.json``), the training configuration, the best
validation loss, the file's SHA-256 and the commands that reproduce it. Training seed ``k`` trains
on its own dataset, drawn from family ``k`` of the training stream, from its own initialization:
the models of one configuration are independent.

Before a study uses a model it checks that the model's dataset is held out from the evaluation
(:func:`check_held_out`): a dataset drawn from the evaluation's stream, or any of its initial
layouts within 1e-9 m of an evaluation layout (identical cylinders relabelled counting as the
same layout), is refused with the file named. ``studies/checkpoints/quick`` ships with the project and serves
``python -m studies table1 --quick``; ``--retrain`` (or ``--full``) trains new ones in the output
folder with the same functions (:func:`train_models`).
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np

from common.provenance import commit, portable, versions
from learning.checkpoints import load_model, read_checkpoint, save_checkpoint, slim_checkpoint
from learning.model import DEFAULT_ROBOT_ENCODER, LATEST_ARCHITECTURE

from ._study import map_tasks

__all__ = [
    "SHIPPED",
    "train_models",
    "export_models",
    "load_models",
    "check_model",
    "check_held_out",
    "file_sha256",
    "model_key",
    "OVERLAP_TOL",
]

#: Checkpoints that ship with the project, one folder per study preset.
SHIPPED = Path(__file__).parent / "checkpoints"
#: Distance (m, largest state component) below which two layouts count as the same.
OVERLAP_TOL = 1e-9


def model_key(config: str, name: str, training_seed: int) -> str:
    """The manifest key (and file stem) of one trained model: ``P2/aem/seed1``."""
    return f"{config}/{name}/seed{int(training_seed)}"


def file_sha256(path) -> str:
    """SHA-256 of a file (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _generate_command(config: str, data: dict, folder: str) -> str:
    gen = (
        f"python -m learning generate --config {config} --out {folder} --episodes {data['episodes']} "
        f"--seed {data['seed']} --stream {data['stream']} --image-size {data['image_size']} "
        f"--ppw {data['points_per_wavelength']:g} --workers {data['workers']} --policy {data.get('policy', 'random')}"
    )
    if data.get("policy") == "descent":
        opts = dict(data["policy_options"])
        gen += f" --tasks {' '.join(opts.pop('tasks'))} --chains {opts.pop('chains')}"
        if opts:
            gen += " --descent " + " ".join(f"{k}={v}" for k, v in sorted(opts.items()))
    if data.get("family") is not None:
        gen += f" --family {data['family']}"
    return gen


def _commands(config: str, name: str, data: dict, training: dict, joined=()) -> list[str]:
    folder = f"data/{config}/seed{data['seed']}"
    gens = [_generate_command(config, data, folder)]
    folders = [folder]
    for extra in joined:
        folders.append(f"data/{config}/{extra.get('policy', 'random')}{extra['seed']}")
        gens.append(_generate_command(config, extra, folders[-1]))
    fit = (
        f"python -m learning train --data {' '.join(folders)} --model {name} --out models/{config}/{name}/seed{training['seed']} "
        f"--preset {training['preset']} --horizon {training['horizon']} --epochs {training['epochs']} "
        f"--steps-per-epoch {training['steps_per_epoch']} --batch {training['batch']} --lr {training['lr']:g} "
        f"--seed {training['seed']} --robot-encoder {training.get('robot_encoder', 'mlp')} "
        f"--log-weight {training.get('log_weight', 0.0):g} --architecture {training['architecture']} "
        f"--warmup {training.get('warmup', 0)}"
    )
    if training.get("task_conditioned"):
        fit += " --task-conditioned"
    return [*gens, fit]


def export_models(runs: dict, dest, notes: str | None = None) -> Path:
    """Write slim checkpoints and ``MANIFEST.json`` to ``dest``.

    Args:
        runs: ``{(config, model, training seed): (training folder, dataset folder)}``; the training
            folder holds ``best.pt`` and ``config.json`` (:func:`learning.train`), the dataset
            folder ``dataset.json`` (or a list of dataset folders the model was trained on, joined:
            the first is its ``dataset``, the others its ``joined`` datasets).
        dest: the models folder to write.
        notes: free text kept in the manifest (how the code differed, if it did).
    """
    dest = Path(dest)
    manifest = {
        "format": 1,
        "written_by": "studies.models.export_models",
        "versions": versions(),
        "commit": commit()[0],
        "notes": notes,
        "models": {},
    }
    for (config, name, tseed), (folder, data) in sorted(runs.items()):
        ck = read_checkpoint(Path(folder) / "best.pt")
        # the records committed with a model name no folder of the machine: paths relative to here
        slim = dict(slim_checkpoint(ck), config=portable(ck["config"]), spec=portable(ck["spec"]))
        key = model_key(config, name, tseed)
        path = dest / config / f"{name}-seed{int(tseed)}.pt"
        path.parent.mkdir(parents=True, exist_ok=True)
        save_checkpoint(path, slim)
        folders = [Path(d) for d in data] if isinstance(data, (list, tuple)) else [Path(data)]
        spec = portable(json.loads((folders[0] / "dataset.json").read_text()))
        joined = [
            {k: v for k, v in portable(json.loads((f / "dataset.json").read_text())).items() if k != "versions"}
            for f in folders[1:]
        ]
        training = dict(slim["config"])
        training.setdefault("architecture", slim["architecture"])  # runs written before TrainConfig held it
        for k in ("train_episodes", "val_episodes"):
            training.pop(k, None)
        vals = [h["val"] for h in ck["history"] if h.get("val") is not None]
        manifest["models"][key] = {
            "file": str(path.relative_to(dest)),
            "sha256": file_sha256(path),
            "config": config,
            "model": name,
            "training_seed": int(tseed),
            "parameters": training.get("parameters"),
            "best_validation_mse": min(vals) if vals else None,
            "epochs_trained": len(ck["history"]),
            "dataset": {k: v for k, v in spec.items() if k != "versions"},
            **({"joined": joined} if joined else {}),
            "training": training,
            "commands": _commands(config, name, spec, training, joined),
        }
    (dest / "MANIFEST.json").write_text(json.dumps(manifest, indent=2, default=str))
    return dest


def check_model(model, config: str, image_size: int, dt: float, source: str) -> None:
    """Refuse a model whose dataset does not match the environment a study runs it in."""
    spec = model.spec
    if spec["config"] != config:
        raise ValueError(f"{source} was trained on configuration {spec['config']}, not {config}")
    if int(spec["image_size"]) != int(image_size) or abs(float(spec["dt"]) - float(dt)) > 1e-12 * max(dt, 1.0):
        raise ValueError(
            f"{source} was trained on {spec['image_size']} px images with an FDTD step of {spec['dt']} s; "
            f"this study runs {image_size} px at {dt} s: retrain (--retrain) or pass matching --models"
        )


def check_held_out(model, layouts, stream: str, source: str) -> None:
    """Refuse a model whose dataset is not held out from an evaluation.

    Args:
        model: a loaded model (its ``spec`` names the dataset's layout stream, its
            ``dataset_layouts`` (E, n) are the initial layouts it was trained on).
        layouts: (R, n) the evaluation's initial layouts.
        stream: the evaluation's layout stream.
        source: the file, named in the error.
    """
    spec = model.spec
    if "stream" not in spec or getattr(model, "dataset_layouts", None) is None:
        raise ValueError(
            f"{source} was trained on a dataset written before layouts came from named streams "
            f"(dataset version {spec.get('dataset_version')}): nothing shows its layouts are held out "
            "from the evaluation; retrain it (--retrain) on a training-stream dataset"
        )
    if spec["stream"] == stream:
        raise ValueError(
            f"{source} was trained on episodes of the {stream!r} stream, which this evaluation draws its "
            "layouts from; retrain it on a training-stream dataset (--stream train)"
        )
    from control.scenarios import get_configuration

    cfg = get_configuration(spec["config"])
    dist = cfg.closest_distance(np.asarray(layouts, float), model.dataset_layouts)
    close = np.flatnonzero(dist <= OVERLAP_TOL)
    if close.size:
        raise ValueError(
            f"{source} was trained on the initial layouts of evaluation runs {close.tolist()} (within "
            f"{OVERLAP_TOL:g} m, cylinders relabelled); retrain it on layouts held out from the evaluation"
        )


def load_models(
    folder,
    configs,
    names,
    *,
    image_size: int,
    dt: float,
    device: str = "cpu",
    training_seeds: int = 1,
    layouts: dict | None = None,
    stream: str = "test",
) -> dict:
    """The checkpoints of a models folder, each checked against its manifest entry (SHA-256) and,
    loaded, against the study's environment (:func:`check_model`) and its evaluation layouts
    (:func:`check_held_out`).

    Args:
        training_seeds: the fewest training seeds each (configuration, model) must have.
        layouts: ``{config: (R, n) evaluation layouts}``; None skips the overlap check.
        stream: the evaluation's layout stream.

    Returns:
        ``{(config, name): [(training seed, path, sha256), ...]}``, sorted by training seed.
    """
    folder = Path(folder)
    manifest_path = folder / "MANIFEST.json"
    if not manifest_path.exists():
        raise FileNotFoundError(f"{manifest_path} not found: {folder} is not a models folder (train with --retrain)")
    manifest = json.loads(manifest_path.read_text())["models"]
    models = {}
    for config in configs:
        for name in names:
            entries = sorted(
                (
                    (int(e["training_seed"]), e)
                    for e in manifest.values()
                    if e.get("config") == config and e.get("model") == name and "training_seed" in e
                ),
                key=lambda ke: ke[0],
            )
            if len(entries) < training_seeds:
                have = [k for k, _ in entries]
                raise FileNotFoundError(
                    f"{manifest_path} has {len(entries)} training seed(s) of {config}/{name} ({have}); this study needs "
                    f"at least {training_seeds} (it lists {sorted(manifest)}): train them with --retrain"
                )
            found = []
            for k, entry in entries:
                path = folder / entry["file"]
                if not path.exists():
                    raise FileNotFoundError(f"{path} is listed in {manifest_path} but missing")
                sha = file_sha256(path)
                if sha != entry["sha256"]:
                    raise ValueError(f"{path} does not match its SHA-256 in {manifest_path}: the file was changed")
                model = load_model(path, device=device)
                check_model(model, config, image_size, dt, str(path))
                if layouts is not None:
                    check_held_out(model, layouts[config], stream, str(path))
                found.append((k, path, sha))
            models[(config, name)] = found
    return models


#: A recipe's settings a training takes as they are, and those recipes written before them lacked.
_RECIPE = ("preset", "horizon", "epochs", "steps_per_epoch", "batch", "lr")
_RECIPE_BEFORE = dict(
    warmup=0, robot_encoder=DEFAULT_ROBOT_ENCODER, log_weight=0.0, architecture=LATEST_ARCHITECTURE, keep_epochs=False
)


def recipe(training: dict) -> dict:
    """The :class:`learning.TrainConfig` settings of a training recipe (a preset's, or a manifest
    entry's ``training``), with the defaults of recipes written before a setting existed.

    A recipe's ``family`` (a task family of :data:`control.families.FAMILIES`; absent or None: the
    fixed task, as every shipped recipe) makes its models task-conditioned
    (``task_conditioned=True``) and, in :func:`train_models`, their datasets the family's."""
    missing = [k for k in _RECIPE if k not in training]
    if missing:
        raise ValueError(
            f"a training recipe needs {list(_RECIPE)}; this one lacks {missing} (it has {sorted(training)})"
        )
    out = {k: training[k] for k in _RECIPE} | {k: training.get(k, v) for k, v in _RECIPE_BEFORE.items()}
    if training.get("family") is not None:
        from control.families import get_family

        get_family(training["family"])  # the error lists the families
        out["task_conditioned"] = True
    return out


def _train_one(folder, run, name, training: dict, seed: int, device: str, progress: bool, threads: int | None):
    from learning.training import train  # here: importing a models folder's helpers loads no trainer

    # resume=True: a finished run is loaded and left as it is, an interrupted one continues
    train(
        folder,
        run,
        name,
        seed=int(seed),
        resume=True,
        device=device,
        progress=progress,
        threads=threads,
        **recipe(training),
    )
    return str(run)


def train_models(
    out,
    configs,
    names,
    *,
    data: dict,
    training: dict,
    seeds=(0,),
    workers: int = 2,
    scheduler: str | None = None,
    device: str = "cpu",
    progress: bool = True,
) -> Path:
    """For each configuration and training seed ``k``, generate (or resume) a dataset (policy ``data["policy"]``)
    of family ``k`` of the training stream under ``out/data/<config>/seed<k>`` and train (or
    resume) each model on it with seed ``k`` under ``out/training/<config>/<model>/seed<k>``;
    export them to ``out/models`` (returned).

    Args:
        data: ``episodes, actions, image_size, points_per_wavelength`` (and ``policy``, default
            ``random``) of the datasets; with ``descent`` (``episodes``, ``seed``, ``chains``, ``tasks``
            and the policy's settings) a descent dataset per configuration
            (:class:`control.DescentPolicy`, under ``out/data/<config>/descent<seed>``), shared by the
            training seeds and joined to each seed's own dataset.
        training: ``preset, horizon, epochs, steps_per_epoch, batch, lr`` (and ``robot_encoder``) of
            :func:`learning.train`; with ``family`` (:func:`recipe`) every seed's dataset is that task
            family's (episode e runs its training task e mod count), so is the descent set (chain c
            improves training task c mod count: ``tasks`` the family's kind, ``chains`` a multiple of
            its training tasks), and the models are task-conditioned.
        seeds: the training seeds.
        workers: dataset workers, and models trained at a time on the CPU (one thread each).
    """
    out = Path(out)
    grid = dict(
        image_size=data["image_size"], points_per_wavelength=data["points_per_wavelength"], actions=data.get("actions")
    )
    gen = dict(grid, workers=workers, scheduler=scheduler, progress=progress, stream="train")
    from learning.generation import generate_dataset  # here: the environment loads only where data are made

    def dataset(config, folder, episodes, seed, policy, options=None, family=None) -> Path:
        task = {} if family is None else {"family": family}  # the generation of before without a family
        generate_dataset(config, folder, episodes, seed=int(seed), policy=policy, policy_options=options, **gen, **task)
        return folder

    runs = {}
    descent = data.get("descent")
    for config in configs:
        shared = []  # the configuration's descent set, generated (or resumed) once for every seed
        if descent:
            options = {k: v for k, v in descent.items() if k not in ("episodes", "seed")}
            folder = out / "data" / config / f"descent{int(descent['seed'])}"
            family = training.get("family")  # a family's chains: one per training task (tasks = [its kind])
            shared = [dataset(config, folder, descent["episodes"], descent["seed"], "descent", options, family)]
        for k in seeds:
            own = out / "data" / config / f"seed{int(k)}"
            dataset(config, own, data["episodes"], k, data.get("policy", "random"), family=training.get("family"))
            for name in names:
                runs[(config, name, int(k))] = (out / "training" / config / name / f"seed{int(k)}", [own, *shared])
    jobs = sorted(runs.items(), key=lambda kv: kv[0][1] != "node")  # NODE trains slowest: first
    parallel = workers > 1 and device == "cpu" and len(jobs) > 1  # side by side, one thread each, no bars
    fits = [
        (datasets, run, name, training, k, device, progress and not parallel, 1 if parallel else None)
        for (_, name, k), (run, datasets) in jobs
    ]
    list(map_tasks(lambda job: _train_one(*job), fits, workers if parallel else 1))
    dest = out / "models"
    if dest.exists():
        shutil.rmtree(dest)
    return export_models(runs, dest)
