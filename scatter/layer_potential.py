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
the trapezoidal rule on ``F`` times as many, ``F`` of :data:`UPSAMPLE` per point, the least with
``d >= NEAR_SPACINGS h / F`` at the point's distance ``d`` from the boundary (``h`` the largest
node spacing): the error of the near-singular integrand falls as ``exp(-2 pi d F / h)`` (Barnett,
*SIAM J. Sci. Comput.* 36 (2014) A427), ~1e-10 at 3.7 fine spacings. Closer than ``NEAR_SPACINGS h
/ max(UPSAMPLE)`` (about 3 % of a node spacing) the error grows as that exponential says.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import special

from .boundary_integral import _densities, shape_t_matrix
from .curves import Curve

__all__ = ["ShapeField", "shape_field", "potential", "UPSAMPLE", "NEAR_SPACINGS"]

#: The refinements of the potentials' trapezoidal rule over the solve's nodes, coarsest first.
UPSAMPLE = (8, 32, 128)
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


@dataclass(frozen=True, eq=False)
class ShapeField:
    """The layer potentials of one shape (its own frame, unrotated) for any excitation.

    Attributes:
        kind, k, interior: as :func:`scatter.boundary_integral.shape_t_matrix`; order: N.
        spacing: the largest spacing ``h`` of the solve's nodes, m; factor: the refinement ``F``.
        x, normal, ds: the fine quadrature nodes (Q, 2) m, unit normals and weights ``|x'| dt`` (m).
        density: the densities (Q, 2N + 1) of each incident wave (for penetrable shapes ``(phi,
            psi)``), interpolated onto the fine nodes.
    """

    kind: str
    k: float
    interior: tuple | None
    order: int
    spacing: float
    factor: int
    x: np.ndarray
    normal: np.ndarray
    ds: np.ndarray
    density: object

    def _kernels(self, points: np.ndarray, k: float, gradient: bool):
        """``Phi`` and ``d Phi / d nu(y)`` (P, Q) between ``points`` and the nodes, or their
        gradients in ``x`` (P, Q, 2): ``grad Phi = -(i k / 4) H_1 d / r`` and ``grad dPhi/dnu(y) =
        (i k / 4) [nu H_1 / r + (nu . d) (k r H_0 - 2 H_1) d / r^3]``, ``d = x - y`` (``H_1' = H_0 -
        H_1 / z``, DLMF 10.6.2)."""
        diff = points[:, None, :] - self.x[None, :, :]
        r = np.linalg.norm(diff, axis=-1)
        kr = k * r
        h0, h1 = special.hankel1(0, kr), special.hankel1(1, kr)
        nd = np.einsum("jd,pjd->pj", self.normal, diff)
        if not gradient:
            return 0.25j * h0, 0.25j * k * h1 * nd / r
        grad_phi = (-0.25j * k * h1 / r)[..., None] * diff
        grad_dphi = (
            0.25j * k * ((h1 / r)[..., None] * self.normal[None] + (nd * (kr * h0 - 2 * h1) / r**3)[..., None] * diff)
        )
        return grad_phi, grad_dphi

    def _blocks(self, points: np.ndarray):
        step = max(1, _CHUNK // max(1, len(self.x)))
        for start in range(0, len(points), step):
            yield slice(start, start + step), points[start : start + step]

    def scattered(self, points, exciting, gradient: bool = False) -> np.ndarray:
        """The scattered field (P,) (or its gradient (P, 2), Pa/m) at ``points`` (P, 2) m outside the
        shape, in its own frame, for the exciting coefficients ``exciting`` (2N + 1,) of ``sum_m e_m
        V_m`` in that frame."""
        pts = np.asarray(points, dtype=float)
        out = np.empty((len(pts), 2) if gradient else len(pts), dtype=complex)
        if self.kind == "penetrable":
            phi_d, psi_d = (d @ exciting * self.ds for d in self.density)
            rho0 = self.interior[1]
        else:
            sigma = self.density @ exciting * self.ds
        for sl, block in self._blocks(pts):
            phi, dphi = self._kernels(block, self.k, gradient)
            if self.kind == "soft":
                out[sl] = np.tensordot(sigma, dphi - 1j * self.k * phi, axes=(0, 1))
            elif self.kind == "rigid":
                out[sl] = np.tensordot(sigma, phi + 1j / self.k * dphi, axes=(0, 1))
            else:
                out[sl] = np.tensordot(phi_d, dphi, axes=(0, 1)) - rho0 * np.tensordot(psi_d, phi, axes=(0, 1))
        return out

    def inside(self, points, exciting, gradient: bool = False) -> np.ndarray:
        """The interior pressure (P,) (or its gradient (P, 2)) of a penetrable shape at ``points`` (P, 2)
        m inside it (own frame)."""
        if self.kind != "penetrable":
            raise ValueError(f"a {self.kind} shape has no interior field")
        k1, _, rho1 = self.interior
        pts = np.asarray(points, dtype=float)
        phi_d, psi_d = (d @ exciting * self.ds for d in self.density)
        out = np.empty((len(pts), 2) if gradient else len(pts), dtype=complex)
        for sl, block in self._blocks(pts):
            phi, dphi = self._kernels(block, k1, gradient)
            out[sl] = rho1 * np.tensordot(psi_d, phi, axes=(0, 1)) - np.tensordot(phi_d, dphi, axes=(0, 1))
        return out


def shape_field(
    curve: Curve, kind: str, k: float, interior=None, order: int | None = None, factor: int = UPSAMPLE[0]
) -> ShapeField:
    """The :class:`ShapeField` of ``curve`` refined ``factor`` times (cached), its densities solved at
    the node count that the T-matrix of the same order converged at."""
    interior = None if interior is None else tuple(float(v) for v in interior)
    return _shape_field(curve, kind, float(k), interior, order, int(factor))


@lru_cache(maxsize=16)
def _solved(curve, kind, k, interior, order):
    tm = shape_t_matrix(curve, kind, k, interior=interior, order=order)
    n = tm.nodes // 2
    _, dens, nd = _densities(curve, kind, k, tm.order, n, interior)
    return tm.order, n, dens, float(nd.speed.max() * np.pi / n)


@lru_cache(maxsize=64)
def _shape_field(curve, kind, k, interior, order, factor) -> ShapeField:
    order, n, dens, spacing = _solved(curve, kind, k, interior, order)
    t = np.pi * np.arange(2 * n * factor) / (n * factor)
    x, dx, _ = curve.frame(t)
    speed = np.linalg.norm(dx, axis=1)
    normal = np.stack([dx[:, 1], -dx[:, 0]], -1) / speed[:, None]
    ds = (np.pi / (n * factor)) * speed
    fine = tuple(_upsample(d, factor) for d in dens) if kind == "penetrable" else _upsample(dens, factor)
    return ShapeField(kind, k, interior, order, spacing, factor, x, normal, ds, fine)


def potential(
    curve: Curve, kind: str, k: float, interior, order: int, points, exciting, inside: bool = False, gradient=False
):
    """Shape's own scattered field (or, ``inside``, its interior field; with ``gradient``, their
    gradients (P, 2)) at ``points`` (P, 2) m of its own frame for the exciting coefficients
    (2N + 1,), each point on the coarsest refinement of :data:`UPSAMPLE` that its distance from the
    boundary allows (module docstring; a gradient, one order more singular, asks one fine spacing more)."""
    pts = np.asarray(points, dtype=float)
    out = np.empty((len(pts), 2) if gradient else len(pts), dtype=complex)
    need = NEAR_SPACINGS + (1.0 if gradient else 0.0)
    todo = np.arange(len(pts))
    for level, factor in enumerate(UPSAMPLE):
        field = shape_field(curve, kind, k, interior, order, factor)
        if level < len(UPSAMPLE) - 1:
            from scipy.spatial import cKDTree

            d, _ = cKDTree(field.x).query(pts[todo])
            ok = d >= need * field.spacing / factor
        else:
            ok = np.ones(todo.size, dtype=bool)
        if ok.any():
            sel = todo[ok]
            evaluate = field.inside if inside else field.scattered
            out[sel] = evaluate(pts[sel], exciting, gradient)
        todo = todo[~ok]
        if todo.size == 0:
            break
    return out
