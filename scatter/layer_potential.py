"""Fields of a shaped scatterer near and inside it: its layer potentials.

The outgoing expansion ``sum_n b_n H_n(k r) e^{i n theta}`` of a shape converges only outside its
circumscribed circle. Nearer, and inside a penetrable shape, the field is the layer potential of
the boundary densities that :mod:`scatter.boundary_integral` solved for each incident regular wave
``V_m``, combined with the exciting coefficients ``e_m`` of the solved layout (``sigma = sum_m e_m
sigma_m``; linearity): with ``Phi_k(x, y) = (i/4) H_0(k |x - y|)``,

- soft: ``u_sc = int [d Phi / d nu(y) - i eta Phi] sigma ds`` (``eta = k``);
- rigid: ``u_sc = int [Phi + i eta d Phi / d nu(y)] sigma ds`` (``eta = 1/k``);
- penetrable: ``u_sc = int [d Phi_0 / d nu(y) phi - rho0 Phi_0 psi] ds`` outside and
  ``v = int [rho1 Phi_1 psi - d Phi_1 / d nu(y) phi] ds`` inside (Green's representations;
  Colton & Kress 2019, Theorem 2.1).

The densities are trigonometric interpolants on the ``2n`` nodes; the potentials are integrated by
the trapezoidal rule on ``F`` times as many (the combined density of the excitation interpolated,
the curve evaluated there), ``F`` of :data:`UPSAMPLE` per point, the least with
``d >= NEAR_SPACINGS h / F`` at the point's distance ``d`` from the boundary (``h`` the node
spacing there, ``|x'| pi / n``): the error of the near-singular integrand falls as ``exp(-2 pi d F / h)`` (Barnett,
*SIAM J. Sci. Comput.* 36 (2014) A427), ~1e-10 at 3.7 fine spacings. Points closer than ``NEAR_SPACINGS
h / max(UPSAMPLE)`` (0.2 % of a node spacing) to the boundary, on it included, get NaN with a
warning (the potentials' limits on the boundary are not evaluated).
"""

from __future__ import annotations

import warnings
from functools import lru_cache

import numpy as np
from scipy import special

from .boundary_integral import _densities, shape_t_matrix
from .curves import Curve

__all__ = ["potential", "UPSAMPLE", "NEAR_SPACINGS"]

#: The refinements of the potentials' trapezoidal rule over the solve's nodes, coarsest first.
UPSAMPLE = (8, 32, 128, 512, 2048)
#: Fine spacings a point must be from the boundary for a refinement (1e-10: module docstring).
NEAR_SPACINGS = 3.7
_CHUNK = 2_000_000  # point-node pairs per block


def _upsample(values: np.ndarray, factor: int) -> np.ndarray:
    """The trigonometric interpolant of ``values`` (2n, R) at ``factor`` times as many equispaced
    points (the Nyquist mode split evenly, so that a real function stays real)."""
    m = values.shape[0]
    c = np.fft.fft(values, axis=0)
    half = m // 2
    out = np.zeros((m * factor,) + values.shape[1:], dtype=complex)
    out[:half] = c[:half]
    out[-half + 1 :] = c[half + 1 :]
    out[half] = 0.5 * c[half]
    out[-half] = 0.5 * c[half]
    return np.fft.ifft(out, axis=0) * factor


def _kernels(points: np.ndarray, x: np.ndarray, normal: np.ndarray, k: float, gradient: bool):
    """``Phi`` and ``d Phi / d nu(y)`` (P, Q) between ``points`` and nodes ``x`` (normals ``normal``),
    or their gradients in ``x`` (P, Q, 2): ``grad Phi = -(i k / 4) H_1 d / r`` and ``grad dPhi/dnu(y)
    = (i k / 4) [nu H_1 / r + (nu . d) (k r H_0 - 2 H_1) d / r^3]``, ``d = x - y`` (``H_1' = H_0 -
    H_1 / z``, DLMF 10.6.2)."""
    diff = points[:, None, :] - x[None, :, :]
    r = np.linalg.norm(diff, axis=-1)
    kr = k * r
    h0, h1 = special.hankel1(0, kr), special.hankel1(1, kr)
    nd = np.einsum("jd,pjd->pj", normal, diff)
    if not gradient:
        return 0.25j * h0, 0.25j * k * h1 * nd / r
    grad_phi = (-0.25j * k * h1 / r)[..., None] * diff
    grad_dphi = 0.25j * k * ((h1 / r)[..., None] * normal[None] + (nd * (kr * h0 - 2 * h1) / r**3)[..., None] * diff)
    return grad_phi, grad_dphi


