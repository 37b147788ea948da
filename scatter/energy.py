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
            inside it (then its part of the fluid's boundary is its own curve, :func:`_curve_fields`).
        gradient: also return ``dJ/dcenters`` (M, 2) and ``dJ/dradii`` (M,), in Pa^2 m (for shapes
            ``dJ/dangles`` (M,) in Pa^2 m^2 / rad in place of the radii; shapes outside the region
            only).
        refine: multiplies the boundary node counts (convergence checks; on a shape's own curve
            the quadrature's nodes, not those its densities were solved on).
        boundary: a precomputed :func:`scatter.region.fluid_boundary` of this layout (advanced).

    Returns:
        ``J``, or ``(J, d_centers, d_radii)``.

    Raises:
        ValueError: for a shape's circumscribed circle across the region's sides, the gradient with a
            shape inside the region, or orders beyond what the compiled loops hold.
    """
    system = solution.system
    k, orders = system.k, system.orders
    nmax = system.nmax
    cyl = system.cylinders
    on_curves = np.zeros(0, int)
    if isinstance(cyl, Shapes):
        inside = _shapes_inside(cyl, region)
        if inside.any() and gradient:
            j = int(np.flatnonzero(inside)[0])
            raise ValueError(
                f"the gradient of a region energy is available for shapes outside the region only; shape {j} "
                f"({cyl.curves[j]!r} at {cyl.centers[j].tolist()} m) lies in {region}. Ask for the value alone "
                "(gradient=False), or keep the shapes' circumscribed circles out of the region"
            )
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
    for j in on_curves:
        wj, (uj, duj, ukj, dukj) = _curve_fields(solution, int(j), refine)
        total += np.sum(wj * (uj.conj() * dukj - ukj * duj.conj()))
    value = float(np.real(0.5 * scale * total))
    if not gradient:
        return value
    g_ext = boundary_projections(
        bq.points, bq.normals, cyl.centers, h01, orders + 1, nmax + 1, k, 0.5 * scale * w * duk, 0.5 * scale * w * uk
    )
    d_centers, d_radii = gradient_from_projections(system, g_ext)  # d_radii: d_angles for shapes
    # moving boundary: -(1/2) oint_{arc_j} |u|^2 (e_r, 1) ds, e_r = -normal on the arcs
    density = 0.5 * w * np.abs(u) ** 2
    for j in range(len(cyl)):
        on = bq.owner == j
        d_centers[j] += density[on] @ bq.normals[on]
        d_radii[j] -= density[on].sum()
    return value, d_centers, d_radii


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


def _curve_fields(solution, j: int, refine: float):
    """``(weights, (u, d_n u, u_k, d_n u_k))`` of the scattered field on shape ``j``'s boundary, the
    normal ``n`` out of the fluid (into the shape), for Green's identity of the module docstring.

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
    e = system.exciting[j, nmax - order : nmax + order + 1] * np.exp(1j * m * alpha)  # in the shape's frame
    t = np.pi * np.arange(2 * n) / n
    x, dx, _ = curve.frame(t)
    nu = np.stack([dx[:, 1], -dx[:, 0]], -1) / np.linalg.norm(dx, axis=1)[:, None]
    if kind == "penetrable":
        phi, psi = (d @ e for d in dens)
        v, dv = regular_waves_and_normal(x, nu, k, order)
        u, dnu = phi - v @ e, interior[1] * psi - dv @ e
    else:
        sigma = dens @ e
        op = layer_operators(curve, k, n)
        kk, kp, half = op.double @ sigma, op.adjoint_double @ sigma, 0.5 * sigma
        if kind == "soft":
            u = kk + half - 1j * k * (op.single @ sigma)
            dnu = op.hypersingular @ sigma - 1j * k * (kp - half)
        else:
            u = op.single @ sigma + (1j / k) * (kk + half)
            dnu = kp - half + (1j / k) * (op.hypersingular @ sigma)
    factor = max(1, int(round(_CURVE_UPSAMPLE * refine)))
    u, dnu = (_upsample(f[:, None], factor)[:, 0] for f in (u, dnu))
    tf = np.pi * np.arange(2 * n * factor) / (n * factor)
    x, dx, ddx = curve.frame(tf)
    speed = np.linalg.norm(dx, axis=1)
    tau = dx / speed[:, None]
    nu = np.stack([tau[:, 1], -tau[:, 0]], -1)
    kappa = (dx[:, 0] * ddx[:, 1] - dx[:, 1] * ddx[:, 0]) / speed**3

    def along(f):  # d/ds of the trigonometric interpolant
        return _trig_derivative(f, axis=0) / speed

    du_s = along(u)
    du_ss = along(du_s)
    d_nn = -(k**2) * u - du_ss - kappa * dnu
    d_sn = along(dnu) - kappa * du_s
    pn, pt = np.einsum("qd,qd->q", x, nu), np.einsum("qd,qd->q", x, tau)
    uk = (pn * dnu + pt * du_s) / k
    dnuk = (dnu + pn * d_nn + pt * d_sn) / k
    rot = _rotation(alpha)
    points, normals = shapes.centers[j] + x @ rot.T, -(nu @ rot.T)  # out of the fluid
    others = np.arange(len(shapes)) != j
    centers = shapes.centers[others]
    fo = boundary_fields(
        points, normals, centers, _h01(points, centers, k), system.scattered[others], system.orders[others], k
    )
    weights = (np.pi / (n * factor)) * speed
    return weights, (u + fo[0], -dnu + fo[1], uk + fo[2], -dnuk + fo[3])
