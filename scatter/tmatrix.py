"""Single-cylinder T-matrix coefficients and their derivatives with respect to the radius.

A cylinder of radius ``a`` excited by the regular wave ``J_n(kr) e^{in theta}`` radiates
``T_n H_n(kr) e^{in theta}``; the T-matrix of a circle is diagonal and ``T_{-n} = T_n``.
With ``z = k a``, ``z1 = k1 a``, ``gamma = rho0 c0 / (rho1 c1)`` (the impedance ratio) and the
Wronskian ``W(z) = J_n H_n' - J_n' H_n = 2i / (pi z)`` (DLMF 10.5.3):

- soft (``P = 0``):           ``T_n = -J_n(z) / H_n(z)``,         ``dT_n/da = k W / H_n^2``
- rigid (``dP/dr = 0``):       ``T_n = -J_n'(z) / H_n'(z)``,       ``dT_n/da = k (1 - n^2/z^2) W / H_n'^2``
- penetrable (``P`` and ``(1/rho) dP/dr`` continuous):
  ``T_n = -[J_n'(z) J_n(z1) - gamma J_n(z) J_n'(z1)] / [H_n'(z) J_n(z1) - gamma H_n(z) J_n'(z1)]``,
  interior field ``sum_n c_n e_n J_n(k1 r) e^{in theta}`` with ``c_n = W / D_n`` (D_n the denominator).

Radius derivatives use ``d/da Z_n(ka) = k Z_n'`` and Bessel's equation
``Z_n'' = -Z_n'/z - (1 - n^2/z^2) Z_n`` (DLMF 10.2.1). Reference: Martin, *Multiple Scattering*
(2006), section 4.5; Bowman, Senior & Uslenghi (1987), ch. 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special

from .cylinders import Cylinders
from .medium import Medium

__all__ = ["CylinderTMatrix", "t_matrix"]


@dataclass(frozen=True)
class CylinderTMatrix:
    """Padded per-cylinder coefficients, each complex (M, 2 nmax + 1) for orders ``-nmax..nmax``.

    Orders above a cylinder's own truncation are zero in ``t`` and ``dt_da``.
    """

    t: np.ndarray  #: T_n, dimensionless
    dt_da: np.ndarray  #: dT_n / da in 1/m
    interior: np.ndarray  #: c_n, interior-to-exciting coefficient ratio (penetrable only, else 0)
    interior_k: np.ndarray  #: (M,) interior wavenumber k1 in rad/m (NaN if not penetrable)
    hankel_scale: np.ndarray  #: |H_n(k a)|, the balancing scale of each unknown
    #: (M, 2 nmax + 1, 2 nmax + 1) full T-matrices ``T_nm`` (row: scattered order) of a layout of
    #: :class:`scatter.Shapes`, zero outside each shape's order; None for circles (``t`` is diagonal)
    blocks: np.ndarray | None = None


def _second(z, zp, n, x):
    """Z'' from Bessel's equation."""
    return -zp / x - (1.0 - (n / x) ** 2) * z


def t_matrix(cylinders: Cylinders, medium: Medium, k: float, orders: np.ndarray) -> CylinderTMatrix:
    # The padded orders of a small cylinder may overflow H_n (they are masked out below; the active
    # ones are checked for finiteness by the assembly).
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _t_matrix(cylinders, medium, k, orders)


def _t_matrix(cylinders: Cylinders, medium: Medium, k: float, orders: np.ndarray) -> CylinderTMatrix:
    """T coefficients, radius derivatives and interior coefficients of every cylinder.

    Args:
        cylinders: the M cylinders.
        medium: background fluid (for the impedance ratio of penetrable cylinders).
        k: background wavenumber in rad/m.
        orders: (M,) int truncation order of each cylinder.

    Returns:
        :class:`CylinderTMatrix` padded to ``nmax = max(orders)``.
    """
    orders = np.asarray(orders, dtype=int)
    nmax = int(orders.max())
    n = np.arange(nmax + 1)[None, :]
    a = cylinders.radii[:, None]
    z = k * a
    jn, jp = special.jv(n, z), special.jvp(n, z)
    hn, hp = special.hankel1(n, z), special.h1vp(n, z)
    wr = 2j / (np.pi * z)

    t = np.zeros(jn.shape, dtype=complex)
    dt = np.zeros_like(t)
    interior = np.zeros_like(t)
    k1 = np.full(len(cylinders), np.nan)

    kinds = np.array(cylinders.kind)
    soft = (kinds == "soft")[:, None]
    rigid = (kinds == "rigid")[:, None]
    pen = cylinders.penetrable
    t = np.where(soft, -jn / hn, t)
    dt = np.where(soft, k * wr / hn**2, dt)
    t = np.where(rigid, -jp / hp, t)
    dt = np.where(rigid, k * (1.0 - (n / z) ** 2) * wr / hp**2, dt)

    if pen.any():
        k1 = np.where(pen, k * medium.sound_speed / np.where(pen, cylinders.sound_speed, 1.0), np.nan)
        gamma = np.where(pen, medium.impedance / np.where(pen, cylinders.density * cylinders.sound_speed, 1.0), 1.0)
        kk1 = np.where(pen, k1, k)[:, None]
        g = gamma[:, None]
        z1 = kk1 * a
        j1, j1p = special.jv(n, z1), special.jvp(n, z1)
        jpp, hpp, j1pp = _second(jn, jp, n, z), _second(hn, hp, n, z), _second(j1, j1p, n, z1)
        num = jp * j1 - g * jn * j1p
        den = hp * j1 - g * hn * j1p
        dnum = k * jpp * j1 + kk1 * jp * j1p - g * (k * jp * j1p + kk1 * jn * j1pp)
        dden = k * hpp * j1 + kk1 * hp * j1p - g * (k * hp * j1p + kk1 * hn * j1pp)
        p = pen[:, None]
        t = np.where(p, -num / den, t)
        dt = np.where(p, -(dnum * den - num * dden) / den**2, dt)
        interior = np.where(p, wr / den, interior)

    def mirror(x):
        return np.concatenate([x[:, :0:-1], x], axis=1)

    keep = np.abs(np.arange(-nmax, nmax + 1))[None, :] <= orders[:, None]
    return CylinderTMatrix(
        t=np.where(keep, mirror(t), 0.0),
        dt_da=np.where(keep, mirror(dt), 0.0),
        interior=np.where(keep, mirror(interior), 0.0),
        interior_k=k1,
        hankel_scale=mirror(np.abs(hn)),
    )
