"""2D FDTD time-domain acoustics with a PML and moving cylinders (see :mod:`.simulation`)."""

from .grid import Grid
from .simulation import Energies, Simulation
from .source import GaussianSource

__all__ = ["Grid", "Simulation", "Energies", "GaussianSource"]
