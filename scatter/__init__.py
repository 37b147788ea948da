"""scatter: 2D acoustic scattering by circular cylinders and smooth shapes.

Conventions (SI units throughout): time dependence ``exp(-i w t)``, outgoing waves ``H_n^(1)``,
``k = w / c0``; a unit line source solves ``(Lap + k^2) P = -delta(x - xs)``, i.e.
``P_inc = (i/4) H_0^(1)(k |x - xs|)``; scattered = total - incident of the same source.
"""

from .cylinders import KINDS, Cylinders
from .design import FreeDesign, Objective, optimize_design
from .energy import region_energy
from .gradients import tscs_and_gradient, tscs_gradient
from .medium import Medium
from .region import Rectangle
from .shapes import Shapes
from .solution import Solution
from .solvers import SOLVERS, solve
from .sources import LineSource, PlaneWave, Source
from .spectrum import sweep, tscs_spectrum

__all__ = [
    "Medium",
    "Cylinders",
    "Shapes",
    "KINDS",
    "LineSource",
    "PlaneWave",
    "Source",
    "solve",
    "SOLVERS",
    "Solution",
    "tscs_and_gradient",
    "tscs_gradient",
    "Rectangle",
    "region_energy",
    "sweep",
    "tscs_spectrum",
    "FreeDesign",
    "Objective",
    "optimize_design",
]
