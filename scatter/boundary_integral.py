"""The T-matrix of a smooth shape in the cylindrical-wave basis, by a Nystrom boundary integral.

A scatterer bounded by a :class:`scatter.curves.Curve` ``Gamma`` (outward normal ``nu``) excited by
the regular wave ``V_m = J_m(k r) e^{i m theta}`` radiates ``sum_n T_nm H_n(k r) e^{i n theta}``
outside its circumscribed circle (the convention of :mod:`scatter.tmatrix`, where the circle's T is
diagonal). With ``Phi(x, y) = (i/4) H_0(k |x - y|)`` and the layer operators on ``Gamma``

    S phi = int Phi phi ds,   K phi = int d Phi / d nu(y) phi ds,   K' phi = int d Phi / d nu(x) phi ds,
    T phi = d/dnu(x) int d Phi / d nu(y) phi ds = d/ds S (d phi / ds) + k^2 nu . S (nu phi)  (Maue),

(Colton & Kress, *Inverse Acoustic and Electromagnetic Scattering Theory*, 4th ed. 2019, sections
3.1 and 3.6; jump relations ``(D phi)_+ = (K + 1/2) phi``, ``(d S psi / d nu)_+ = (K' - 1/2) psi``):

- **soft** (``u = 0``): ``u_sc = (D - i eta S) sigma`` with ``(1/2 + K - i eta S) sigma = -u_inc``,
  ``eta = k`` (the combined-field equation, Colton & Kress Theorem 3.11; no interior resonance);
- **rigid** (``du/dnu = 0``): ``u_sc = (S + i eta D) sigma`` with ``(K' - 1/2 + i eta T) sigma =
  -du_inc/dnu``, ``eta = 1/k`` (Burton & Miller 1971; the hypersingular ``T`` by Maue's formula with
  trigonometric differentiation, Kress 1995, *J. Comput. Appl. Math.* 61, 345);
- **penetrable** (``u = v`` and ``(1/rho0) du/dnu = (1/rho1) dv/dnu``): the direct Green
  representations outside (``k0, rho0``) and inside (``k1, rho1``) in the unknowns ``phi = u`` and
  ``psi = (1/rho0) du/dnu`` on ``Gamma``, combined as Mueller's second-kind system (Kress & Roach
  1978, *J. Math. Phys.* 19, 1433), whose hypersingular parts cancel in ``T0 - T1``:

      [(rho0 + rho1)/2 - rho1 K0 + rho0 K1] phi + rho0 rho1 (S0 - S1) psi = rho1 u_inc
      [(rho0 + rho1)/2 + rho0 K0' - rho1 K1'] psi - (T0 - T1) phi = du_inc/dnu,

  and ``u_sc = D0 phi - rho0 S0 psi`` outside.

Every operator is discretized by Kress's Nystrom method on ``2n`` equispaced parameters
``t_j = pi j / n``: a kernel ``M(t, tau) = M1 ln(4 sin^2((t - tau)/2)) + M2`` with smooth ``M1, M2``
is integrated by the weights ``R_j(t) = -(2 pi / n) sum_{m=1}^{n-1} cos(m (t - t_j)) / m - (pi / n^2)
cos(n (t - t_j))`` for the logarithmic part and the trapezoidal rule for ``M2`` (Colton & Kress, eqs.
3.109-3.113); the convergence is exponential for analytic curves. The outgoing coefficients follow
from Graf's addition theorem ``Phi(x, y) = (i/4) sum_n H_n(k r_x) e^{i n theta_x} J_n(k r_y)
e^{-i n theta_y}`` (``r_x > r_y``) under the trapezoidal rule.

A rotation by ``alpha`` is exact: ``T_nm(alpha) = e^{-i (n - m) alpha} T_nm(0)`` (:func:`rotated`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import special

from .bessel import regular_waves_and_normal
from .curves import Curve
from .medium import Medium
from .tmatrix import CylinderTMatrix, t_matrix
from .truncation import size_order

__all__ = [
    "ShapeTMatrix",
    "shape_t_matrix",
    "shape_t_matrices",
    "rotated",
    "layer_operators",
    "LayerOperators",
    "DEFAULT_SHAPE_TOL",
    "MAX_NODES",
    "MAX_SHAPE_ORDER",
]

#: Relative change of the T-matrix between two node counts under which it counts as converged.
DEFAULT_SHAPE_TOL = 1e-10
#: The most nodes ``2n`` the automatic choice takes before it refuses a shape as unresolved.
MAX_NODES = 2048
_EULER = 0.57721566490153286061


@dataclass(frozen=True, eq=False)
class LayerOperators:
    """The Nystrom matrices (2n, 2n) of the layer operators of one curve at one wavenumber,
    acting on values at the nodes (standard normalization, no factor 2)."""

    k: float
    single: np.ndarray  #: S
    double: np.ndarray  #: K
    adjoint_double: np.ndarray  #: K'
    hypersingular: np.ndarray  #: T (Maue's formula)


@dataclass(frozen=True, eq=False)
class _Grid:
    """What depends on the node count ``2n`` only (cached per n): the parameters, the diagonal
    weight ``R_0``, the upper-triangle indices and, on them, ``A_ij = R_{|i - j|} - (pi / n)
    ln(4 sin^2((t_i - t_j)/2))``: the weight of a kernel's logarithmic factor ``M1`` once the
    trapezoidal rule's share of it is taken out of ``M2`` (module docstring)."""

    t: np.ndarray
    log_weight0: float
    upper: tuple
    log_split: np.ndarray


