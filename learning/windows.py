"""A torch ``Dataset`` of windows of ``h`` consecutive actions from HDF5 episodes.

Files open lazily, once per process (a DataLoader worker forked after construction reopens them),
so the dataset can be shared by forked workers. Each episode is decompressed once per process and
kept in memory up to ``cache_bytes`` (default 2 GiB; a quick dataset of 64 episodes at 32 x 32
pixels holds ~160 MB): the shards are chunked per episode, so reading a window from the file
decompresses its whole episode, which made reading, not the models, the cost of training. A window starting at action ``i`` holds the
observation before action ``i`` (the model's input), the robot states ``d_i .. d_{i+h}``, the
actions ``a_i .. a_{i+h-1}`` and the targets of the ``h K`` FDTD steps that follow.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from control.scenarios import get_configuration

from .datasets import dataset_files
from .model import Normalization, fixed_task_vector

__all__ = ["WindowDataset"]


#: Episode numbering of a dataset over several folders: folder j's episode e is j * EPISODE_STRIDE + e.
EPISODE_STRIDE = 1_000_000
#: What the folders of one window dataset must share.
_SAME = ("config", "image_size", "frames", "actions", "steps_per_action", "dt", "state_size", "dataset_version")


class WindowDataset(Dataset):
    """Windows of ``horizon`` actions over the episodes of a dataset folder.

    Args:
        folder: dataset folder (``dataset.json`` and shards), or a list of them (their grids,
            sizes and configuration the same) whose episodes are joined.
        horizon: actions per window (the training horizon; default 20).
        episodes: optional list of episode indices to use (train / validation splits).
        stride: spacing of window starts, actions.

    Items are dicts of float32 tensors: ``images`` (F, S, S), ``state`` (n,), ``states`` (h+1, n),
    ``actions`` (h, n), ``E_sc``, ``E_focus``, ``E_inc`` (h K,), ``t0`` () the window's start time (s),
    ``task`` (6,) the episode's task vector (m; a family dataset's own, otherwise the fixed task's
    :func:`learning.model.fixed_task_vector`).
    """

    def __init__(self, folder, horizon: int = 20, episodes=None, stride: int = 1, cache_bytes: int = 2 << 30):
        folders = [Path(f) for f in folder] if isinstance(folder, (list, tuple)) else [Path(folder)]
        if not folders:
            raise ValueError("a window dataset needs at least one dataset folder")
        self.folder = folders[0]
        self.folders = folders
        self.spec = json.loads((self.folder / "dataset.json").read_text())
        self.files, self.offsets = [], []  # episode e of folder j is episode j * EPISODE_STRIDE + e here
        for j, f in enumerate(folders):
            spec = json.loads((f / "dataset.json").read_text()) if j else self.spec
            differ = [k for k in _SAME if spec.get(k) != self.spec.get(k)]
            if differ:
                raise ValueError(
                    f"{f} cannot be joined with {self.folder}: "
                    + ", ".join(f"{k} = {spec.get(k)!r} there, {self.spec.get(k)!r} here" for k in differ)
                )
            for path in dataset_files(f):
                self.files.append(path)
                self.offsets.append(j * EPISODE_STRIDE)
        # what an episode without a task record ran: the fixed task of a suppress environment (a
        # family dataset records every episode's task)
        self.fixed_task = fixed_task_vector({})
        self.horizon = int(horizon)
        actions = self.spec["actions"]
        if not 1 <= self.horizon <= actions:
            raise ValueError(f"horizon must lie in [1, {actions}] actions for {self.folder}; got {horizon}")
        self.index = []  # (file, episode in its file, start)
        wanted = None if episodes is None else set(int(e) for e in episodes)
        for fi, path in enumerate(self.files):
            with h5py.File(path, "r") as f:
                for e in f.attrs["episodes"]:
                    if wanted is None or int(e) + self.offsets[fi] in wanted:
                        self.index += [(fi, int(e), s) for s in range(0, actions - self.horizon + 1, stride)]
        self._handles, self._pid = {}, None
        self.cache_bytes, self._cache, self._cached = int(cache_bytes), {}, 0

    def __len__(self):
        return len(self.index)

    def _file(self, fi):
        if self._pid != os.getpid():  # after a fork: fresh handles
            self._handles, self._pid = {}, os.getpid()
            self._cache, self._cached = {}, 0
        if fi not in self._handles:
            self._handles[fi] = h5py.File(self.files[fi], "r")
        return self._handles[fi]

    def episodes(self) -> list[int]:
        """The episodes of the windows (folder j's episode e as ``j * EPISODE_STRIDE + e``)."""
        return sorted({e + self.offsets[fi] for fi, e, _ in self.index})

    def _episode(self, fi: int, e: int):
        """The arrays of episode ``e`` of file ``fi``: decompressed once and cached while the cache
        has room, otherwise the HDF5 group itself (read per window)."""
        key = (fi, e)
        g = self._file(fi)[f"episode_{e:05d}"]
        if key in self._cache:
            return self._cache[key]
        size = sum(g[k].size * g[k].dtype.itemsize for k in g)
        if self._cached + size > self.cache_bytes:
            return g
        arrays = {k: g[k][()] for k in g}
        self._cache[key], self._cached = arrays, self._cached + size
        return arrays

    def initial_layouts(self) -> np.ndarray:
        """(E, n) the initial robot state of every episode of this dataset (its layouts drawn from
        the dataset's layout stream), whatever the ``episodes`` selection."""
        out = []
        for path in self.files:
            with h5py.File(path, "r") as f:
                out += [f[f"episode_{int(e):05d}"]["states"][0] for e in f.attrs["episodes"]]
        return np.array(out, dtype=float)

    def __getitem__(self, i):
        fi, e, s = self.index[i]
        g = self._episode(fi, e)
        h = self.horizon
        out = {
            "images": g["images"][s],
            "state": g["states"][s],
            "states": g["states"][s : s + h + 1],
            "actions": g["actions"][s : s + h],
            "E_sc": g["E_sc"][s : s + h].ravel(),
            "E_focus": g["E_focus"][s : s + h].ravel(),
            "E_inc": g["E_inc"][s : s + h].ravel(),
            "t0": np.float64(g["times"][s, 0] - self.spec["dt"]),
            "task": g["task"][()] if "task" in g else self.fixed_task,
        }
        return {k: torch.as_tensor(np.asarray(v, dtype=np.float32)) for k, v in out.items()}

    def normalization(self) -> Normalization:
        """Scales from this dataset's episodes: the RMS image value and the mean ``E_sc`` over the
        second half of each episode (near steady state)."""
        sq, count, energy = 0.0, 0, []
        for fi, path in enumerate(self.files):
            f = self._file(fi)
            for e in sorted({e for f_, e, _ in self.index if f_ == fi}):
                g = f[f"episode_{e:05d}"]
                img = g["images"][()]
                sq += float(np.sum(img.astype(np.float64) ** 2))
                count += img.size
                es = g["E_sc"][()]
                energy.append(float(es[len(es) // 2 :].mean()))
        cfg = get_configuration(self.spec["config"])
        lo, hi = cfg.state_bounds()
        rate = cfg.world.max_step / cfg.world.action_interval
        return Normalization(np.sqrt(sq / max(1, count)), max(np.mean(energy), 1e-12), lo, hi, rate)
