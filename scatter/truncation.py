"""Choice of the multipole truncation order of each cylinder.

Two effects set how many orders ``|n| <= N_j`` cylinder ``j`` needs:

1. Its size: the exciting field is resolved on the surface once ``N > k a`` (the classical rule
   ``N = ceil(ka + 4 (ka)^(1/3)) + 1``, Wiscombe 1980, adapted to cylinders).
2. Its neighbours: the field exciting cylinder ``j`` is singular at the line source or, for the
   field scattered by cylinder ``l``, at the limit point of the coaxal (bipolar) system of the two
   circles inside ``l``. Its expansion about ``c_j`` converges geometrically, mode ``n`` carrying
   a surface amplitude ``~ |J_n(k a_j) H_n(k rho_j)|`` where ``rho_j`` is the distance from ``c_j`` to
   the nearest singularity. Nearly touching cylinders thus need many orders.

``default_orders`` takes the smallest ``N_j`` at least the size rule (and 3) for which that estimate,
relative to its largest low-order value and multiplied by ``max(1, n / ka)`` (the surface normal
velocity of mode n), falls below ``tol``. The limit point inside ``l`` of the pair
``(j, l)`` at centre distance ``d`` lies at ``x_l = [d^2 + a_l^2 - a_j^2 - sqrt((d^2 - (a_j + a_l)^2)
(d^2 - (a_j - a_l)^2))] / (2 d)`` from ``c_l`` (the pair of points inverse in both circles).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import special

from .cylinders import Cylinders

__all__ = ["default_orders", "size_order", "DEFAULT_TOL", "MAX_ORDER"]

#: Relative surface amplitude of the first neglected order.
DEFAULT_TOL = 1e-10
#: Cap on the automatic order (Hankel functions of twice this order still fit in doubles at the
#: scenario's distances).
MAX_ORDER = 80
#: Warn at the cap only if the (conservative) estimate there exceeds ``tol`` by this factor.
WARN_FACTOR = 1e4


def size_order(ka: np.ndarray) -> np.ndarray:
    """``max(3, ceil(ka + 4 (ka)^(1/3)) + 1)`` for size parameters ``ka`` (any shape)."""
    ka = np.asarray(ka, dtype=float)
    return np.maximum(3, np.ceil(ka + 4.0 * np.cbrt(ka)).astype(int) + 1)


def singularity_distance(cylinders: Cylinders, source) -> np.ndarray:
    """Distance (M,) in m from each centre to the nearest singularity of the field that excites it."""
    c, a = cylinders.centers, cylinders.radii
    rho = np.full(len(cylinders), np.inf)
    if len(cylinders) > 1:
        d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=-1)
        np.fill_diagonal(d, np.inf)
        aj, al = a[:, None], a[None, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            disc = np.sqrt(np.maximum((d**2 - (aj + al) ** 2) * (d**2 - (aj - al) ** 2), 0.0))
            x_l = (d**2 + al**2 - aj**2 - disc) / (2.0 * d)
            x_l = np.where(np.isfinite(d), x_l, 0.0)
        rho = np.min(d - x_l, axis=1)
    singular = np.asarray(source.singular_points(), float).reshape(-1, 2)
    if len(singular):
        rho = np.minimum(rho, np.linalg.norm(c[:, None, :] - singular[None], axis=-1).min(axis=1))
    return rho


def default_orders(cylinders: Cylinders, source, k: float, tol: float = DEFAULT_TOL) -> np.ndarray:
    """Truncation order (M,) of each cylinder for a relative surface accuracy ``tol``.

    Args:
        cylinders: the layout.
        source: the incident field (a line source counts as a singularity, a plane wave does not).
        k: background wavenumber in rad/m.
        tol: accepted relative amplitude of the first neglected order.

    Returns:
        int array (M,).
    """
    a = cylinders.radii
    rho = singularity_distance(cylinders, source)
    n = np.arange(MAX_ORDER + 2)[None, :]
    jn = np.abs(special.jv(n, (k * a)[:, None]))
    finite = np.isfinite(rho)
    hn = np.ones_like(jn)
    if finite.any():
        hn[finite] = np.abs(special.hankel1(n, (k * rho[finite])[:, None]))
    with np.errstate(invalid="ignore", over="ignore"):
        est = np.where(jn == 0.0, 0.0, jn * hn)  # an underflowed J_n is converged, whatever H_n
    # normal velocity of mode n carries an extra n / (k a) (d/dr of J_n(kr) ~ (n / r) J_n)
    est *= np.maximum(1.0, n / (k * a)[:, None])
    n_size = np.minimum(size_order(k * a), MAX_ORDER)
    orders = np.empty(len(cylinders), dtype=int)
    for j in range(len(cylinders)):  # M short searches over an order axis
        ref = est[j, : n_size[j] + 1].max()
        tail = est[j] <= tol * ref
        # smallest N >= n_size whose next order (and every later one) is below tol
        ok = np.flatnonzero(np.logical_and.accumulate(tail[::-1])[::-1][1:])
        ok = ok[ok >= n_size[j]]
        if ok.size == 0:
            # the estimate is conservative (it assumes the strongest images between neighbours):
            # warn only when even it stays far from converged at the cap
            if est[j, MAX_ORDER + 1] > WARN_FACTOR * tol * ref:
                warnings.warn(
                    f"cylinder {j} would need more than {MAX_ORDER} orders for a relative accuracy {tol:g} "
                    f"(its nearest singularity is {rho[j]:.4g} m from its centre, radius {a[j]:.4g} m); using "
                    f"{MAX_ORDER}. Pass order= explicitly to go further.",
                    RuntimeWarning,
                    stacklevel=3,
                )
            orders[j] = MAX_ORDER
        else:
            orders[j] = int(ok[0])
    return orders


def _check_tol(tol: float) -> float:
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and 0 < tol < 1):
        raise ValueError(f"order_tol must be a number in (0, 1); got {tol!r}")
    return float(tol)
