"""Time-mean scattered energy over the fluid part of a rectangle, and its exact layout gradient, by
Green's identity on the region's boundary.

For Helmholtz solutions ``(Lap + k^2) u = 0 = (Lap + k^2) v`` in ``D`` (real ``k``), the function
``u_k = du/dk`` taken with the multipole coefficients fixed solves ``(Lap + k^2) u_k = -2 k u``, so
Green's second identity gives

    integral_D u conj(v) dA = -(1 / 2k) oint_dD [ conj(v) d_n u_k - u_k d_n conj(v) ] ds.

For the scattered field ``u = sum_{jn} b_{jn} h_n(x - c_j)`` (exactly a Helmholtz solution in the
fluid) this is exact up to the boundary quadrature of :mod:`scatter.region`, with
``d/dk [H_n(kr) e^{in theta}] = r H_n'(kr) e^{in theta}``, whose gradient is
``e_r [-(kr - n^2/(kr)) H_n] + e_theta [i n H_n']`` times ``e^{in theta}`` (Bessel's equation,
DLMF 10.2.1). Thousands of boundary nodes replace the ~10^5 area nodes of
:func:`scatter._area_rule.fluid_quadrature` (the area rule), to ~1e-10 relative accuracy.

The gradient of ``J = (1/2) integral_D |u|^2 dA`` with respect to centres and radii needs the
projections ``g_{jn} = (1/2) integral_D u conj(h_n(x - c_j)) dA`` (same identity, ``v = h_n``; they
feed the adjoint solve of :mod:`scatter.gradients`) and, because ``dD`` moves with the cylinders,
the moving-boundary terms of Reynolds' transport theorem on the arcs of ``dD``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._energy_kernels import _MAX_ORDER, boundary_fields, boundary_projections
from .bessel import hankel_orders
from .gradients import gradient_from_projections
from .region import BoundaryQuadrature, Rectangle, fluid_boundary
from .shapes import Shapes
from .solution import Solution

__all__ = ["region_energy"]


def _h01(points, centers, k):
    """``H_0, H_1`` of ``k |x_q - c_j|``, complex (M, Q, 2)."""
    return hankel_orders(k * np.linalg.norm(points[None] - centers[:, None], axis=-1), 1)


def region_energy(
    solution: Solution,
    region: Rectangle,
    gradient: bool = False,
    *,
    refine: float = 1.0,
    boundary: BoundaryQuadrature | None = None,
):
    """``J = (1/2) integral |P_sc|^2 dA`` over the fluid part of ``region`` (Pa^2 m^2), optionally
    with its exact derivative with respect to the layout.

    This is the steady-state time mean of ``E_sc`` (``region`` = Omega) or ``E_focus`` (``region`` =
    the focus quadrant) of docs/scenarios.md. The derivative includes the motion of the fluid region's
    boundary with the cylinders, so it is the derivative of the region integral itself.

    Args:
        solution: a T-matrix solution (:func:`scatter.solve`).
        region: the rectangle; the cylinders may lie inside, outside or across it; a shape
            (:class:`scatter.Shapes`) with its circumscribed circle wholly outside it or wholly
            inside it (then its part of the fluid's boundary is its own curve, :func:`_curve_parts`).
        gradient: also return ``dJ/dcenters`` (M, 2) and ``dJ/dradii`` (M,), in Pa^2 m (for shapes
            ``dJ/dangles`` (M,) in Pa^2 m^2 / rad in place of the radii; shapes inside the region
            by :func:`_gradient_with_curves`).
        refine: multiplies the boundary node counts (convergence checks; on a shape's own curve
            the quadrature's nodes, not those its densities were solved on).
        boundary: a precomputed :func:`scatter.region.fluid_boundary` of this layout (advanced).

    Returns:
        ``J``, or ``(J, d_centers, d_radii)``.

    Raises:
        ValueError: for a shape's circumscribed circle across the region's sides, or orders beyond
            what the compiled loops hold.
    """
    system = solution.system
    k, orders = system.k, system.orders
    nmax = system.nmax
    cyl = system.cylinders
    on_curves = np.zeros(0, int)
    if isinstance(cyl, Shapes):
        inside = _shapes_inside(cyl, region)
        on_curves = np.flatnonzero(inside & ~cyl.circular)  # the rest: expansions exact on their circles
        cyl = cyl.bounding()
    if int(orders.max()) + 2 > _MAX_ORDER:
        raise ValueError(f"multipole orders up to {int(orders.max())} exceed the {_MAX_ORDER - 2} this energy supports")
    bq = boundary if boundary is not None else fluid_boundary(region, cyl, k, refine=refine)
    if on_curves.size:  # a shape's own expansion does not converge on its circumscribed circle
        keep = ~np.isin(bq.owner, on_curves)
        bq = BoundaryQuadrature(bq.points[keep], bq.normals[keep], bq.weights[keep], bq.owner[keep])
    h01 = _h01(bq.points, cyl.centers, k)
    u, du, uk, duk = boundary_fields(bq.points, bq.normals, cyl.centers, h01, system.scattered, orders, k)
    w = bq.weights
    scale = -1.0 / (2.0 * k)
    total = np.sum(w * (u.conj() * duk - uk * du.conj()))
    parts = {int(j): _curve_parts(solution, int(j), refine) for j in on_curves}
    curves = {j: _totals(c) for j, c in parts.items()}
    for wj, (uj, duj, ukj, dukj) in curves.values():
        total += np.sum(wj * (uj.conj() * dukj - ukj * duj.conj()))
    value = float(np.real(0.5 * scale * total))
    if not gradient:
        return value
    s = 0.5 * scale
    g_ext = boundary_projections(
        bq.points, bq.normals, cyl.centers, h01, orders + 1, nmax + 1, k, s * w * duk, s * w * uk
    )
    if not parts:
        d_centers, d_radii = gradient_from_projections(system, g_ext)  # d_radii: d_angles for shapes
    else:
        d_centers, d_radii = _gradient_with_curves(system, bq, (u, du, uk, duk), g_ext, parts, curves, s)
    # moving boundary: -(1/2) oint_{arc_j} |u|^2 (e_r, 1) ds, e_r = -normal on the arcs
    density = 0.5 * w * np.abs(u) ** 2
    for j in range(len(cyl)):
        on = bq.owner == j
        d_centers[j] += density[on] @ bq.normals[on]
        if not isinstance(system.cylinders, Shapes):  # a circle's angle moves no boundary
            d_radii[j] -= density[on].sum()
    return value, d_centers, d_radii


def _totals(c):
    """``(weights, (u, d_n u, u_k, d_n u_k))`` of the scattered field on a shape's boundary, the
    normal ``n`` out of the fluid, from its :class:`_CurveParts`: its own field's maps applied to
    its exciting coefficients, plus the other scatterers'."""
    own = {name: c.maps[name] @ c.e_s for name in ("u", "dnu", "uk", "dnuk")}
    fo = c.others
    return c.weights, (own["u"] + fo[0], -own["dnu"] + fo[1], own["uk"] + fo[2], -own["dnuk"] + fo[3])


def _basis_projections(points, normals, weights, fields, center, k, order, nmax, s):
    """``g_n = dJ / d conj(b_n)`` (2 nmax + 1,) of ``J = Re s sum_q w_q (conj(u) d_n u_k - u_k
    conj(d_n u))`` on these nodes for the outgoing waves ``h_n(x - center)``, ``|n| <= order``: the
    exact derivative of both slots (the one-slot projections of :func:`boundary_projections` equal
    it only summed over a closed boundary of a region where both fields solve Helmholtz)."""
    u, du, uk, duk = fields
    g = np.zeros(2 * nmax + 1, complex)
    h01 = _h01(points, center[None], k)
    unit = np.zeros((1, 2 * nmax + 1), complex)
    for n in range(-order, order + 1):
        unit[:] = 0.0
        unit[0, nmax + n] = 1.0
        h, dh, hk, dhk = boundary_fields(points, normals, center[None], h01, unit, np.array([order]), k)
        rho = s * np.sum(weights * (duk.conj() * h + u.conj() * dhk - du.conj() * hk - uk.conj() * dh))
        g[nmax + n] = 0.5 * np.conj(rho)
    return g


def _translation_adjoint(centers, k, nmax, g, rows) -> np.ndarray:
    """``S^H g`` (M, 2 nmax + 1) for ``g`` nonzero on ``rows`` only: ``(S_jl)_{nm} = h_{m-n}(c_j - c_l)``
    (the Foldy-Lax translation, :mod:`scatter.multiple`)."""
    from .bessel import outgoing_waves

    out = np.zeros_like(g)
    n = np.arange(-nmax, nmax + 1)
    index = (n[None, :] - n[:, None]) + 2 * nmax  # [n, m] -> q = m - n
    for j in rows:
        others = np.flatnonzero(np.arange(len(centers)) != j)
        h = outgoing_waves(centers[j] - centers[others], k, 2 * nmax)  # (others, 4 nmax + 1), q = -2 nmax..
        out[others] += np.einsum("lnm,n->lm", h[:, index].conj(), g[j])  # sum_n conj(S_jl)_{nm} g_jn
    return out


def _gradient_with_curves(system, bq, fields, g_ext, parts, curves, s):
    """``(d_centers, d_angles)`` of a region energy whose region holds shapes (``parts``: their
    :class:`_CurveParts`, ``curves`` their totals), by the adjoint of the Foldy-Lax system with the
    shapes' own fields on their curves as functions of their exciting coefficients ``e_j``.

    With ``J = J(b, e, c, alpha)`` (the rectangle's sides and arcs reading every ``b``, each inner
    shape's curve its own ``e_j`` and the others' ``b``), ``e = a + S b`` and ``b = T e``:
    ``dJ = 2 Re[lam^H (dT e + T (da + dS b))] + 2 Re[g_e^H (da + dS b)] + explicit``, with
    ``(I - T S)^H lam = g_b + S^H g_e``. ``g_b`` is the one-slot projection of Green's identity over
    the whole fluid boundary for every scatterer but the inner shapes, whose waves do not reach
    their own curves: theirs are exact (:func:`_basis_projections`) over the rest of the boundary.
    The explicit part at fixed ``b, e``: for a centre, the translated field's Green's identity over
    the whole boundary (on its own curve ``v = -grad u_own``) and Reynolds' term; for an angle, the
    turned exciting coefficients ``d e_s / d alpha = i m e_s``, the field turning with its frame
    (``v = -(J x) . grad u_own``) and Reynolds' term, less what the turned field's ``b_j`` would add
    elsewhere beyond the exact projections."""
    from .bessel import gradient_coefficients
    from .curves import _rotation
    from .gradients import _parameter_gradients

    k, nmax = float(system.k), system.nmax
    shapes = system.cylinders
    centers, orders = shapes.centers, system.orders
    width = 2 * nmax + 1
    # one-slot projections over the curves, for the scatterers other than each curve's shape
    g_short = g_ext.copy()
    for j, c in parts.items():
        wj, (_, _, ukj, dukj) = curves[j]
        others = np.flatnonzero(np.arange(len(shapes)) != j)
        g_short[others] += boundary_projections(
            c.points,
            c.normals,
            centers[others],
            _h01(c.points, centers[others], k),
            orders[others] + 1,
            nmax + 1,
            k,
            s * wj * dukj,
            s * wj * ukj,
        )
    # exact projections of the inner shapes' waves over the boundary their expansions reach
    g_b = g_short[:, 1:-1].copy()
    for j in parts:
        g = _basis_projections(bq.points, bq.normals, bq.weights, fields, centers[j], k, int(orders[j]), nmax, s)
        for jj, c in parts.items():
            if jj != j:
                g += _basis_projections(c.points, c.normals, *curves[jj], centers[j], k, int(orders[j]), nmax, s)
        g_b[j] = g
    # the curves' own fields: dJ / d conj(e_j), in the lab frame (e_s = e^{i m alpha} e)
    g_e, g_own = np.zeros((len(shapes), width), complex), {}
    for j, c in parts.items():
        wj, (uj, duj, ukj, dukj) = curves[j]
        mp = c.maps
        rho = s * (
            (wj * dukj.conj()) @ mp["u"]
            - (wj * uj.conj()) @ mp["dnuk"]
            - (wj * duj.conj()) @ mp["uk"]
            + (wj * ukj.conj()) @ mp["dnu"]
        )
        g_s = 0.5 * np.conj(rho)
        alpha = float(shapes.angles[j])
        g_e[j, c.low : c.low + len(c.m)] = np.exp(-1j * c.m * alpha) * g_s
        g_own[j] = g_s
    rows = list(parts)
    lam = system.adjoint(np.where(system.active, g_b + _translation_adjoint(centers, k, nmax, g_e, rows), 0.0))
    d_centers, d_angles = _parameter_gradients(system, lam, extra_mu=g_e.conj())
    gx, gy = gradient_coefficients(system.scattered, k)
    d_centers[:, 0] -= 2.0 * np.real(np.sum(gx * g_short.conj(), axis=1))
    d_centers[:, 1] -= 2.0 * np.real(np.sum(gy * g_short.conj(), axis=1))
    for j, c in parts.items():
        wj, (uj, duj, ukj, dukj) = curves[j]
        mp, e_s = c.maps, c.e_s
        us, un, dnn, dsn, u0 = (mp[name] @ e_s for name in ("ds", "dnu", "dnn", "dsn", "u"))
        grad_s = c.tau * us[:, None] + c.nu * un[:, None]  # the own field's gradient, shape frame
        h_nu = c.tau * dsn[:, None] + c.nu * dnn[:, None]  # its Hessian times nu
        n_s = -c.nu  # out of the fluid

        def green(v, dv):  # Re of Green's identity on the curve for a perturbation v, d_n v
            return float(np.real(-(0.5 / k) * np.sum(wj * (v.conj() * dukj - ukj * dv.conj()))))

        rot = _rotation(float(shapes.angles[j]))
        grad_lab, h_nu_lab = grad_s @ rot.T, h_nu @ rot.T
        density = 0.5 * wj * np.abs(uj) ** 2
        for axis in range(2):  # v = -d_axis u_own, d_n v = (H nu)_axis
            d_centers[j, axis] += green(-grad_lab[:, axis], h_nu_lab[:, axis]) + density @ c.normals[:, axis]
        jx = np.stack([-c.x[:, 1], c.x[:, 0]], -1)  # J x, the turning velocity per radian (shape frame)
        tt = -(k**2) * u0 - dnn  # tau . H tau (the trace of H is -k^2 u)
        h_jx = (
            c.tau * (np.einsum("qd,qd->q", c.tau, jx) * tt + np.einsum("qd,qd->q", c.nu, jx) * dsn)[:, None]
            + c.nu * (np.einsum("qd,qd->q", c.tau, jx) * dsn + np.einsum("qd,qd->q", c.nu, jx) * dnn)[:, None]
        )
        v = -np.einsum("qd,qd->q", jx, grad_s)
        jt_grad = np.stack([grad_s[:, 1], -grad_s[:, 0]], -1)  # J^T grad
        dv = -(np.einsum("qd,qd->q", n_s, jt_grad) + np.einsum("qd,qd->q", n_s, h_jx))
        turned = 2.0 * np.real(np.vdot(g_own[j], 1j * c.m * e_s))
        db_co = -1j * np.arange(-nmax, nmax + 1) * system.scattered[j]
        correction = 2.0 * np.real(np.vdot(g_short[j, 1:-1] - g_b[j], db_co))
        d_angles[j] += turned + green(v, dv) + density @ np.einsum("qd,qd->q", jx, n_s) + correction
    return d_centers, d_angles


def _shapes_inside(shapes, region: Rectangle) -> np.ndarray:
    """(M,) bool: the shapes whose circumscribed circle lies wholly inside ``region``; the others
    must lie wholly outside it (refused otherwise: the sides of the region would pass where a
    shape's expansion does not converge)."""
    c, r = shapes.centers, shapes.radii
    gap = np.hypot(
        np.maximum(0.0, np.maximum(region.x_min - c[:, 0], c[:, 0] - region.x_max)),
        np.maximum(0.0, np.maximum(region.y_min - c[:, 1], c[:, 1] - region.y_max)),
    )
    margin = np.minimum.reduce(
        [c[:, 0] - region.x_min, region.x_max - c[:, 0], c[:, 1] - region.y_min, region.y_max - c[:, 1]]
    )
    inside = margin > r
    bad = np.flatnonzero(~inside & (gap <= r))
    if bad.size:
        j = int(bad[0])
        raise ValueError(
            f"region energies of shapes need each shape's circumscribed circle wholly outside or wholly inside the "
            f"region; shape {j} ({shapes.curves[j]!r} at {shapes.centers[j].tolist()} m, circumradius "
            f"{shapes.radii[j]:.4g} m) crosses the sides of {region}. Resize the region or move the shape, or "
            "measure the energy with the FDTD"
        )
    return inside


#: Trapezoidal nodes on a shape's boundary per node of its T-matrix solve: the integrand is a
#: product of two fields each resolved by the solve's nodes, so twice as many integrate it exactly
#: as far as those resolve it; 4 leaves a margin (the energy changes by < 1e-12 from 4 to 8).
_CURVE_UPSAMPLE = 4


@dataclass(frozen=True, eq=False)
class _CurveParts:
    """Shape ``j``'s boundary for Green's identity: quadrature, geometry, and its own field as linear
    maps of its exciting coefficients in its frame ``e_s`` (``e_s,m = e_m e^{i m alpha}``).

    Attributes:
        weights (Q,); points, normals (Q, 2) placed, the normals out of the fluid; x, tau, nu (Q, 2)
        in the shape's frame (about its reference point; ``nu`` out of the shape); maps: ``u``,
        ``dnu`` (along ``nu``), ``uk``, ``dnuk``, ``ds`` (along ``tau``), ``dnn`` (``nu . H nu``),
        ``dsn`` (``tau . H nu``), each (Q, W); e_s (W,); m (W,) the orders; low: the padded index of
        order ``-order``; others (4, Q): the other scatterers' ``u, d_n u, u_k, d_n u_k``.
    """

    weights: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    nu: np.ndarray
    maps: dict
    e_s: np.ndarray
    m: np.ndarray
    low: int
    others: np.ndarray


def _curve_parts(solution, j: int, refine: float) -> _CurveParts:
    """The :class:`_CurveParts` of shape ``j``, whose :func:`_totals` are the scattered field's ``u,
    d_n u, u_k, d_n u_k`` on its boundary for Green's identity of the module docstring.

    Shape j's own field there comes from its boundary densities by the jump relations (soft: ``u =
    (K + 1/2) sigma - i eta S sigma``, ``d_nu u = T sigma - i eta (K' - 1/2) sigma``; rigid: ``u = S
    sigma + i eta (K + 1/2) sigma``, ``d_nu u = (K' - 1/2) sigma + i eta T sigma``; penetrable: the
    total field's ``phi`` and ``rho0 psi`` less the exciting field; Colton & Kress 2019, Theorems 3.1
    and 3.2), interpolated trigonometrically onto :data:`_CURVE_UPSAMPLE` times the nodes. Its
    ``u_k`` is ``(x - c_j) . grad u / k``: for any Helmholtz solution ``(Lap + k^2)(x . grad u) = -2
    k^2 u``, and it is the ``k``-derivative of the expansion at fixed coefficients where that
    converges. The gradient's tangential part is the derivative along the curve; the normal
    derivative of ``u_k`` needs ``nu . H nu = -k^2 u - d_ss u - kappa d_nu u`` and ``tau . H nu =
    d_s(d_nu u) - kappa d_s u`` (``kappa`` the signed curvature, ``d nu / ds = kappa tau``). The
    other scatterers' fields come from their expansions (:func:`boundary_fields`)."""
    from .bessel import regular_waves_and_normal
    from .boundary_integral import _trig_derivative, layer_operators
    from .curves import _rotation
    from .layer_potential import _solved, _upsample

    system = solution.system
    shapes, k, nmax = system.cylinders, float(system.k), system.nmax
    curve, kind = shapes.curves[j], shapes.kind[j]
    nj = int(system.orders[j])
    alpha = float(shapes.angles[j])
    material = shapes.interior(j, solution.medium, k)
    interior = None if material is None else tuple(float(v) for v in material)
    order, n, dens = _solved(curve, kind, k, interior, nj)
    m = np.arange(-order, order + 1)
    e_s = system.exciting[j, nmax - order : nmax + order + 1] * np.exp(1j * m * alpha)  # in the shape's frame
    t = np.pi * np.arange(2 * n) / n
    x, dx, _ = curve.frame(t)
    nu = np.stack([dx[:, 1], -dx[:, 0]], -1) / np.linalg.norm(dx, axis=1)[:, None]
    if kind == "penetrable":  # the maps of the exciting coefficients (the columns of the densities)
        phi, psi = dens
        v, dv = regular_waves_and_normal(x, nu, k, order)
        u, dnu = phi - v, interior[1] * psi - dv
    else:
        sigma = dens
        op = layer_operators(curve, k, n)
        kk, kp, half = op.double @ sigma, op.adjoint_double @ sigma, 0.5 * sigma
        if kind == "soft":
            u = kk + half - 1j * k * (op.single @ sigma)
            dnu = op.hypersingular @ sigma - 1j * k * (kp - half)
        else:
            u = op.single @ sigma + (1j / k) * (kk + half)
            dnu = kp - half + (1j / k) * (op.hypersingular @ sigma)
    factor = max(1, int(round(_CURVE_UPSAMPLE * refine)))
    u, dnu = _upsample(u, factor), _upsample(dnu, factor)
    tf = np.pi * np.arange(2 * n * factor) / (n * factor)
    x, dx, ddx = curve.frame(tf)
    speed = np.linalg.norm(dx, axis=1)
    tau = dx / speed[:, None]
    nu = np.stack([tau[:, 1], -tau[:, 0]], -1)
    kappa = (dx[:, 0] * ddx[:, 1] - dx[:, 1] * ddx[:, 0]) / speed**3

    def along(f):  # d/ds of the trigonometric interpolant
        return _trig_derivative(f, axis=0) / speed[:, None]

    du_s = along(u)
    du_ss = along(du_s)
    d_nn = -(k**2) * u - du_ss - kappa[:, None] * dnu
    d_sn = along(dnu) - kappa[:, None] * du_s
    pn, pt = np.einsum("qd,qd->q", x, nu)[:, None], np.einsum("qd,qd->q", x, tau)[:, None]
    uk = (pn * dnu + pt * du_s) / k
    dnuk = (dnu + pn * d_nn + pt * d_sn) / k
    rot = _rotation(alpha)
    points, normals = shapes.centers[j] + x @ rot.T, -(nu @ rot.T)  # out of the fluid
    others = np.arange(len(shapes)) != j
    centers = shapes.centers[others]
    fo = boundary_fields(
        points, normals, centers, _h01(points, centers, k), system.scattered[others], system.orders[others], k
    )
    return _CurveParts(
        weights=(np.pi / (n * factor)) * speed,
        points=points,
        normals=normals,
        x=x,
        tau=tau,
        nu=nu,
        maps=dict(u=u, dnu=dnu, uk=uk, dnuk=dnuk, ds=du_s, dnn=d_nn, dsn=d_sn),
        e_s=e_s,
        m=m,
        low=nmax - order,
        others=np.array(fo),
    )
