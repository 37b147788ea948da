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
        region: the rectangle; the cylinders may lie inside, outside or across it; shapes
            (:class:`scatter.Shapes`) outside it, their circumscribed circles included (where their
            expansions converge).
        gradient: also return ``dJ/dcenters`` (M, 2) and ``dJ/dradii`` (M,), in Pa^2 m (for shapes
            ``dJ/dangles`` (M,) in Pa^2 m^2 / rad in place of the radii).
        refine: multiplies the boundary node counts (convergence checks).
        boundary: a precomputed :func:`scatter.region.fluid_boundary` of this layout (advanced).

    Returns:
        ``J``, or ``(J, d_centers, d_radii)``.
    """
    system = solution.system
    k, orders = system.k, system.orders
    nmax = system.nmax
    cyl = system.cylinders
    if isinstance(cyl, Shapes):  # shapes: outside the region, so no moving arcs
        _require_shapes_outside(cyl, region)
        cyl = cyl.bounding()
    bq = boundary if boundary is not None else fluid_boundary(region, cyl, k, refine=refine)
    if int(orders.max()) + 2 > _MAX_ORDER:
        raise ValueError(f"multipole orders up to {int(orders.max())} exceed the {_MAX_ORDER - 2} this energy supports")
    h01 = _h01(bq.points, cyl.centers, k)
    u, du, uk, duk = boundary_fields(bq.points, bq.normals, cyl.centers, h01, system.scattered, orders, k)
    w = bq.weights
    scale = -1.0 / (2.0 * k)
    value = float(np.real(0.5 * scale * np.sum(w * (u.conj() * duk - uk * du.conj()))))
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


def _require_shapes_outside(shapes, region: Rectangle) -> None:
    """Refuse shapes whose circumscribed circle reaches into ``region`` (their fields there, and on
    their boundaries, are not given by the expansions)."""
    c = shapes.centers
    gap = np.hypot(
        np.maximum(0.0, np.maximum(region.x_min - c[:, 0], c[:, 0] - region.x_max)),
        np.maximum(0.0, np.maximum(region.y_min - c[:, 1], c[:, 1] - region.y_max)),
    )
    bad = np.flatnonzero(gap <= shapes.radii)
    if bad.size:
        j = int(bad[0])
        raise ValueError(
            f"region energies of shapes need each shape's circumscribed circle outside the region; shape {j} "
            f"({shapes.curves[j]!r} at {shapes.centers[j].tolist()} m, circumradius {shapes.radii[j]:.4g} m) reaches "
            f"into {region}. Shrink the region or move the shape, or measure the energy with the FDTD"
        )
