"""The on-disk format of FDTD episodes (HDF5): paths, writing an episode and a shard, reading them back.

:mod:`learning.generation` runs the episodes and writes them through this module;
:class:`learning.WindowDataset` reads them.

Layout of a dataset folder:

- ``episodes/ep-00012.h5``: one finished episode each, written to a temporary name and renamed
  (atomic), so an interrupted run loses at most the episodes in flight;
- ``shard-003.h5``: worker 3's episodes gathered once all of them exist (written to a temporary
  name and renamed: a finished shard is never half-written), one group ``episode_00012`` per
  episode with datasets chunked per episode and compressed (gzip); the scenario, configuration,
  seed, grid and versions are attributes of the file and of the folder's ``dataset.json``.

Per episode (A actions, K FDTD steps per action, F frames of S x S pixels, n state components):
``images`` (A + 1, F, S, S) float32, the observation before each action and the last one;
``states`` (A + 1, n); ``actions`` (A, n) executed actions (m/s); ``projected`` (A,) bool;
``times``, ``E_sc``, ``E_focus``, ``E_inc`` (A, K): every FDTD step's time (s) and energies (Pa^2 m^2);
in a task family's dataset (``family`` in ``dataset.json``) also ``task`` (6,) float64, the episode's
``(xs, ys, x_min, x_max, y_min, y_max)`` m (:meth:`control.families.TaskSpec.vector`); an episode
without one ran the fixed task (:func:`learning.model.fixed_task_vector`).
"""

from __future__ import annotations

import json
import numbers
import os
from pathlib import Path

import h5py
import numpy as np

__all__ = [
    "dataset_files",
    "read_episode",
    "read_holds",
    "read_task",
    "first_episodes",
    "DATASET_VERSION",
    "FIELDS",
]

DATASET_VERSION = 2  # 2: layouts and random actions from a named stream (``stream`` of the specification)
FIELDS = ("images", "states", "actions", "projected", "times", "E_sc", "E_focus", "E_inc")


def episode_path(folder: Path, episode: int) -> Path:
    return folder / "episodes" / f"ep-{episode:05d}.h5"


def shard_path(folder: Path, worker: int) -> Path:
    return folder / f"shard-{worker:03d}.h5"


def _write_group(group, data, episode):
    for k, v in data.items():
        if k == "chain":
            group.attrs["chain"] = json.dumps(v)
            continue
        group.create_dataset(
            k,
            data=v,
            chunks=v.shape if v.ndim and v.size else None,
            compression="gzip",
            compression_opts=4,
            shuffle=True,
        )
    group.attrs["episode"] = episode


def write_episode(folder: Path, episode: int, data: dict) -> None:
    """Episode ``episode``'s arrays ``data`` (:data:`FIELDS`, and a descent episode's holds and
    ``chain``) to its own file, written to a temporary name and renamed (atomic): an interrupted
    run loses at most the episodes in flight."""
    path = episode_path(folder, episode)
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    with h5py.File(tmp, "w") as f:
        _write_group(f.create_group(f"episode_{episode:05d}"), data, episode)
    os.replace(tmp, path)


def episode_chain(folder: Path, episode: int) -> dict:
    """The ``chain`` record of descent episode ``episode``'s own file (where its chain goes on)."""
    path = episode_path(folder, episode)
    with h5py.File(path, "r") as f:
        return json.loads(f[f"episode_{episode:05d}"].attrs["chain"])


def gather_shard(folder: Path, worker: int, spec: dict, episodes: list[int]) -> Path:
    """Worker ``worker``'s episode files gathered into its shard, the specification ``spec`` as the
    file's attributes (written to a temporary name and renamed: a finished shard is never
    half-written); the episode files are removed after."""
    shard = shard_path(folder, worker)
    tmp = shard.with_name(shard.name + f".{os.getpid()}.tmp")
    with h5py.File(tmp, "w") as out:
        for k, v in spec.items():
            out.attrs[k] = json.dumps(v) if isinstance(v, (dict, list)) else v
        out.attrs["episodes"] = np.asarray(episodes, dtype=np.int64)
        for e in episodes:
            with h5py.File(episode_path(folder, e), "r") as src:
                src.copy(src[f"episode_{e:05d}"], out, name=f"episode_{e:05d}")
    os.replace(tmp, shard)
    for e in episodes:
        episode_path(folder, e).unlink(missing_ok=True)
    return shard