@lru_cache(maxsize=16)
def _solved(curve, kind, k, interior, order):
    """``(N, n, densities)``: the boundary densities of each incident wave on the ``2n`` nodes that
    the T-matrix of order ``N`` converged at (penetrable: ``(phi, psi)``)."""
    tm = shape_t_matrix(curve, kind, k, interior=interior, order=order)
    n = tm.nodes // 2
    _, dens, _ = _densities(curve, kind, k, tm.order, n, interior)
    return tm.order, n, dens


@lru_cache(maxsize=16)
def _fine_nodes(curve, n: int, factor: int):
    """The ``2 n factor`` fine nodes: points, unit normals and trapezoidal weights ``|x'| pi / (n F)``."""
    t = np.pi * np.arange(2 * n * factor) / (n * factor)
    x, dx, _ = curve.frame(t)
    speed = np.linalg.norm(dx, axis=1)
    normal = np.stack([dx[:, 1], -dx[:, 0]], -1) / speed[:, None]
    return x, normal, (np.pi / (n * factor)) * speed


def _evaluate(kind, k, interior, x, normal, dens, points, inside: bool, gradient: bool) -> np.ndarray:
    """The potentials of the fine densities ``dens`` (times the weights) at ``points``."""
    out = np.empty((len(points), 2) if gradient else len(points), dtype=complex)
    step = max(1, _CHUNK // max(1, len(x)))
    for start in range(0, len(points), step):
        sl = slice(start, start + step)
        if inside:  # penetrable interior: v = int [rho1 Phi_1 psi - dPhi_1/dnu phi]
            k1, _, rho1 = interior
            phi, dphi = _kernels(points[sl], x, normal, k1, gradient)
            out[sl] = rho1 * np.tensordot(dens[1], phi, axes=(0, 1)) - np.tensordot(dens[0], dphi, axes=(0, 1))
            continue
        phi, dphi = _kernels(points[sl], x, normal, k, gradient)
        if kind == "soft":
            out[sl] = np.tensordot(dens, dphi - 1j * k * phi, axes=(0, 1))
        elif kind == "rigid":
            out[sl] = np.tensordot(dens, phi + 1j / k * dphi, axes=(0, 1))
        else:
            out[sl] = np.tensordot(dens[0], dphi, axes=(0, 1)) - interior[1] * np.tensordot(dens[1], phi, axes=(0, 1))
    return out


def potential(
    curve: Curve, kind: str, k: float, interior, order: int, points, exciting, inside: bool = False, gradient=False
):
    """A shape's own scattered field (or, ``inside``, a penetrable one's interior field; with
    ``gradient``, their gradients (P, 2)) at ``points`` (P, 2) m of its own frame, for the exciting
    coefficients (2N + 1,) of ``sum_m e_m V_m`` in that frame: each point on the coarsest refinement
    of :data:`UPSAMPLE` that its distance from the boundary allows (module docstring; a gradient, one
    order more singular, asks one fine spacing more)."""
    from scipy.spatial import cKDTree

    interior = None if interior is None else tuple(float(v) for v in interior)
    if inside and kind != "penetrable":
        raise ValueError(f"a {kind} shape has no interior field")
    _, n, dens = _solved(curve, kind, float(k), interior, order)
    combined = tuple(d @ exciting for d in dens) if kind == "penetrable" else dens @ exciting
    pts = np.asarray(points, dtype=float)
    out = np.empty((len(pts), 2) if gradient else len(pts), dtype=complex)
    need = NEAR_SPACINGS + (1.0 if gradient else 0.0)
    todo = np.arange(len(pts))
    for factor in UPSAMPLE:
        x, normal, ds = _fine_nodes(curve, n, factor)
        d, nearest = cKDTree(x).query(pts[todo])
        ok = d >= need * ds[nearest]  # the local fine spacing |x'| pi / (n F)
        if ok.any():
            if kind == "penetrable":
                fine = tuple(_upsample(c, factor) * ds for c in combined)
            else:
                fine = _upsample(combined, factor) * ds
            sel = todo[ok]
            out[sel] = _evaluate(kind, float(k), interior, x, normal, fine, pts[sel], inside, gradient)
        todo = todo[~ok]
        if todo.size == 0:
            return out
    limit = float((need * ds[nearest[~ok]]).max())
    warnings.warn(
        f"{todo.size} point(s) lie within {limit:.2g} m of the boundary of {curve!r} (e.g. {pts[todo[0]].tolist()} m in "
        "its own frame), where its layer potentials lose accuracy: NaN there. Move them off the boundary by at least "
        "that much",
        RuntimeWarning,
        stacklevel=4,
    )
    out[todo] = complex(np.nan, np.nan)
    return out