@lru_cache(maxsize=32)
def _grid(n: int) -> _Grid:
    t = np.pi * np.arange(2 * n) / n
    d = np.arange(2 * n)
    m = np.arange(1, n)
    r = -(2 * np.pi / n) * (np.cos(np.outer(d * np.pi / n, m)) / m).sum(axis=1) - (np.pi / n**2) * np.cos(d * np.pi)
    iu = np.triu_indices(2 * n, 1)
    lag = iu[1] - iu[0]  # 1..2n-1
    log_sin = np.log(4 * np.sin(lag * (np.pi / n) / 2) ** 2)
    out = _Grid(t, float(r[0]), iu, r[lag] - (np.pi / n) * log_sin)
    for arr in (out.t, out.log_split, *out.upper):
        arr.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class _Nodes:
    grid: _Grid
    x: np.ndarray  # (2n, 2)
    dx: np.ndarray
    ddx: np.ndarray
    speed: np.ndarray  # |x'|
    normal: np.ndarray  # unit outward normal (2n, 2)
    distance: np.ndarray  # |x_i - x_j| on the upper triangle
    normal_i: np.ndarray  # nu_i . (x_i - x_j) (2n, 2n)

    @property
    def normal_j(self) -> np.ndarray:
        """``nu_j . (x_i - x_j) = -(nu_j . (x_j - x_i))`` (2n, 2n): the transpose of ``normal_i``, negated."""
        return -self.normal_i.T

    @property
    def t(self) -> np.ndarray:
        return self.grid.t

    @property
    def n(self) -> int:
        return self.t.size // 2


def _nodes(curve: Curve, n: int) -> _Nodes:
    grid = _grid(n)
    x, dx, ddx = curve.frame(grid.t)
    speed = np.linalg.norm(dx, axis=1)
    normal = np.stack([dx[:, 1], -dx[:, 0]], -1) / speed[:, None]
    iu = grid.upper
    diff = x[:, None, :] - x[None, :, :]  # formed before the products: nu . (x_i - x_j) = O(|x_i - x_j|^2) nearby
    normal_i = np.einsum("id,ijd->ij", normal, diff)
    distance = np.hypot(diff[iu[0], iu[1], 0], diff[iu[0], iu[1], 1])
    return _Nodes(grid, x, dx, ddx, speed, normal, distance, normal_i)


def layer_operators(curve: Curve, k: float, n: int) -> LayerOperators:
    """S, K, K' and T of ``curve`` at wavenumber ``k`` (rad/m) on ``2n`` nodes (module docstring)."""
    return _operators(_nodes(curve, n), k, ("single", "double", "adjoint_double", "hypersingular"))


