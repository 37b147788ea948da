"""Split-field perfectly matched layer outside Omega (Berenger 1994).

In the layer the pressure splits into ``p = px + py``, each damped by the conductivity of its own
axis, and each velocity by that of its axis: ``(d/dt + sigma_x) vx = -b dp/dx`` and so on. The
profile is polynomial, ``sigma(d) = sigma_max (d / L)^m``, with
``sigma_max = (m + 1) c0 ln(1 / R) / (2 L)`` for a normal-incidence reflection ``R`` of the continuous
layer of thickness ``L`` (Collino & Tsogka 2001). Time integration is the midpoint rule:
``u^{n+1} = a u^n - f dt F`` with ``a = (1 - sigma dt/2) / (1 + sigma dt/2)``, ``f = 1 / (1 + sigma dt/2)``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["pml_factors", "DEFAULT_REFLECTION", "PROFILE_ORDER"]

DEFAULT_REFLECTION = 1e-6
PROFILE_ORDER = 3


def _sigma(coords: np.ndarray, half_width: float, thickness: float, c0: float, reflection: float) -> np.ndarray:
    depth = np.clip(np.abs(coords) - half_width, 0.0, None) / thickness
    sigma_max = (PROFILE_ORDER + 1) * c0 * math.log(1.0 / reflection) / (2.0 * thickness)
    return sigma_max * depth**PROFILE_ORDER


def pml_factors(grid, c0: float, reflection: float = DEFAULT_REFLECTION):
    """PML factors ``(a, f)`` for cell centres (n,) and faces (n + 1,) along one axis, float32.

    Returns:
        ``(a_centres, f_centres, a_faces, f_faces)``; 1 and 1 inside Omega.
    """
    if not (0 < reflection < 1):
        raise ValueError(f"PML target reflection must lie in (0, 1); got {reflection!r}")
    thickness = grid.n_pml * grid.dx
    out = []
    for coords in (grid.centers, grid.faces):
        s = _sigma(coords, grid.half_width, thickness, c0, reflection) * grid.dt / 2.0
        out += [((1 - s) / (1 + s)).astype(np.float32), (1 / (1 + s)).astype(np.float32)]
    return tuple(out)
