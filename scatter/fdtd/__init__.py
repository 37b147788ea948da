"""2D FDTD time-domain acoustics with a PML and moving cylinders (see :mod:`.simulation`)."""

from . import _cache

_cache.refresh()  # before any compiled kernel loads  # noqa: E402

from .grid import Grid
from .simulation import Energies, Simulation
from .source import GaussianSource

__all__ = ["Grid", "Simulation", "Energies", "GaussianSource"]
