"""2D FDTD time-domain acoustics with a PML and moving cylinders (see :mod:`.simulation`)."""

from . import _cache

_cache.refresh()  # before any compiled kernel loads

from .grid import Grid  # noqa: E402  (after the cache refresh)
from .simulation import Energies, Simulation  # noqa: E402  (after the cache refresh)
from .source import GaussianPulse, GaussianSource  # noqa: E402  (after the cache refresh)
from .steady import FDTDSolution, solve_steady  # noqa: E402  (after the cache refresh)

__all__ = ["Grid", "Simulation", "Energies", "GaussianSource", "GaussianPulse", "FDTDSolution", "solve_steady"]
