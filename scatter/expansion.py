"""Evaluation of multipole expansions about many centres at many points, in memory-bounded chunks.

``u(x_p) = sum_j sum_n c_{jn} h_n(x_p - c_j)`` and its adjoint ``g_{jn} = sum_p conj(h_n(x_p - c_j)) v_p``
(the map whose transpose-conjugate is the evaluation), both vectorized over points, centres and
orders; the Python loop runs over chunks of points only.
"""

from __future__ import annotations

import numpy as np

from .bessel import outgoing_waves

__all__ = ["outgoing_field", "outgoing_adjoint"]

_CHUNK_ENTRIES = 1 << 21  # complex entries of the wave table per chunk (~32 MB)


def _chunks(p: int, m: int, width: int):
    step = max(1, _CHUNK_ENTRIES // max(1, m * width))
    for start in range(0, p, step):
        yield slice(start, min(p, start + step))


def _active(orders, m: int, nmax: int):
    """(M, 2 nmax + 1) mask of each cylinder's own orders (None: all)."""
    if orders is None:
        return None
    return np.abs(np.arange(-nmax, nmax + 1))[None, :] <= np.asarray(orders)[:, None]


def _waves(points, centers, k, nmax, active):
    """h_n(x_p - c_j) (p, M, 2 nmax + 1), zero beyond each cylinder's order: near a small cylinder the
    high orders of a larger neighbour would overflow (inf * 0 = NaN)."""
    with np.errstate(over="ignore", invalid="ignore"):
        waves = outgoing_waves(points[:, None, :] - centers[None, :, :], k, nmax)
    if active is not None:
        waves = np.where(active[None], waves, 0.0)
    return waves


def outgoing_field(
    points: np.ndarray, centers: np.ndarray, coeffs: np.ndarray, k: float, per_cylinder: bool = False, orders=None
) -> np.ndarray:
    """Evaluate ``sum_n c_{jn} h_n(x_p - c_j)``.

    Args:
        points: (P, 2) m, none at a centre.
        centers: (M, 2) m.
        coeffs: (M, 2N + 1) complex, orders ``-N..N``.
        k: wavenumber, rad/m.
        per_cylinder: return each cylinder's contribution separately.
        orders: (M,) order of each cylinder (coefficients beyond it are ignored), default all.

    Returns:
        complex (P,), or (P, M) if ``per_cylinder``.
    """
    m, width = coeffs.shape
    nmax = (width - 1) // 2
    out = np.zeros((len(points), m) if per_cylinder else len(points), dtype=complex)
    active = _active(orders, m, nmax)
    for sl in _chunks(len(points), m, width):
        waves = _waves(points[sl], centers, k, nmax, active)  # (p, M, width)
        contrib = np.einsum("pjn,jn->pj", waves, coeffs)
        out[sl] = contrib if per_cylinder else contrib.sum(axis=1)
    return out


def outgoing_adjoint(
    points: np.ndarray, centers: np.ndarray, values: np.ndarray, k: float, nmax: int, orders=None
) -> np.ndarray:
    """``g_{jn} = sum_p conj(h_n(x_p - c_j)) v_p``, complex (M, 2 nmax + 1), for values ``v`` (P,);
    zero beyond each cylinder's ``orders`` (M,) if given."""
    m = len(centers)
    width = 2 * nmax + 1
    out = np.zeros((m, width), dtype=complex)
    active = _active(orders, m, nmax)
    for sl in _chunks(len(points), m, width):
        waves = _waves(points[sl], centers, k, nmax, active)
        out += np.einsum("pjn,p->jn", waves.conj(), values[sl])
    return out
