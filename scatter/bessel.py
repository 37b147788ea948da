"""Cylindrical wave functions, their gradients and Graf translation (on scipy.special).

Conventions (stated once for the package): time dependence ``exp(-i w t)``, outgoing waves are
``H_n^(1)``. For a vector ``v = |v| (cos phi, sin phi)`` in the plane we write

    h_n(v) = H_n^(1)(k |v|) exp(i n phi)        (outgoing cylindrical wave)
    j_n(v) = J_n(k |v|) exp(i n phi)            (regular cylindrical wave)

Identities used throughout (DLMF 10.6.1-10.6.2 written in Cartesian form; Martin, *Multiple
Scattering*, 2006, section 2.5):

    (d/dx + i d/dy) Z_n(kr) e^{in theta} = -k Z_{n+1}(kr) e^{i(n+1) theta}
    (d/dx - i d/dy) Z_n(kr) e^{in theta} =  k Z_{n-1}(kr) e^{i(n-1) theta}

so that the gradient of an expansion ``u = sum_n c_n z_n`` is again an expansion in the same waves,
``du/dx = sum_q z_q (k/2)(c_{q+1} - c_{q-1})`` and ``du/dy = sum_q z_q (ik/2)(c_{q+1} + c_{q-1})``
(:func:`gradient_coefficients`). Graf's addition theorem (DLMF 10.23.7) in this notation reads

    h_m(X + Y) = sum_n h_{m-n}(X) j_n(Y),    |Y| < |X|.
"""

from __future__ import annotations

import numpy as np
from scipy import special

__all__ = [
    "hankel_orders",
    "outgoing_waves",
    "regular_waves",
    "regular_waves_and_normal",
    "bessel_j_orders",
    "gradient_coefficients",
    "polar",
]


