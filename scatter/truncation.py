"""Choice of the multipole truncation order of each cylinder.

Three effects set how many orders ``|n| <= N_j`` cylinder ``j`` needs:

1. Its size: the exciting field is resolved on the surface once ``N > k a`` (the classical rule
   ``N = ceil(ka + 4 (ka)^(1/3)) + 1``, Wiscombe 1980, adapted to cylinders), a floor.
2. The field that excites it: singular at the line source or, for the field scattered by a
   neighbour ``l``, at the limit point of the coaxal (bipolar) system of the two circles inside
   ``l``. Its expansion about ``c_j`` converges geometrically: mode ``n`` of it has an amplitude
   ``~ |H_n(k rho_j)|`` with ``rho_j`` the distance from ``c_j`` to the nearest singularity.
3. What the cylinder does with it: it scatters mode ``n`` as ``b_n = T_n a_n``, whose field
   ``b_n H_n(k r)`` reaches the nearest neighbour's surface, at ``s_j = min_l |c_j - c_l| - a_l``
   from ``c_j``, with the amplitude ``|b_n H_n(k s_j)|``, which the neighbour scatters back. For a
   nearly touching pair this product is the bipolar ratio ``(x_j / s_j)^n`` (``x_j = a_j^2 /
   rho_j``, the limit point inside ``j``), for a sparse lattice ``(a^2 / (rho s))^n``.

The error that truncating at ``N`` leaves in the scattered coefficients, the TSCS, region energies
and their gradients is therefore led by the first neglected order's

    e_j(n) = |T_jn| |H_n(k rho_j)| max(1, |H_n(k s_j)|) max(1, n / (k a_j))

relative to the largest ``|T_jm H_m(k rho_j)|`` of the low orders (``m`` up to the size rule); the
last factor is the surface normal velocity of mode ``n`` (``d/dr J_n(kr) ~ (n / r) J_n``), which the
shape gradients carry. ``default_orders`` takes the smallest ``N_j`` at least the size rule (and 3)
past which ``e_j`` stays below ``tol``. Measured against a reference at least 12 orders higher
(``python -m studies truncation``, docs/results/truncation), the worst of those quantities lands
within a factor 10 of ``tol`` on lattices and the world's layouts; the estimate is conservative
(more accurate than asked) for weakly scattering or nearly touching pairs, and short of ``tol``
where the 80-order cap binds (gaps of 0.01 radius) and for gradients on a cylinder 0.1 m from a
line source. The surface field itself converges more slowly (``|J_n(k a) H_n(k rho)|``), so a
field evaluated on or inside a surface carries more error than ``tol``.

The limit point inside ``l`` of the pair ``(j, l)`` at centre distance ``d`` lies at ``x_l = [d^2 +
a_l^2 - a_j^2 - sqrt((d^2 - (a_j + a_l)^2) (d^2 - (a_j - a_l)^2))] / (2 d)`` from ``c_l`` (the pair
of points inverse in both circles).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import special

from .cylinders import Cylinders

__all__ = [
    "default_orders",
    "estimated_error",
    "a_posteriori_error",
    "untrusted",
    "size_order",
    "singularity_distance",
    "neighbour_distance",
    "check_tol",
    "DEFAULT_TOL",
    "MAX_ORDER",
]

#: Relative error of the first neglected order (the estimate ``e_j(n)`` above) by default.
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
    """Distance (M,) in m from each centre to the nearest singularity of the field that excites it:
    the line source, or the limit point inside a neighbour (``d - x_l``, module docstring)."""
    return np.minimum(_nearest_over_neighbours(cylinders, _limit_distance), _source_distance(cylinders, source))


def _source_distance(cylinders: Cylinders, source) -> np.ndarray:
    """Distance (M,) in m from each centre to the source's nearest singular point (inf for none)."""
    singular = np.asarray(source.singular_points(), float).reshape(-1, 2)
    if not len(singular):
        return np.full(len(cylinders), np.inf)
    return np.linalg.norm(cylinders.centers[:, None, :] - singular[None], axis=-1).min(axis=1)


