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
    """What depends on the node count ``2n`` only (cached per n): the parameters, Kress's weights
    ``R_{|i - j|}``, ``ln(4 sin^2((t_i - t_j)/2))`` (1 on the diagonal, where it is not used) and the
    upper-triangle indices."""

    t: np.ndarray
    log_weights: np.ndarray
    log_sin: np.ndarray
    upper: tuple


@lru_cache(maxsize=32)
def _grid(n: int) -> _Grid:
    t = np.pi * np.arange(2 * n) / n
    d = np.arange(2 * n)
    m = np.arange(1, n)
    r = -(2 * np.pi / n) * (np.cos(np.outer(d * np.pi / n, m)) / m).sum(axis=1) - (np.pi / n**2) * np.cos(d * np.pi)
    lag = d[:, None] - d[None, :]
    eye = lag == 0
    log_sin = np.log(np.where(eye, 1.0, 4 * np.sin(lag * (np.pi / n) / 2) ** 2))
    out = _Grid(t, r[np.abs(lag)], log_sin, np.triu_indices(2 * n, 1))
    for arr in (out.t, out.log_weights, out.log_sin):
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
    diff: np.ndarray  # x_i - x_j (2n, 2n, 2)
    distance: np.ndarray  # |x_i - x_j| on the upper triangle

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
    diff = x[:, None, :] - x[None, :, :]
    iu = grid.upper
    distance = np.hypot(diff[iu[0], iu[1], 0], diff[iu[0], iu[1], 1])
    return _Nodes(grid, x, dx, ddx, speed, normal, diff, distance)


def layer_operators(curve: Curve, k: float, n: int) -> LayerOperators:
    """S, K, K' and T of ``curve`` at wavenumber ``k`` (rad/m) on ``2n`` nodes (module docstring)."""
    return _operators(_nodes(curve, n), k, ("single", "double", "adjoint_double", "hypersingular"))


def _symmetric(values: np.ndarray, iu: tuple, size: int, diagonal: float) -> np.ndarray:
    out = np.empty((size, size))
    out[iu] = values
    out[iu[1], iu[0]] = values
    np.fill_diagonal(out, diagonal)
    return out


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


def _operators(nd: _Nodes, k: float, which) -> LayerOperators:
    """The layer operators named in ``which`` (the others None) at the real wavenumber ``k``.

    The kernels depend on ``|x_i - x_j|`` only through ``J0, Y0, J1, Y1`` (Cephes, real argument),
    evaluated once on the upper triangle of the symmetric distance matrix.
    """
    n2 = nd.t.size
    w = np.pi / (n2 // 2)
    diff, iu = nd.diff, nd.grid.upper
    kr_u = k * nd.distance
    eye = np.eye(n2, dtype=bool)
    rs = _symmetric(nd.distance, iu, n2, 1.0)
    j0 = _symmetric(special.j0(kr_u), iu, n2, 1.0)
    h0 = j0 + 1j * _symmetric(special.y0(kr_u), iu, n2, 0.0)
    # J1(kr)/r and H1(kr)/r, whose products with the O(r^2) dipole factors vanish on the diagonal
    j1r = _symmetric(special.j1(kr_u), iu, n2, 0.0) / rs
    h1r = j1r + 1j * _symmetric(special.y1(kr_u), iu, n2, 0.0) / rs
    logsin = nd.grid.log_sin
    logw = nd.grid.log_weights
    diag_log = 0.5j - _EULER / np.pi - np.log(k * nd.speed / 2) / np.pi  # the M2 limit per unit g

    # Both quadratures are linear in the smooth factor: each operator is one kernel matrix times it,
    # entry by entry (the kernel's diagonal the limit per unit factor), built once per wavenumber.
    m1 = -j0 / (2 * np.pi)
    m2 = 0.5j * h0 - m1 * logsin
    m2[eye] = diag_log
    single_kernel = 0.5 * (logw * m1 + w * m2)

    def single(g):
        """Kress's (i/2) H0 kernel times the smooth factor g (2n, 2n)."""
        return single_kernel * g

    curv = np.einsum("ij,ij->i", nd.normal * nd.speed[:, None], nd.ddx) / (2 * np.pi * nd.speed**2)
    l1 = -k * j1r / (2 * np.pi)
    l2 = 0.5j * k * h1r - l1 * logsin
    l2[eye] = 0.0
    dipole_kernel = 0.5 * (logw * l1 + w * l2)  # 0 on the diagonal (j1r is)
    diag_dipole = 0.5 * w * curv

    def dipole(h):
        """Kress's (ik/2) H1(kr)/r kernel times h (2n, 2n), h = O(|t - tau|^2) on the diagonal (its
        limit there: the curvature term)."""
        out = dipole_kernel * h
        out[eye] = diag_dipole
        return out

    sj = nd.speed[None, :]
    out = dict.fromkeys(("single", "double", "adjoint_double", "hypersingular"))
    if "single" in which:
        out["single"] = single(np.broadcast_to(sj, rs.shape))
    if "double" in which:
        out["double"] = dipole(np.einsum("jd,ijd->ij", nd.normal, diff) * sj)
    if "adjoint_double" in which:
        out["adjoint_double"] = dipole(-np.einsum("id,ijd->ij", nd.normal, diff) * sj)
    if "hypersingular" in which:
        s_plain = single(np.ones(rs.shape))
        s_nn = single((nd.normal @ nd.normal.T) * sj)
        inner = -_trig_derivative(s_plain, axis=1)  # S D = -(D S^T)^T, D being antisymmetric
        out["hypersingular"] = _trig_derivative(inner, axis=0) / nd.speed[:, None] + k**2 * s_nn
    return LayerOperators(k, **out)


@dataclass(frozen=True, eq=False)
class ShapeTMatrix:
    """The T-matrix of one shape about its reference point, unrotated.

    Attributes:
        t: (2N + 1, 2N + 1) complex, ``T_nm`` for orders ``n, m = -N..N`` (row: scattered order).
        order: N; nodes: the ``2n`` boundary nodes it converged at; error: the relative change
            from the previous node count (the convergence check).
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
    everything = ("single", "double", "adjoint_double", "hypersingular")
    op, op1 = _operators(nd, k, everything), _operators(nd, k1, everything)
    mean = 0.5 * (rho0 + rho1)
    a = np.block(
        [
            [mean * eye - rho1 * op.double + rho0 * op1.double, rho0 * rho1 * (op.single - op1.single)],
            [
                -(op.hypersingular - op1.hypersingular),
                mean * eye + rho0 * op.adjoint_double - rho1 * op1.adjoint_double,
            ],
        ]
    )
    sol = np.linalg.solve(a, np.concatenate([rho1 * v, dv]))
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
    compares, are close to the needed one instead of 3/2 apart."""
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