def _trig_derivative(values: np.ndarray, axis: int) -> np.ndarray:
    """The derivative in the parameter of the trigonometric interpolant of ``values`` sampled on the
    ``2n`` equispaced nodes along ``axis`` (the Nyquist mode differentiated to 0), by FFT: the
    product with the circulant differentiation matrix ``D_lj = (1/2) (-1)^(l-j) cot((t_l - t_j)/2)``
    in ``O(n log n)`` per column (Trefethen, *Spectral Methods in MATLAB*, 2000, ch. 3)."""
    size = values.shape[axis]
    m = np.fft.fftfreq(size, 1.0 / size)
    m[size // 2] = 0.0
    shape = [1] * values.ndim
    shape[axis] = size
    return np.fft.ifft(np.fft.fft(values, axis=axis) * (1j * m).reshape(shape), axis=axis)


def _kernel_triangles(nd: _Nodes, k: float):
    """``(single_u, single_diagonal, dipole_u)``: Kress's weighted kernels of the single layer
    ``(i/2) H0(k r)`` and of the dipoles ``(i k/2) H1(k r) / r`` on the upper triangle of the node
    pairs, and the single layer's diagonal, before the geometric factors (speed, normals).

    Kress's weights of ``M(t, tau) = M1 ln(4 sin^2((t - tau)/2)) + M2`` give ``(1/2)(R M1 + w M2)``
    with ``w = pi / n``; once ``M2 = M - M1 ln(4 sin^2)`` is written out this is ``(1/2) M1 A + (w/2)
    M`` off the diagonal (``A`` of :class:`_Grid`), so each kernel needs only ``J0, Y0, J1, Y1`` of
    ``k |x_i - x_j|`` (Cephes, real argument), in real arithmetic on the upper triangle of the
    symmetric distance matrix; the diagonal takes the limits ``M2(t, t)`` (Colton & Kress 2019, eqs.
    3.109-3.113).
    """
    w = np.pi / nd.n
    split = nd.grid.log_split
    kr = k * nd.distance
    j0, y0, j1, y1 = special.j0(kr), special.y0(kr), special.j1(kr), special.y1(kr)
    # (i/2) H0(k r) = M1 ln(4 sin^2) + M2 with M1 = -J0 / (2 pi): (1/2) M1 A + (w/4) (i J0 - Y0)
    single_u = (-0.25 / np.pi) * split * j0 - (0.25 * w) * y0 + 1j * (0.25 * w) * j0
    # (i k/2) H1(k r) / r with M1 = -k J1 / (2 pi r): the same split, times k / r
    k_r = k / nd.distance
    dipole_u = k_r * ((-0.25 / np.pi) * split * j1 - (0.25 * w) * y1) + 1j * (0.25 * w) * k_r * j1
    # the single layer's diagonal: (1/2)(R_0 M1 + w M2(t, t)), M2(t, t) = i/2 - C/pi - ln(k |x'| / 2)/pi
    log_speed = np.log(0.5 * k * nd.speed) / np.pi
    single_diagonal = -0.25 * nd.grid.log_weight0 / np.pi + 0.5 * w * (0.5j - _EULER / np.pi - log_speed)
    return single_u, single_diagonal, dipole_u


def _dipole_diagonal(nd: _Nodes) -> np.ndarray:
    """The diagonal of K and K' (2n,): their smooth factors vanish there to second order, leaving the
    curvature term ``(w/2) (nu . x'') / (2 pi |x'|)``, the same at every wavenumber."""
    curv = np.einsum("ij,ij->i", nd.normal * nd.speed[:, None], nd.ddx) / (2 * np.pi * nd.speed**2)
    return 0.5 * (np.pi / nd.n) * curv


def _full(nd: _Nodes, upper: np.ndarray, diagonal) -> np.ndarray:
    """The symmetric (2n, 2n) matrix of the upper-triangle values ``upper`` and ``diagonal``."""
    n2 = nd.t.size
    iu = nd.grid.upper
    out = np.empty((n2, n2), dtype=complex)
    out[iu] = upper
    out[iu[1], iu[0]] = upper
    np.fill_diagonal(out, diagonal)
    return out


def _maue(nd: _Nodes, single_kernel: np.ndarray, k2_single_kernel: np.ndarray) -> np.ndarray:
    """Maue's hypersingular operator ``T = d/ds S d/ds + k^2 nu . S nu`` from the single layer's
    weighted kernel and its ``k^2`` multiple (both (2n, 2n), before the speed factor), with the
    tangential derivatives by trigonometric differentiation (module docstring; linear in the
    kernels, so a difference of two wavenumbers' operators takes one pair of derivatives)."""
    inner = -_trig_derivative(single_kernel, axis=1)  # S D = -(D S^T)^T, D being antisymmetric
    return _trig_derivative(inner, axis=0) / nd.speed[:, None] + k2_single_kernel * (
        (nd.normal @ nd.normal.T) * nd.speed[None, :]
    )


def _operators(nd: _Nodes, k: float, which) -> LayerOperators:
    """The layer operators named in ``which`` (the others None) at the real wavenumber ``k``
    (the kernels of :func:`_kernel_triangles` times the geometric factors)."""
    single_u, single_diagonal, dipole_u = _kernel_triangles(nd, k)
    single_kernel = _full(nd, single_u, single_diagonal)
    dipole_kernel = _full(nd, dipole_u, 0.0)
    diag_dipole = _dipole_diagonal(nd)
    sj = nd.speed[None, :]
    out = dict.fromkeys(("single", "double", "adjoint_double", "hypersingular"))
    if "single" in which:
        out["single"] = single_kernel * sj
    if "double" in which:
        out["double"] = dipole_kernel * (nd.normal_j * sj)
        np.fill_diagonal(out["double"], diag_dipole)
    if "adjoint_double" in which:
        out["adjoint_double"] = dipole_kernel * (-nd.normal_i * sj)
        np.fill_diagonal(out["adjoint_double"], diag_dipole)
    if "hypersingular" in which:
        out["hypersingular"] = _maue(nd, single_kernel, k**2 * single_kernel)
    return LayerOperators(k, **out)


def _transmission_matrix(nd: _Nodes, k0: float, k1: float, rho0: float, rho1: float) -> np.ndarray:
    """Mueller's (4n, 4n) matrix of the penetrable shape (module docstring), its blocks combined
    kernel by kernel before the geometric factors: ``-rho1 K0 + rho0 K1`` is one dipole kernel times
    ``nu_j . (x_i - x_j) |x_j'|``, ``T0 - T1`` one Maue operator of ``S0 - S1``."""
    s0, s0_diag, d0 = _kernel_triangles(nd, k0)
    s1, s1_diag, d1 = _kernel_triangles(nd, k1)
    n2 = nd.t.size
    sj = nd.speed[None, :]
    mean = 0.5 * (rho0 + rho1)
    diagonal = mean + (rho0 - rho1) * _dipole_diagonal(nd)  # both K's diagonals are the curvature term
    a = np.empty((2 * n2, 2 * n2), dtype=complex)
    a[:n2, :n2] = _full(nd, rho0 * d1 - rho1 * d0, 0.0) * (nd.normal_j * sj)  # mean - rho1 K0 + rho0 K1
    a[n2:, n2:] = _full(nd, rho0 * d0 - rho1 * d1, 0.0) * (-nd.normal_i * sj)  # mean + rho0 K0' - rho1 K1'
    for block in (a[:n2, :n2], a[n2:, n2:]):
        np.fill_diagonal(block, diagonal)
    s_diff = _full(nd, s0 - s1, s0_diag - s1_diag)
    a[:n2, n2:] = (rho0 * rho1) * s_diff * sj  # rho0 rho1 (S0 - S1)
    k2_diff = _full(nd, k0**2 * s0 - k1**2 * s1, k0**2 * s0_diag - k1**2 * s1_diag)
    a[n2:, :n2] = -_maue(nd, s_diff, k2_diff)  # -(T0 - T1)
    return a


@dataclass(frozen=True, eq=False)
class ShapeTMatrix:
    """The T-matrix of one shape about its reference point, unrotated.

    Attributes:
        t: (2N + 1, 2N + 1) complex, ``T_nm`` for orders ``n, m = -N..N`` (row: scattered order).
        order: N; nodes: the ``2n`` boundary nodes it converged at; error: the relative change
            from the previous node count (the convergence check; NaN for an explicit node count).
        curve, kind, k: the shape, its boundary condition and the background wavenumber (rad/m).
    """

    t: np.ndarray
    order: int
    nodes: int
    error: float
    curve: Curve
    kind: str
    k: float


def rotated(t: np.ndarray, angle: float) -> np.ndarray:
    """``T_nm e^{-i (n - m) angle}``: the T-matrix (2N + 1, 2N + 1) of the shape rotated by ``angle`` rad
    counterclockwise about its reference point (exact: in the rotated frame ``theta' = theta -
    angle``, so ``V_m(x) = e^{i m angle} V_m(x')`` goes in and ``H_n(k r) e^{i n theta'}`` comes out)."""
    n = (t.shape[0] - 1) // 2
    q = np.arange(-n, n + 1)
    return t * np.exp(-1j * (q[:, None] - q[None, :]) * angle)


def _solve_columns(curve: Curve, kind: str, k: float, order: int, n: int, interior) -> np.ndarray:
    """The T-matrix columns (2N + 1, 2N + 1) on ``2n`` nodes (the outgoing coefficients of each
    incident regular wave's densities)."""
    return _densities(curve, kind, k, order, n, interior)[0]


def _densities(curve: Curve, kind: str, k: float, order: int, n: int, interior):
    """``(T, densities, nodes)``: the T-matrix columns, the boundary densities (2n, 2N + 1) of each
    incident wave ``V_m`` (for penetrable shapes ``(phi, psi)``, each (2n, 2N + 1)) and the nodes."""
    nd = _nodes(curve, n)
    ords = np.arange(-order, order + 1)
    v, dv = regular_waves_and_normal(nd.x, nd.normal, k, order)  # (2n, 2N+1): V_m, dV_m/dnu
    # W_n = J_n e^{-i n theta} = (-1)^n V_{-n}: the regular factor of Graf's theorem
    sign = (-1.0) ** np.abs(ords)
    wv, wdv = (v[:, ::-1] * sign).T, (dv[:, ::-1] * sign).T  # (2N+1, 2n)
    ds = (np.pi / n) * nd.speed
    eye = np.eye(2 * n)
    if kind == "soft":
        op = _operators(nd, k, ("single", "double"))
        eta = k
        sigma = np.linalg.solve(0.5 * eye + op.double - 1j * eta * op.single, -v)
        return 0.25j * ((wdv - 1j * eta * wv) * ds) @ sigma, sigma, nd
    if kind == "rigid":
        op = _operators(nd, k, ("adjoint_double", "hypersingular"))
        eta = 1.0 / k
        sigma = np.linalg.solve(op.adjoint_double - 0.5 * eye + 1j * eta * op.hypersingular, -dv)
        return 0.25j * ((wv + 1j * eta * wdv) * ds) @ sigma, sigma, nd
    k1, rho0, rho1 = interior
    sol = np.linalg.solve(_transmission_matrix(nd, k, k1, rho0, rho1), np.concatenate([rho1 * v, dv]))
    phi, psi = sol[: 2 * n], sol[2 * n :]
    return 0.25j * ((wdv * ds) @ phi - rho0 * (wv * ds) @ psi), (phi, psi), nd


def _relative_change(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def shape_t_matrix(
    curve: Curve,
    kind: str,
    k: float,
    *,
    interior: tuple[float, float, float] | None = None,
    order: int | None = None,
    nodes: int | None = None,
    tol: float = DEFAULT_SHAPE_TOL,
    max_nodes: int = MAX_NODES,
) -> ShapeTMatrix:
    """The T-matrix of ``curve`` with boundary condition ``kind`` at the background wavenumber ``k``.

    Args:
        curve: the boundary, in the shape's own frame (m).
        kind: ``"soft"``, ``"rigid"`` or ``"penetrable"``.
        k: background wavenumber in rad/m.
        interior: ``(k1, rho0, rho1)`` for a penetrable shape: interior wavenumber (rad/m), background
            and interior densities (kg/m^3).
        order: the truncation N (default: the smallest past which every entry ``T_nm`` with ``|n|`` or
            ``|m|`` above it is below ``tol`` of the largest, searched upwards from the circle's size
            rule :func:`scatter.truncation.size_order` on the circumradius ``k * curve.reach``).
        nodes: ``2n`` boundary nodes (even; default: grown from ``max(32, 2 N + 8)`` by about 3/2 until
            two successive counts agree to ``tol`` relative to the largest entry (the larger one is
            returned: exponential convergence leaves it far more accurate), at most ``max_nodes``).
        tol: the tolerance of the automatic order and node count.
        max_nodes: the most nodes the automatic choice takes (default :data:`MAX_NODES`).

    Raises:
        ValueError: for an unknown kind, a penetrable shape without ``interior``, or a shape not
            resolved within ``max_nodes`` nodes (named, with the change reached), or whose entries
            have not decayed to ``tol`` by order :data:`MAX_SHAPE_ORDER`.
    """
    if interior is not None:
        interior = tuple(float(v) for v in interior)
    return _cached(curve, kind, float(k), interior, order, nodes, float(tol), int(max_nodes))


@lru_cache(maxsize=256)
def _cached(curve, kind, k, interior, order, nodes, tol, max_nodes) -> ShapeTMatrix:
    if kind not in ("soft", "rigid", "penetrable"):
        raise ValueError(f"unknown shape kind {kind!r}; valid kinds are ['penetrable', 'rigid', 'soft']")
    if kind == "penetrable" and interior is None:
        raise ValueError("a penetrable shape needs interior=(k1, rho0, rho1): its wavenumber (rad/m) and densities")
    if not (k > 0 and math.isfinite(k)):
        raise ValueError(f"the wavenumber k must be positive and finite (rad/m); got {k!r}")
    if order is not None:
        if nodes is not None:
            return _converged(curve, kind, k, int(order), nodes, tol, interior, max_nodes)
        # the entries do not depend on the truncation: one computed to a higher order serves
        key = (curve, kind, k, interior, tol, max_nodes)
        have = _HIGHEST.get(key)
        if have is None or have.order < int(order):
            have = _converged(curve, kind, k, int(order), nodes, tol, interior, max_nodes)
            if len(_HIGHEST) >= 256:
                _HIGHEST.pop(next(iter(_HIGHEST)))
            _HIGHEST[key] = have
        return _truncated(have, int(order))
    # the smallest order past which every entry with |n| or |m| above it is below tol of the largest
    trial = int(size_order(np.array([k * curve.reach]))[0])
    while True:
        full = _converged(curve, kind, k, trial + _ORDER_STEP, nodes, tol, interior, max_nodes)
        mag = np.abs(full.t)
        q = np.abs(np.arange(-full.order, full.order + 1))
        edge = np.maximum(q[:, None], q[None, :])
        tail = np.array([mag[edge > m].max() for m in range(full.order)])
        enough = np.flatnonzero(tail < tol * mag.max())
        if enough.size:
            return _truncated(full, int(enough[0]))
        if trial + _ORDER_STEP >= MAX_SHAPE_ORDER:
            raise ValueError(
                f"{curve!r} ({kind}): the T-matrix entries of order {full.order} are still {tail[-1] / mag.max():.2g} of "
                f"the largest (tol {tol:g}); k times the circumradius ({k * curve.reach:.3g}) is beyond what order "
                f"{MAX_SHAPE_ORDER} resolves: lower the frequency or the size, or pass order= explicitly"
            )
        trial += _ORDER_STEP


#: The highest-order T-matrix computed per (curve, kind, k, interior, tol, max_nodes). A request for a
#: lower order is served by its central block, computed on the node count the higher order took, so
#: the same request can differ at the tolerance's level (~1e-13 in practice) with the call history.
_HIGHEST: dict = {}


def _truncated(tm: ShapeTMatrix, order: int) -> ShapeTMatrix:
    """The central block of orders ``-order..order`` of ``tm`` (``order <= tm.order``)."""
    cut = tm.order - order
    t = tm.t[cut : tm.t.shape[0] - cut, cut : tm.t.shape[0] - cut]
    return ShapeTMatrix(t, order, tm.nodes, tm.error, tm.curve, tm.kind, tm.k)


#: Orders added per step of the automatic truncation, and its cap.
_ORDER_STEP = 10
MAX_SHAPE_ORDER = 80


def _converged(curve, kind, k, n_order, nodes, tol, interior, max_nodes) -> ShapeTMatrix:
    """The T-matrix at order ``n_order``, on ``nodes`` or on node counts grown by about 3/2 until two
    successive ones agree to ``tol``."""
    if nodes is not None:
        if nodes % 2 or nodes < 16:
            raise ValueError(f"nodes must be an even count of at least 16 boundary points; got {nodes}")
        t = _solve_columns(curve, kind, k, n_order, nodes // 2, interior)
        return ShapeTMatrix(t, n_order, nodes, math.nan, curve, kind, k)
    n = max(16, n_order + 4)  # 2N + 8 nodes: the incident waves up to order N resolved
    prev = _solve_columns(curve, kind, k, n_order, n, interior)
    err = math.inf
    history: list[tuple[int, float]] = []  # (n, the change from T(n) to the next count: ~ T(n)'s error)
    while True:
        n_next = _next_count(n, history, tol)
        if 2 * n_next > max_nodes:
            raise ValueError(
                f"{curve!r} ({kind}, k a = {k * curve.reach:.3g}) is not resolved by {2 * n} boundary nodes: the "
                f"T-matrix still changed by {err:.2g} relative (tol {tol:g}); the curve has features finer than "
                f"the node spacing (a narrow slit or a sharp end): widen them, or pass nodes= and tol= explicitly"
            )
        cur = _solve_columns(curve, kind, k, n_order, n_next, interior)
        err = _relative_change(cur, prev)
        if err < tol:
            return ShapeTMatrix(cur, n_order, 2 * n_next, err, curve, kind, k)
        history.append((n, err))
        prev, n = cur, n_next


def _next_count(n: int, history: list, tol: float) -> int:
    """The next half node count after ``n``: about 3/2 ``n`` until two changes give the exponential
    rate ``rho`` of the error (``e(n) ~ rho^n``); then the count predicted to bring the error to
    ``tol / 10`` (at least ``n + 4``, at most ``2 n``), so that the last two counts, which the check
    compares, are close to the needed one instead of 3/2 apart.

    The prediction only places the counts: a count is accepted on a measured change alone. Accepting
    one on its predicted error (the rate of the last changes carried on) was tried and withdrawn:
    the rates of the first counts are pre-asymptotic, and carried 2.5-3x further they fell short of
    the true error by up to 700x (a star of 8 lobes, soft, k R = 3: 1.6e-10 at order 12, against
    1e-10)."""
    grow = 2 * ((3 * n) // 4) + 2
    if len(history) < 2:
        return grow
    (na, ea), (nb, eb) = history[-2], history[-1]
    if not (0 < eb < ea):
        return grow
    log_rate = (math.log(eb) - math.log(ea)) / (nb - na)  # < 0
    target = nb + math.log(0.1 * tol / eb) / log_rate
    return int(min(max(math.ceil(target), n + 4), 2 * n))


def shape_t_matrices(shapes, medium: Medium, k: float, orders: np.ndarray) -> CylinderTMatrix:
    """The padded full T-matrices of a :class:`scatter.Shapes` layout at orders (M,): circles
    (:class:`scatter.curves.CircleCurve`) by the closed forms of :mod:`scatter.tmatrix`, any other
    curve by :func:`shape_t_matrix`, rotated by each shape's angle (exact). The
    balancing scale is ``|H_n(k R)|`` on the circumscribed radius ``R``; no radius derivatives
    (``dt_da`` is zero); the interior coefficients of circles only (a shape's interior field comes
    from its layer potentials, :mod:`scatter.layer_potential`)."""
    orders = np.asarray(orders, dtype=int)
    nmax = int(orders.max())
    width = 2 * nmax + 1
    m = len(shapes)
    blocks = np.zeros((m, width, width), dtype=complex)
    bounding = shapes.bounding()
    circles = t_matrix(bounding, medium, k, orders)  # the circumscribed circles: used where the shape is one
    for j, curve in enumerate(shapes.curves):
        nj = int(orders[j])
        sl = slice(nmax - nj, nmax + nj + 1)
        if shapes.circular[j]:
            blocks[j] = np.diag(circles.t[j])
            continue
        interior = shapes.interior(j, medium, k)
        tm = shape_t_matrix(curve, shapes.kind[j], k, interior=interior, order=nj)
        blocks[j, sl, sl] = rotated(tm.t, shapes.angles[j])
    circ = shapes.circular[:, None]
    return CylinderTMatrix(
        t=np.einsum("jnn->jn", blocks),
        dt_da=np.zeros((m, width), dtype=complex),
        interior=np.where(circ, circles.interior, 0.0),
        interior_k=np.where(shapes.circular, circles.interior_k, np.nan),
        hankel_scale=circles.hankel_scale,
        blocks=blocks,
    )
