"""scatter: 2D acoustic scattering by circular cylinders.

Conventions (SI units throughout): time dependence ``exp(-i w t)``, outgoing waves ``H_n^(1)``,
``k = w / c0``; a unit line source solves ``(Lap + k^2) P = -delta(x - xs)``, i.e.
``P_inc = (i/4) H_0^(1)(k |x - xs|)``; scattered = total - incident of the same source.
"""

from .cylinders import KINDS, Cylinders
from .energy import region_energy
from .gradients import energy_and_gradient, energy_gradient, moving_boundary_terms, tscs_and_gradient, tscs_gradient
from .medium import Medium
from .quadrature import fluid_energy, fluid_quadrature
from .region import Rectangle
from .solution import Solution
from .solvers import SOLVERS, solve
from .sources import LineSource, PlaneWave, Source

__all__ = [
    "Medium",
    "Cylinders",
    "KINDS",
    "LineSource",
    "PlaneWave",
    "Source",
    "solve",
    "SOLVERS",
    "Solution",
    "energy_and_gradient",
    "tscs_and_gradient",
    "energy_gradient",
    "tscs_gradient",
    "moving_boundary_terms",
    "fluid_quadrature",
    "fluid_energy",
    "Rectangle",
    "region_energy",
]