def _nearest_over_neighbours(cylinders: Cylinders, distance) -> np.ndarray:
    """``min_{l != j} distance(d_jl, a_j, a_l)`` (M,) (inf for M = 1), for a ``distance`` no smaller
    than ``d_jl - a_l`` (a limit point or a surface lies inside ``l``): no cylinder farther than the
    bound its nearest centres give plus the largest radius can attain the minimum, so a k-d tree
    finds the candidates in ``O(M log M)`` time and ``O(M)`` memory (no pair table is stored)."""
    c, a = cylinders.centers, cylinders.radii
    m = len(cylinders)
    out = np.full(m, np.inf)
    if m < 2:
        return out
    from scipy.spatial import cKDTree

    tree = cKDTree(c)
    d, idx = tree.query(c, k=min(m, 9))
    bound = distance(d[:, 1:], a[:, None], a[idx[:, 1:]]).min(axis=1)
    for j, near in enumerate(tree.query_ball_point(c, bound + a.max() + 1e-12)):
        near = np.asarray([i for i in near if i != j], dtype=int)
        out[j] = distance(np.linalg.norm(c[near] - c[j], axis=1), a[j], a[near]).min()
    return out


def _limit_distance(d, aj, al):
    """``d - x_l``: the distance from ``c_j`` to the limit point inside ``l`` (module docstring)."""
    disc = np.sqrt(np.maximum((d**2 - (aj + al) ** 2) * (d**2 - (aj - al) ** 2), 0.0))
    return d - (d**2 + al**2 - aj**2 - disc) / (2.0 * d)


