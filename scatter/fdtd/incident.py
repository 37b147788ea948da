"""The incident field of a scenario's source on its grid: simulated once, then reused.

Scattered quantities are ``p_sc = p_tot - p_inc`` with both runs on identical grids, so the
source's discretization cancels. The incident run is homogeneous and, once its switch-on transient
has left Omega, exactly periodic (an integer number of steps per period): it is stored as its
transient frames followed by one period, ``frame(n) = frames[n]`` for ``n < n_transient`` and
``frames[n_transient + (n - n_transient) mod T]`` after. Periodicity is declared when a whole
period repeats the previous one to ``tol`` of the field's maximum over Omega (float32 round-off is
~1e-6). Large caches live in a memory-mapped ``.npy`` under ``$WAVECONTROL_CACHE`` (default
``~/.cache/wavecontrol``), keyed by a hash of everything that determines them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from .grid import Grid
from .source import GaussianSource

__all__ = ["IncidentField", "cache_dir"]

CACHE_VERSION = 1
IN_MEMORY_BYTES = 256 * 1024**2
DEFAULT_TOL = 5e-6


def cache_dir() -> Path:
    """Folder of cached incident fields: ``$WAVECONTROL_CACHE`` or ``~/.cache/wavecontrol``."""
    return Path(os.environ.get("WAVECONTROL_CACHE", Path.home() / ".cache" / "wavecontrol")) / "incident"


class IncidentField:
    """Incident pressure over Omega at every step of a run (see the module docstring).

    Attributes:
        frames: (n_frames, n_omega, n_omega) float32, frame 0 the initial (zero) state.
        n_transient: frames before the stored period.
        period: steps per period.
        amplitude: complex (n_omega, n_omega) steady-state amplitude ``P_inc`` (DFT of the period).
    """

    def __init__(self, key: dict, frames: np.ndarray, n_transient: int, period: int):
        self.key, self.frames, self.n_transient, self.period = key, frames, int(n_transient), int(period)
        last = np.asarray(frames[n_transient : n_transient + period], dtype=np.float64)
        n = n_transient + np.arange(period)
        w = 2 * np.pi * n / period
        self.amplitude = (2.0 / period) * np.tensordot(np.exp(1j * w), last, axes=1)
        self._energy = None

    @property
    def energy(self) -> np.ndarray:
        """(n_frames,) ``sum p_inc^2 dA`` over Omega per stored frame, Pa^2 m^2 (computed on first use)."""
        if self._energy is None:
            dx2 = self.key["grid"]["dx"] ** 2
            self._energy = np.array([float(np.sum(np.square(f, dtype=np.float64))) * dx2 for f in self.frames])
        return self._energy

    def __repr__(self):
        return (
            f"IncidentField({len(self.frames)} frames, transient {self.n_transient} steps, period {self.period} steps)"
        )

    def index(self, n: int) -> int:
        """Stored frame holding step n."""
        if n < self.n_transient:
            return n
        return self.n_transient + (n - self.n_transient) % self.period

    def frame(self, n: int) -> np.ndarray:
        """Incident pressure over Omega at step n, (n_omega, n_omega) float32."""
        return self.frames[self.index(n)]

    def energy_at(self, n: int) -> float:
        return float(self.energy[self.index(n)])

    @staticmethod
    def make_key(
        grid: Grid,
        medium,
        source: GaussianSource,
        dispersion_correction: bool = True,
        pml_reflection: float | None = None,
    ) -> dict:
        from ._cache import source_digest
        from .pml import DEFAULT_REFLECTION

        simulation_options = dict(
            dispersion_correction=dispersion_correction,
            pml_reflection=DEFAULT_REFLECTION if pml_reflection is None else pml_reflection,
        )
        return dict(
            version=CACHE_VERSION,
            code=source_digest(),
            grid=dataclasses.asdict(grid),
            medium=dict(sound_speed=medium.sound_speed, density=medium.density),
            source=dataclasses.asdict(source),
            options=simulation_options,
        )

    def check_compatible(self, grid: Grid, source: GaussianSource | None, medium=None, **simulation_options) -> None:
        """Raise ``ValueError`` if this field was computed on another grid, in another medium, for
        another source or with other simulation options."""
        if medium is not None and self.key["medium"] != dict(sound_speed=medium.sound_speed, density=medium.density):
            raise ValueError(
                f"the incident field was computed in the medium {self.key['medium']}; this simulation uses {medium}"
            )
        if self.key["options"] != simulation_options:
            raise ValueError(
                f"the incident field was computed with options {self.key['options']}; this simulation "
                f"uses {simulation_options}"
            )
        if self.key["grid"] != dataclasses.asdict(grid):
            raise ValueError(
                f"the incident field was computed on another grid ({self.key['grid']}); "
                f"this simulation uses {dataclasses.asdict(grid)}"
            )
        if source is None or self.key["source"] != dataclasses.asdict(source):
            raise ValueError(
                f"the incident field was computed for the source {self.key['source']}; "
                f"this simulation has {None if source is None else dataclasses.asdict(source)}"
            )

    @classmethod
    def compute(
        cls,
        grid: Grid,
        medium,
        source: GaussianSource,
        *,
        tol: float = DEFAULT_TOL,
        max_time: float = 0.5,
        store=None,
        progress: bool = False,
        **simulation_options,
    ) -> "IncidentField":
        """Run the homogeneous simulation until it is periodic; ``store(shape)`` may supply the array."""
        from .simulation import Simulation

        key = cls.make_key(grid, medium, source, **simulation_options)
        sim = Simulation(grid, medium, source, **key["options"])
        period = grid.steps_per_period
        no = grid.n_omega
        max_steps = grid.steps(max_time)
        frames = [np.zeros((no, no), np.float32)]
        ramp_steps = grid.steps(source.ramp_time)
        bar = _progress(progress, max_steps, "incident field")
        n_transient = None
        while sim.step_index < max_steps:
            frames.extend(sim.run(period, record_frames=True).frames)
            bar.update(period)
            n = len(frames)
            if n - 1 < ramp_steps + 2 * period:
                continue
            cur = np.stack(frames[n - period :])
            prev = np.stack(frames[n - 2 * period : n - period])
            if np.max(np.abs(cur - prev)) <= tol * np.max(np.abs(cur)):
                n_transient = n - period  # the later of the two periods is the one stored
                break
        bar.close()
        if n_transient is None:
            raise RuntimeError(f"the incident field did not become periodic to {tol:g} within {max_time} s")
        frames = frames[: n_transient + period]
        arr = store((len(frames), no, no)) if store is not None else np.empty((len(frames), no, no), np.float32)
        for i, f in enumerate(frames):
            arr[i] = f
        return cls(key, arr, n_transient, period)

    @classmethod
    def cached(
        cls,
        grid: Grid,
        medium,
        source: GaussianSource,
        *,
        folder: Path | None = None,
        progress: bool = False,
        **options,
    ) -> "IncidentField":
        """Load the field for this grid and source from the cache, computing and storing it if absent."""
        simulation_options = {k: v for k, v in options.items() if k not in ("tol", "max_time")}
        key = dict(cls.make_key(grid, medium, source, **simulation_options), tol=options.get("tol", DEFAULT_TOL))
        digest = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:20]
        folder = Path(folder) if folder is not None else cache_dir()
        data, meta = folder / f"{digest}.npy", folder / f"{digest}.json"
        if data.exists() and meta.exists():
            info = json.loads(meta.read_text())
            frames = np.load(data, mmap_mode="r")
            return cls(key, frames, info["n_transient"], info["period"])
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f"{digest}.{os.getpid()}.tmp.npy"

        def store(shape):
            return np.lib.format.open_memmap(tmp, mode="w+", dtype=np.float32, shape=shape)

        field = cls.compute(grid, medium, source, progress=progress, store=store, **options)
        field.frames.flush()
        os.replace(tmp, data)  # atomic: a half-written cache is never picked up
        meta.write_text(json.dumps(dict(key=key, n_transient=field.n_transient, period=field.period), default=str))
        return cls(key, np.load(data, mmap_mode="r"), field.n_transient, field.period)


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(enabled: bool, total: int, desc: str):
    if not enabled:
        return _NoBar()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="step")