def polar(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(|v|, arg v)`` of planar vectors ``v`` of shape (..., 2)."""
    v = np.asarray(v, dtype=float)
    return np.hypot(v[..., 0], v[..., 1]), np.arctan2(v[..., 1], v[..., 0])


def hankel_orders(z: np.ndarray, nmax: int) -> np.ndarray:
    """Hankel functions ``H_n^(1)(z)`` for ``n = 0..nmax`` by upward recurrence.

    ``H_{n+1}(z) = (2n/z) H_n(z) - H_{n-1}(z)`` (DLMF 10.6.1) started from Cephes ``J_0, J_1, Y_0,
    Y_1``. Upward recurrence is stable for ``H^(1)`` because ``Y_n`` dominates it for ``n > z``; the
    relative error of the complex value stays at a few ulps times ``n``.

    Args:
        z: real positive arguments, any shape (...).
        nmax: highest order, >= 0.

    Returns:
        complex128 array of shape (..., nmax + 1); the last axis is the order.
    """
    z = np.asarray(z, dtype=float)
    out = np.empty(z.shape + (nmax + 1,), dtype=np.complex128)
    out[..., 0] = special.j0(z) + 1j * special.y0(z)
    if nmax >= 1:
        out[..., 1] = special.j1(z) + 1j * special.y1(z)
    for n in range(1, nmax):
        out[..., n + 1] = (2.0 * n / z) * out[..., n] - out[..., n - 1]
    return out


def _signed_orders(radial: np.ndarray, phi: np.ndarray, nmax: int) -> np.ndarray:
    """Assemble ``Z_q e^{i q phi}`` for ``q = -nmax..nmax`` from ``Z_0..Z_nmax`` (Z_{-q} = (-1)^q Z_q)."""
    out = np.empty(radial.shape[:-1] + (2 * nmax + 1,), dtype=np.complex128)
    w = np.exp(1j * phi)
    power = np.ones_like(w)
    out[..., nmax] = radial[..., 0]
    for q in range(1, nmax + 1):  # powers of e^{i phi} by repeated products: one exp per point
        power = power * w
        out[..., nmax + q] = radial[..., q] * power
        out[..., nmax - q] = ((-1) ** q) * radial[..., q] * power.conj()
    return out


def outgoing_waves(v: np.ndarray, k: float, nmax: int) -> np.ndarray:
    """Outgoing waves ``h_q(v) = H_q^(1)(k|v|) e^{i q arg v}`` for ``q = -nmax..nmax``.

    Args:
        v: vectors of shape (..., 2) in metres, none of zero length.
        k: wavenumber in rad/m.
        nmax: highest order.

    Returns:
        complex128 array of shape (..., 2 nmax + 1); index ``q + nmax`` holds order ``q``.
    """
    r, phi = polar(v)
    return _signed_orders(hankel_orders(k * r, nmax), phi, nmax)


def regular_waves(v: np.ndarray, k: float, nmax: int) -> np.ndarray:
    """Regular waves ``j_q(v) = J_q(k|v|) e^{i q arg v}`` for ``q = -nmax..nmax`` (any ``v``).

    ``J_q`` comes from ``scipy.special.jv`` (AMOS), accurate for ``q > k|v|`` where a recurrence
    would not be.

    Args:
        v: vectors of shape (..., 2) in metres.
        k: wavenumber in rad/m.
        nmax: highest order.

    Returns:
        complex128 array of shape (..., 2 nmax + 1).
    """
    r, phi = polar(v)
    radial = special.jv(np.arange(nmax + 1), (k * r)[..., None])
    return _signed_orders(radial.astype(np.complex128), phi, nmax)


def bessel_j_orders(z: np.ndarray, nmax: int) -> np.ndarray:
    """Bessel functions ``J_n(z)`` for ``n = 0..nmax`` by backward recurrence from the top two.

    ``J_{n-1}(z) = (2n/z) J_n(z) - J_{n+1}(z)`` (DLMF 10.6.1) run downwards from AMOS's ``J_nmax``
    and ``J_{nmax+1}`` (``scipy.special.jv``): downwards ``J`` is the dominant solution where
    ``n > z``, so errors there decay, and below ``n = z``, where both solutions oscillate alike, they
    do not grow beyond about ``z`` ulps (Gautschi, *SIAM Review* 9 (1967) 24). Two AMOS calls per
    argument instead of ``nmax + 1``; the error is within ``3.5e-13`` of the largest ``|J_n(z)|``
    for ``z <= 400``, ``nmax <= 90`` (tested against ``jv``, whose own error there is of that size).
    Arguments where the top orders underflow (``|J_nmax| < 1e-280``: ``z`` far below ``nmax``) or
    ``z = 0`` are taken from ``jv`` order by order.

    Args:
        z: real non-negative arguments, any shape (...).
        nmax: highest order, >= 0.

    Returns:
        float64 array of shape (..., nmax + 1); the last axis is the order.

    Raises:
        ValueError: for a negative or fractional ``nmax``, or arguments negative or not finite.
    """
    z = np.asarray(z, dtype=float)
    if int(nmax) != nmax or nmax < 0:
        raise ValueError(f"bessel_j_orders: the highest order must be a non-negative integer; got {nmax!r}")
    if not (np.isfinite(z).all() and (z >= 0).all()):
        raise ValueError("bessel_j_orders: the arguments k r must be finite and non-negative (a distance times k)")
    nmax = int(nmax)
    out = np.empty(z.shape + (nmax + 1,))
    out[..., nmax] = special.jv(nmax, z)
    above = special.jv(nmax + 1, z)
    positive = z > 0
    inverse = 2.0 / np.where(positive, z, 1.0)
    for n in range(nmax, 0, -1):
        out[..., n - 1] = (n * inverse) * out[..., n] - above
        above = out[..., n]
    direct = ~positive | (np.abs(out[..., nmax]) < 1e-280)
    if direct.any():
        out[direct] = special.jv(np.arange(nmax + 1), z[direct][:, None])
    return out


def gradient_coefficients(c: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of ``d/dx`` and ``d/dy`` of the expansion ``sum_n c_n z_n``.

    For either kind of wave ``z_n`` (outgoing or regular) the gradient is ``sum_q z_q g_q`` with
    ``gx_q = (k/2)(c_{q+1} - c_{q-1})`` and ``gy_q = (ik/2)(c_{q+1} + c_{q-1})`` (module docstring).

    Args:
        c: coefficients of shape (..., 2N + 1), orders ``-N..N`` on the last axis.
        k: wavenumber in rad/m.

    Returns:
        ``(gx, gy)``, each of shape (..., 2N + 3) for orders ``-(N+1)..N+1``.
    """
    c = np.asarray(c)
    pad = [(0, 0)] * (c.ndim - 1)
    up = np.pad(c, pad + [(0, 2)])  # up[q + N + 1] = c_{q+1}
    down = np.pad(c, pad + [(2, 0)])  # down[q + N + 1] = c_{q-1}
    return 0.5 * k * (up - down), 0.5j * k * (up + down)


def regular_waves_and_normal(points: np.ndarray, normals: np.ndarray, k: float, nmax: int):
    """Regular waves ``V_q = J_q(k r) e^{i q theta}`` at ``points`` (P, 2) m and their normal
    derivatives ``normals . grad V_q`` (1/m) for ``q = -nmax..nmax``, each (P, 2 nmax + 1).

    From ``d/dx V_q = (k/2)(V_{q-1} - V_{q+1})`` and ``d/dy V_q = (ik/2)(V_{q-1} + V_{q+1})``
    (DLMF 10.6.1 with ``(d/dx +- i d/dy) = e^{+-i theta}(d/dr +- (i/r) d/dtheta)``); ``J_q`` by
    :func:`bessel_j_orders` (two AMOS calls per point: the boundary integral's incident waves).
    """
    r, phi = polar(points)
    v = _signed_orders(bessel_j_orders(k * r, nmax + 1).astype(np.complex128), phi, nmax + 1)  # -(nmax+1)..nmax+1
    lo, mid, hi = v[:, :-2], v[:, 1:-1], v[:, 2:]
    gx = 0.5 * k * (lo - hi)
    gy = 0.5j * k * (lo + hi)
    return mid, normals[:, :1] * gx + normals[:, 1:] * gy