def _log_abs_hankel(n: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``log |H_n(x)|`` (M, orders) for orders ``n`` (1, orders) and arguments ``x`` (M,) (0 where
    ``x`` is infinite: no singularity, no neighbour); past double precision, Debye's large-order form
    ``|H_n(x)| ~ |Y_n(x)| ~ sqrt(2 / (pi n)) (2 n / (e x))^n`` (DLMF 10.19.2)."""
    x = np.asarray(x, dtype=float)[:, None]
    out = np.zeros(np.broadcast_shapes(n.shape, x.shape))
    finite = np.isfinite(x[:, 0])
    if finite.any():
        xf, nn = x[finite], np.broadcast_to(n, (int(finite.sum()), n.shape[1])).astype(float)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            h = np.abs(special.hankel1(nn, xf))
            debye = 0.5 * np.log(2.0 / (np.pi * np.maximum(nn, 1.0))) + nn * np.log(
                2.0 * np.maximum(nn, 1.0) / (np.e * xf)
            )
        out[finite] = np.where(np.isfinite(h) & (h > 0), np.log(np.where(h > 0, h, 1.0)), debye)
    return out


def neighbour_distance(cylinders: Cylinders) -> np.ndarray:
    """Distance (M,) in m from each centre to the nearest point of another cylinder,
    ``min_l |c_j - c_l| - a_l`` (inf for M = 1)."""
    return _nearest_over_neighbours(cylinders, lambda d, aj, al: d - al)


def _log_estimates(cylinders: Cylinders, source, k: float, medium, t=None, rho=None) -> tuple[np.ndarray, ...]:
    """``log e_j(n)`` (M, MAX_ORDER + 2) of the module docstring, the log of its reference (the
    largest low-order ``|T_jm H_m(k rho_j)|``, (M,)), the size rule's orders (M,) and ``rho`` (M,).

    ``t`` (M, MAX_ORDER + 2), ``|T_jn|`` for n = 0.., and ``rho`` (M,) replace the circles' own
    (shapes: their T-matrices' profiles, and their neighbours' circumscribed circles)."""
    from .tmatrix import t_matrix

    a = cylinders.radii
    rho = singularity_distance(cylinders, source) if rho is None else rho
    near = neighbour_distance(cylinders)
    n = np.arange(MAX_ORDER + 2)[None, :]
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if t is None:
            t = np.abs(t_matrix(cylinders, medium, k, np.full(len(cylinders), MAX_ORDER + 1)).t[:, MAX_ORDER + 1 :])
        # an underflowed T_n (or one lost to an overflowed Hankel function) is converged: log 0
        log_t = np.where(np.isfinite(t) & (t > 0), np.log(np.where(t > 0, t, 1.0)), -np.inf)
        log_amp = log_t + _log_abs_hankel(n, k * rho)
        log_est = log_amp + np.maximum(0.0, _log_abs_hankel(n, k * near))
    log_est += np.log(np.maximum(1.0, n / (k * a)[:, None]))
    log_amp = np.where(np.isnan(log_amp), -np.inf, log_amp)
    log_est = np.where(np.isnan(log_est), -np.inf, log_est)
    n_size = np.minimum(size_order(k * a), MAX_ORDER)
    ref = np.max(np.where(n <= n_size[:, None], log_amp, -np.inf), axis=1)
    return log_est, ref, n_size, rho


def default_orders(cylinders: Cylinders, source, k: float, tol: float = DEFAULT_TOL, *, medium) -> np.ndarray:
    """Truncation order (M,) of each cylinder for a relative accuracy ``tol`` of the scattered
    coefficients, the TSCS, region energies and their gradients (the estimate ``e_j(n)`` of the
    module docstring).

    Args:
        cylinders: the layout.
        source: the incident field (a line source counts as a singularity, a plane wave does not).
        k: background wavenumber in rad/m.
        tol: accepted relative error, in (0, 1).
        medium: the background fluid (the T-matrix of a penetrable cylinder depends on it).

    Returns:
        int array (M,).
    """
    return _orders_from_estimates(cylinders, tol, *_log_estimates(cylinders, source, k, medium))


def _orders_from_estimates(cylinders, tol, log_est, ref, n_size, rho) -> np.ndarray:
    """The smallest order per scatterer past which the estimate stays below ``tol`` (default_orders)."""
    orders = np.empty(len(cylinders), dtype=int)
    for j in range(len(cylinders)):  # M short searches over an order axis
        tail = log_est[j] <= np.log(tol) + ref[j]
        # smallest N >= n_size whose next order (and every later one) is below tol
        ok = np.flatnonzero(np.logical_and.accumulate(tail[::-1])[::-1][1:])
        ok = ok[ok >= n_size[j]]
        if ok.size == 0:
            # warn only when the estimate stays far from converged at the cap
            if log_est[j, MAX_ORDER + 1] > np.log(WARN_FACTOR * tol) + ref[j]:
                warnings.warn(
                    f"cylinder {j} would need more than {MAX_ORDER} orders for a relative accuracy {tol:g} "
                    f"(its nearest singularity is {rho[j]:.4g} m from its centre, radius {cylinders.radii[j]:.4g} "
                    f"m); using {MAX_ORDER}. Pass order= explicitly to go further.",
                    RuntimeWarning,
                    stacklevel=3,
                )
            orders[j] = MAX_ORDER
        else:
            orders[j] = int(ok[0])
    return orders


def estimated_error(cylinders: Cylinders, source, k: float, orders, *, medium) -> np.ndarray:
    """The estimate (M,) of the relative error that truncating cylinder ``j`` at ``orders[j]`` leaves:
    ``max_{n > N_j} e_j(n)`` over its reference (module docstring); 0 past the orders it covers."""
    m = len(cylinders)
    arr = np.asarray(orders)
    if arr.dtype.kind not in "iu" or arr.shape not in ((), (m,)) or (arr < 0).any():
        raise ValueError(f"orders must be a non-negative integer or {m} of them (one per cylinder); got {orders!r}")
    orders = np.broadcast_to(arr.astype(int), (m,))
    log_est, ref, _, _ = _log_estimates(cylinders, source, k, medium)
    n = np.arange(MAX_ORDER + 2)[None, :]
    tail = np.where(n > orders[:, None], log_est, -np.inf).max(axis=1)
    # a cylinder that scatters nothing (a penetrable one matched to the medium) has ref = -inf:
    # nothing to truncate
    with np.errstate(over="ignore", invalid="ignore"):
        return np.where(np.isneginf(ref) | np.isneginf(tail), 0.0, np.exp(tail - ref))


#: The estimate is not trusted (module docstring; docs/results/truncation) at the order cap, and
#: where the line source is closer to a cylinder's centre than this many radii.
UNTRUSTED_SOURCE_RADII = 1.5
#: Cylinders an a-posteriori check takes at most (those with the largest a-priori estimates).
CHECK_SAMPLE = 64


def untrusted(cylinders: Cylinders, source, orders) -> np.ndarray:
    """Indices of the cylinders whose a-priori estimate cannot be trusted: at :data:`MAX_ORDER`, or
    within :data:`UNTRUSTED_SOURCE_RADII` radii of a singular point of the source."""
    close = _source_distance(cylinders, source) < UNTRUSTED_SOURCE_RADII * cylinders.radii
    return np.flatnonzero(close | (np.asarray(orders) >= MAX_ORDER))


def a_posteriori_error(solution, cylinders=None) -> np.ndarray:
    """The truncation error a solved layout left, measured one order past each cylinder's own.

    For cylinder ``j`` truncated at ``N_j``, the first neglected scattered coefficients are
    ``b_{j,n} = T_{j,n} e_{j,n}`` at ``n = +-(N_j + 1)``, with ``e`` the solved exciting field's
    coefficients there (the incident ones plus every other cylinder's translated waves, Graf's
    theorem, DLMF 10.23.7: one order more than the solve held); weighted as the a-priori estimate
    is, ``max(1, |H_n(k s_j)|) max(1, n / (k a_j))``, relative to ``max_m |b_{j,m}|``: what the
    estimate ``e_j(n)`` of the module docstring predicts, with the field's true amplitude in place of
    ``|H_n(k rho_j)|``.

    Args:
        solution: a :class:`scatter.Solution` (any frequency-domain method).
        cylinders: indices of the cylinders to check (default: the :data:`CHECK_SAMPLE` with the
            largest a-priori estimates, and every :func:`untrusted` one among them first).

    Returns:
        (len(cylinders),) the relative errors, in the order of ``cylinders``.
    """
    from .bessel import outgoing_waves
    from .tmatrix import t_matrix

    system = solution.system
    cyl, k, orders = system.cylinders, system.k, np.asarray(system.orders)
    m = len(cyl)
    if cylinders is None:
        est = estimated_error(cyl, system.source, k, orders, medium=system.medium)
        first = untrusted(cyl, system.source, orders)
        ranked = np.argsort(-est, kind="stable")
        cylinders = np.concatenate([first, ranked[~np.isin(ranked, first)]])[:CHECK_SAMPLE]
    idx = np.asarray(cylinders, dtype=int).reshape(-1)
    if idx.size and (idx.min() < 0 or idx.max() >= m):
        raise ValueError(f"cylinders must be indices in 0..{m - 1}; got {cylinders!r}")
    nmax = int(orders.max())
    b = system.scattered  # (M, 2 nmax + 1)
    top = np.zeros(m, dtype=int)
    top[idx] = orders[idx] + 1
    tm = t_matrix(cyl, system.medium, k, top)
    out = np.empty(idx.size)
    near = neighbour_distance(cyl)
    q = np.arange(-nmax, nmax + 1)
    for i, j in enumerate(idx):
        n1 = int(orders[j]) + 1
        excite = system.source.coefficients(cyl.centers[j : j + 1], k, n1)[0, [0, -1]]  # orders -n1, n1
        others = np.flatnonzero(np.arange(m) != j)
        if others.size:
            waves = outgoing_waves(cyl.centers[j] - cyl.centers[others], k, nmax + n1)  # h_d, d = -(nmax+n1)..
            mid = nmax + n1
            for s_i, n in enumerate((-n1, n1)):
                excite[s_i] += np.sum(waves[:, mid + q - n] * b[others])
        t_n = tm.t[j, [tm.t.shape[1] // 2 - n1, tm.t.shape[1] // 2 + n1]]
        lost = np.abs(t_n * excite).max()
        with np.errstate(over="ignore"):
            reach = max(1.0, float(np.abs(special.hankel1(n1, k * near[j])))) if np.isfinite(near[j]) else 1.0
        ref = np.abs(b[j]).max()
        if ref == 0 or lost == 0:
            out[i] = 0.0
        elif not np.isfinite(reach):  # H_n overflowed at the neighbour's surface: Debye's form in logs
            log_reach = float(_log_abs_hankel(np.array([[n1]]), np.array([k * near[j]]))[0, 0])
            out[i] = float(np.exp(np.log(lost) + log_reach - np.log(ref)) * max(1.0, n1 / (k * cyl.radii[j])))
        else:
            out[i] = lost * reach * max(1.0, n1 / (k * cyl.radii[j])) / ref
    return out


def check_tol(tol: float) -> float:
    """The truncation's relative accuracy ``order_tol`` as a float in (0, 1), or a ValueError naming it."""
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and 0 < tol < 1):
        raise ValueError(f"order_tol must be a number in (0, 1); got {tol!r}")
    return float(tol)