def dataset_files(folder) -> list[Path]:
    """The shards of a dataset folder, checked against its ``dataset.json`` (a clear error names a
    missing or mismatched file)."""
    folder = Path(folder)
    meta = folder / "dataset.json"
    if not meta.exists():
        raise FileNotFoundError(
            f"{meta} not found: {folder} is not a dataset folder (generate one with "
            "learning.generate_dataset or `python -m learning generate`)"
        )
    spec = json.loads(meta.read_text())
    shards = [shard_path(folder, w) for w in range(spec["workers"])]
    missing = [str(s) for s in shards if not s.exists()]
    if missing:
        raise FileNotFoundError(f"dataset {folder} is incomplete: missing {', '.join(missing)} (resume the generation)")
    for s in shards:
        with h5py.File(s, "r") as f:
            for k in ("config", "image_size", "frames", "steps_per_action", "dataset_version", "seed", "stream"):
                if f.attrs[k] != spec[k]:
                    raise ValueError(f"{s} does not match {meta}: {k} = {f.attrs[k]!r} there, {spec[k]!r} here")
            if f.attrs.get("family") != spec.get("family"):
                raise ValueError(
                    f"{s} does not match {meta}: family = {f.attrs.get('family')!r} there, {spec.get('family')!r} here"
                )
    return shards


def first_episodes(source, out, episodes: int) -> list[Path]:
    """The first ``episodes`` episodes of the dataset ``source`` as a dataset folder of their own, ``out``.

    What a shorter run of the same generation would have bought: episode ``e`` of a dataset depends
    on its layout stream, seed and policy and (a descent chain) on the chain's earlier episodes, never
    on the episodes after it, so the first ``n`` episodes of a dataset are the dataset of ``n``
    episodes (a learning curve's nested budgets, without generating them again). ``out``'s
    ``dataset.json`` is ``source``'s with ``episodes = n`` and ``first_of`` naming the source; its
    shards keep the source's sharding. An existing ``out`` of the same source and size is left as it is.

    Args:
        source: a finished dataset folder.
        out: the new folder.
        episodes: how many, in [1, the source's episodes].

    Returns:
        the shard paths of ``out``.
    """
    source, out = Path(source), Path(out)
    shards = dataset_files(source)
    spec = json.loads((source / "dataset.json").read_text())
    total = int(spec["episodes"])
    if isinstance(episodes, bool) or not isinstance(episodes, numbers.Integral) or not 1 <= episodes <= total:
        raise ValueError(f"episodes must be an integer in [1, {total}] (the episodes of {source}); got {episodes!r}")
    spec = dict(spec, episodes=int(episodes), first_of=str(source.resolve()))
    spec.pop("generation_wall_s", None)  # the time of the whole source, not of these episodes
    meta = out / "dataset.json"
    if meta.exists():
        old = json.loads(meta.read_text())
        if {k: old.get(k) for k in ("episodes", "first_of")} != {k: spec[k] for k in ("episodes", "first_of")}:
            raise ValueError(
                f"{out} holds another dataset (episodes {old.get('episodes')!r}, first_of {old.get('first_of')!r}); "
                "choose another folder"
            )
        return dataset_files(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for w, path in enumerate(shards):
        dest = shard_path(out, w)
        tmp = dest.with_name(dest.name + f".{os.getpid()}.tmp")
        with h5py.File(path, "r") as src, h5py.File(tmp, "w") as f:
            kept = [int(e) for e in src.attrs["episodes"] if int(e) < episodes]
            for k, v in src.attrs.items():
                f.attrs[k] = v
            f.attrs["episodes"] = np.asarray(kept, dtype=np.int64)
            f.attrs["first_of"] = str(path.resolve())
            for e in kept:
                src.copy(src[f"episode_{e:05d}"], f, name=f"episode_{e:05d}")
        os.replace(tmp, dest)
        written.append(dest)
    tmp = meta.with_name(meta.name + f".{os.getpid()}.tmp")  # last, atomically: a folder with it is finished
    tmp.write_text(json.dumps(spec, indent=2))
    os.replace(tmp, meta)
    return written


def read_episode(path, episode: int) -> dict:
    """All arrays of one episode of a shard."""
    with h5py.File(path, "r") as f:
        g = f[f"episode_{episode:05d}"]
        return {k: g[k][()] for k in FIELDS}


def read_task(path, episode: int) -> np.ndarray | None:
    """(6,) float64 the task vector (m) one episode of a shard recorded (a family dataset's), or None."""
    with h5py.File(path, "r") as f:
        g = f[f"episode_{episode:05d}"]
        return g["task"][()] if "task" in g else None


def read_holds(path, episode: int) -> dict:
    """The measured holds of one descent episode of a shard: ``states`` (m, n) m, ``values`` (m,)
    the task's signal measured over each hold's last actions (Pa^2 m^2), ``accepted`` (m,) bool,
    ``kinds`` (m,) str (incumbent, candidate, migrant, restart) and ``chain`` (its task, where it goes on)."""
    with h5py.File(path, "r") as f:
        g = f[f"episode_{episode:05d}"]
        if "chain" not in g.attrs:
            raise ValueError(f"episode {episode} of {path} was not made by the descent data policy: it has no holds")
        return dict(
            states=g["hold_states"][()],
            values=g["hold_values"][()],
            accepted=g["hold_accepted"][()],
            kinds=np.array([k.decode() for k in g["hold_kinds"][()]]),
            chain=json.loads(g.attrs["chain"]),
        )
