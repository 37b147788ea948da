"""Far-field pattern of a set of multipole sources and the scattering cross-section by quadrature.

As ``r -> inf``, ``h_n(x - c) ~ sqrt(2 / (pi k r)) e^{i(kr - pi/4)} (-i)^n e^{i n theta} e^{-i k xhat.c}``
(DLMF 10.17.5), so the scattered field is ``sqrt(2/(pi k r)) e^{i(kr - pi/4)} f(theta)`` with

    f(theta) = sum_j e^{-i k xhat.(c_j - c0)} sum_n b_{jn} (-i)^n e^{i n theta}

(the origin ``c0`` changes only the phase of ``f``). The scattering cross-section is the scattered
power over the intensity of a unit-amplitude plane wave:

    sigma = (2 / (pi k)) integral_0^{2 pi} |f|^2 d theta = (4/k) b^H R b,
    R_{(l m),(j n)} = J_{m-n}(k |c_j - c_l|) e^{-i (m-n) arg(c_j - c_l)}.

``f`` is a trigonometric series whose terms beyond ``k max|c_j - c0| + nmax`` (plus a Jacobi-Anger
margin) are below round-off, so the trapezoidal rule on ``Q`` equispaced angles integrates ``|f|^2``
exactly once ``Q`` exceeds twice that bandwidth; this costs O(M N Q) instead of the O(M^2 N^2)
of the quadratic form.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["far_field_operator", "far_field_factors"]


def _angles_needed(k: float, radius: float, nmax: int) -> int:
    kr = k * radius
    bandwidth = math.ceil(kr + 10.0 * kr ** (1.0 / 3.0) + 10.0) + nmax
    return 2 * bandwidth + 2  # |f|^2 has degree 2 bandwidth: the trapezoidal rule is exact above it


def far_field_factors(centers: np.ndarray, k: float, nmax: int, angles: np.ndarray | None = None):
    """The factors of ``E[t, j, n] = phase[t, j] modal[t, n]`` (see :func:`far_field_operator`):
    ``phase = e^{-i k xhat_t . (c_j - c0)}``, ``modal = (-i)^n e^{i n theta_t}``; memory O(Q (M + N))
    instead of O(Q M N), so the far field of thousands of cylinders is ``sum_j phase (modal b^T)``.

    Returns:
        ``(angles (Q,), phase (Q, M), modal (Q, 2 nmax + 1), origin (2,))``.
    """
    origin = centers.mean(axis=0)
    rel = centers - origin
    if angles is None:
        radius = float(np.max(np.linalg.norm(rel, axis=1)))
        q = _angles_needed(k, radius, nmax)
        angles = 2.0 * np.pi * np.arange(q) / q
    angles = np.asarray(angles, dtype=float)
    xhat = np.stack([np.cos(angles), np.sin(angles)], axis=-1)  # (Q, 2)
    n = np.arange(-nmax, nmax + 1)
    phase = np.exp(-1j * k * (xhat @ rel.T))  # (Q, M)
    modal = (-1j) ** n * np.exp(1j * np.outer(angles, n))  # (Q, width)
    return angles, phase, modal, origin


def far_field_operator(centers: np.ndarray, k: float, nmax: int, angles: np.ndarray | None = None):
    """The matrix ``E[t, j, n]`` with ``f(theta_t) = sum_{jn} E[t, j, n] b_{jn}``.

    Args:
        centers: (M, 2) m.
        k: wavenumber, rad/m.
        nmax: orders ``-nmax..nmax``.
        angles: (Q,) observation angles in rad; ``None`` picks the equispaced set on which the
            trapezoidal rule integrates ``|f|^2`` exactly.

    Returns:
        ``(angles (Q,), E (Q, M, 2 nmax + 1), origin (2,))``.
    """
    angles, phase, modal, origin = far_field_factors(centers, k, nmax, angles)
    return angles, phase[:, :, None] * modal[:, None, :], origin
