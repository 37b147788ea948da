"""The method of fundamental solutions: an independent reference for the boundary integral's T-matrices.

The scattered field of a soft or rigid curve is sought as point sources inside it (on the curve
shrunk towards its centre; for an ellipse on a confocal ellipse, outside its focal segment, where
the field's continuation is singular), ``u_sc = sum_j c_j (i/4) H_0(k |x - y_j|)``, their strengths fitted by least squares to
the boundary condition at four times as many boundary points (Fairweather & Karageorghis, *Adv.
Comput. Math.* 9 (1998) 69). Nothing of :mod:`scatter.boundary_integral` is shared: for a convex,
analytic curve (an ellipse) it converges exponentially in the number of sources to ~1e-11.
"""

from __future__ import annotations

import numpy as np
from scipy import special

__all__ = ["far_field", "t_matrix_far_field"]


def _source_points(curve, s: np.ndarray, shrink: float) -> np.ndarray:
    """Source points: for an ellipse on the confocal ellipse halfway (in the elliptic radius) between
    its focal segment, where its scattered field's continuation is singular, and the boundary; for
    other curves the curve shrunk towards its centre by ``shrink``."""
    from .curves import Ellipse

    if not isinstance(curve, Ellipse) or curve.a == curve.b:
        return shrink * curve.points(s)
    big, small = max(curve.a, curve.b), min(curve.a, curve.b)
    c, mu = np.sqrt(big**2 - small**2), 0.5 * np.arctanh(small / big)
    u, v = c * np.cosh(mu) * np.cos(s), c * np.sinh(mu) * np.sin(s)
    return np.stack([u, v] if curve.a >= curve.b else [-v, u], -1)


def far_field(curve, kind: str, k: float, alpha: float, angles, sources: int = 120, shrink: float = 0.75):
    """The far-field pattern ``f(theta)`` (Q,) of a unit plane wave ``e^{i k d . x}``, ``d = (cos alpha,
    sin alpha)``, scattered by ``curve`` (``"soft"`` or ``"rigid"``), with ``u_sc ~ sqrt(2 / (pi k r))
    e^{i (k r - pi / 4)} f(theta)``: ``f(theta) = sum_j c_j (i/4) e^{-i k theta_hat . y_j}``."""
    s = np.linspace(0, 2 * np.pi, sources, endpoint=False)
    y = _source_points(curve, s, shrink)
    t = np.linspace(0, 2 * np.pi, 4 * sources, endpoint=False)
    x, dx, _ = curve.frame(t)
    nu = np.stack([dx[:, 1], -dx[:, 0]], -1) / np.linalg.norm(dx, axis=1)[:, None]
    d = np.array([np.cos(alpha), np.sin(alpha)])
    diff = x[:, None, :] - y[None, :, :]
    r = np.linalg.norm(diff, axis=-1)
    if kind == "soft":
        a = 0.25j * special.hankel1(0, k * r)
        b = -np.exp(1j * k * x @ d)
    elif kind == "rigid":
        a = -0.25j * k * special.hankel1(1, k * r) * np.einsum("id,ijd->ij", nu, diff) / r
        b = -1j * k * (nu @ d) * np.exp(1j * k * x @ d)
    else:
        raise ValueError(f"the fundamental-solutions reference takes 'soft' or 'rigid' curves; got {kind!r}")
    c = np.linalg.lstsq(a, b, rcond=None)[0]
    th = np.stack([np.cos(angles), np.sin(angles)], -1)
    return (0.25j * np.exp(-1j * k * th @ y.T)) @ c


def t_matrix_far_field(t: np.ndarray, alpha: float, angles) -> np.ndarray:
    """The same far-field pattern from a T-matrix (2N + 1, 2N + 1): ``a_m = i^m e^{-i m alpha}`` (Jacobi-Anger),
    ``b = T a`` and ``H_n(k r) e^{i n theta} ~ sqrt(2 / (pi k r)) e^{i (k r - pi / 4)} (-i)^n e^{i n theta}``."""
    n = (t.shape[0] - 1) // 2
    q = np.arange(-n, n + 1)
    b = t @ (1j**q * np.exp(-1j * q * alpha))
    return ((-1j) ** q * b) @ np.exp(1j * np.outer(q, np.atleast_1d(angles)))
