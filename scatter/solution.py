"""The result of a frequency-domain solve: fields, velocities, far field and cross-section."""

from __future__ import annotations

import numpy as np

from ._checks import points_array
from .bessel import gradient_coefficients, hankel_orders, regular_waves
from .expansion import outgoing_field
from .farfield import far_field_factors, far_field_operator
from .shapes import Shapes
from .system import System

__all__ = ["Solution", "SERIES_TOL"]

#: A shape's own expansion is used at a point only where its last order carries at most this share
#: of its largest term there (else its layer potentials: :meth:`Solution._potential_zone`).
SERIES_TOL = 1e-12


class Solution:
    """Multiple-scattering solution of one layout under one incident field (T-matrix method).

    Fields are complex amplitudes ``P(x)`` of ``p(x, t) = Re[P(x) e^{-i w t}]`` in the units of the
    source amplitude (Pa for a unit-amplitude plane wave).

    Attributes:
        cylinders, source, medium, frequency: the problem solved.
        wavenumber: background ``k`` in rad/m.
        orders: (M,) truncation order of each cylinder.
        coefficients: (M, 2 nmax + 1) complex ``b_{jn}`` of ``u_sc = sum_{jn} b_{jn} H_n(k r_j) e^{i n theta_j}``,
            orders ``-nmax..nmax`` on the last axis, zero beyond each cylinder's own order.
        exciting_coefficients: (M, 2 nmax + 1) complex ``e_{jn}``, the field exciting cylinder ``j``
            (incident plus all other cylinders') as ``sum_n e_{jn} J_n(k r_j) e^{i n theta_j}``.
        timings: wall seconds spent in ``"assembly"`` and ``"solve"``.
    """

    def __init__(self, system: System):
        self._system = system
        self.cylinders = system.cylinders
        self.source = system.source
        self.medium = system.medium
        self.frequency = system.frequency
        self.wavenumber = system.k
        self.orders = system.orders.copy()
        self.coefficients = system.scattered.copy()
        self.exciting_coefficients = system.exciting.copy()
        self.timings = dict(system.timings)  # wall seconds of "assembly" and "solve" (LU + substitution)
        self.method = system.method  # the solver that ran (a builder of scatter.SOLVERS; "auto" ran one of the others)
        for arr in (self.orders, self.coefficients, self.exciting_coefficients):
            arr.setflags(write=False)

    @property
    def system(self) -> System:
        """The solved multiple-scattering system behind this solution (:class:`scatter.system.System`:
        its T-matrices, truncation and adjoint solve, by the dense LU or by GMRES): what the adjoint
        gradients and the energy integrals reuse without a new solve."""
        return self._system

    @property
    def iterations(self) -> dict | None:
        """GMRES iterations of the solve (``"solve"``) and of each adjoint solve so far
        (``"adjoint 1"``, ...) for ``method="iterative"``; None for the dense solver."""
        it = self._system.iterations
        return None if it is None else dict(it)

    @property
    def residual(self) -> float | None:
        """GMRES's final relative residual ``||rhs - A x|| / ||rhs||`` of the solve (iterative only)."""
        res = self._system.residuals
        return None if res is None else res["solve"]

    def __repr__(self) -> str:
        return (
            f"Solution(method={self.method!r}, M={len(self.cylinders)}, frequency={self.frequency} Hz, "
            f"orders={self.orders.tolist()})"
        )

    # -- fields ---------------------------------------------------------------------------------
    def scattered(self, points) -> np.ndarray:
        """Scattered pressure (P,) at points (P, 2) m in the fluid (on or outside every cylinder; for
        shapes, outside every shape, by the layer potentials within their circumscribed circles)."""
        pts = points_array(points)
        if self._is_shapes:
            return self._shape_values(pts, total=False)
        self.cylinders.require_outside(pts, "points where the scattered field is evaluated")
        return outgoing_field(pts, self.cylinders.centers, self.coefficients, self.wavenumber, orders=self.orders)

    def incident(self, points) -> np.ndarray:
        """Incident pressure (P,) at points (P, 2) m (anywhere but on a line source)."""
        return self.source.field(points_array(points), self.wavenumber)

    @property
    def _is_shapes(self) -> bool:
        return isinstance(self.cylinders, Shapes)

    def _shape_values(self, pts: np.ndarray, total: bool, gradient: bool = False) -> np.ndarray:
        """Scattered (or total) pressure (P,) of a layout of shapes at ``pts`` (or its gradient (P, 2)):
        each shape's outgoing expansion where it has converged, its layer potential
        (:mod:`scatter.layer_potential`) within its circumscribed circle and wherever the expansion's
        last order still carries more than :data:`SERIES_TOL` of it (:meth:`_potential_zone`);
        inside a shape, 0 for a rigid or soft one and its interior field for a penetrable one
        (total only)."""
        shapes, k = self.cylinders, self.wavenumber
        c = shapes.centers
        d = np.linalg.norm(pts[:, None, :] - c[None, :, :], axis=-1)
        inside = shapes.containing(pts)
        for j in np.flatnonzero(shapes.circular):  # a circle's own expansion holds outside it: exact test
            inside[inside == j] = -1
            inside[d[:, j] < shapes.radii[j] * (1.0 - 1e-12)] = j
        if not total and (inside >= 0).any():
            i = int(np.flatnonzero(inside >= 0)[0])
            raise ValueError(
                f"the scattered field is defined in the fluid only; point {i} at {pts[i].tolist()} m lies inside "
                f"shape {inside[i]} ({shapes.curves[inside[i]]!r})"
            )
        fluid = inside < 0
        out = np.zeros((len(pts), 2) if gradient else len(pts), dtype=complex)
        q = pts[fluid]
        zone = self._potential_zone(q, d[fluid])
        with np.errstate(all="ignore"):  # the expansions inside a zone are replaced below
            parts = self._expansions(q, self.coefficients, gradient, per_shape=True)  # (Q, M[, 2])
        for j in np.flatnonzero(zone.any(axis=0)):
            sel = zone[:, j]
            parts[sel, j] = self._shape_potential(j, q[sel], interior=False, gradient=gradient)
        out[fluid] = parts.sum(axis=1)  # (NaN, with a warning, within a hair of a boundary: layer_potential)
        if total:
            if fluid.any():
                incident = self.source.gradient if gradient else self.source.field
                out[fluid] += incident(q, k)
            for j in np.unique(inside[inside >= 0]):
                if shapes.kind[j] == "penetrable":
                    sel = inside == j
                    out[sel] = self._shape_potential(j, pts[sel], interior=True, gradient=gradient)
        return out

    def _potential_zone(self, pts: np.ndarray, d: np.ndarray) -> np.ndarray:
        """(P, M) bool: where shape j's own field is taken from its layer potentials, not its
        expansion: within its circumscribed circle, and beyond it (up to 3 circumradii) where the
        expansion's last order ``|b_{j,+-N}| |H_N(k r)|`` exceeds :data:`SERIES_TOL` of its largest
        term (the expansion converges slowly just outside the circle when the shape's field has
        singularities near it: an elongated shape's foci, a non-convex one's). Never for circles."""
        shapes, k, nmax = self.cylinders, self.wavenumber, self._system.nmax
        zone = np.zeros(d.shape, dtype=bool)
        for j in np.flatnonzero(~shapes.circular):
            near = d[:, j] < 3.0 * shapes.radii[j]
            if not near.any():
                continue
            inner = d[near, j] < shapes.radii[j] * (1.0 + 1e-12)
            nj = int(self.orders[j])
            b = np.abs(self.coefficients[j, nmax - nj : nmax + nj + 1])
            amp = np.maximum(b[nj:], b[nj::-1])  # |b_{+-n}|, n = 0..N
            with np.errstate(over="ignore", invalid="ignore"):
                h = np.abs(hankel_orders(k * np.maximum(d[near, j], 1e-300), nj))  # (Q, N + 1)
                terms = amp[None, :] * h
                last = terms[:, -1] / np.nanmax(np.where(np.isfinite(terms), terms, np.nan), axis=1)
            zone[np.flatnonzero(near), j] = inner | ~(last <= SERIES_TOL)
        return zone

    def _expansions(self, pts: np.ndarray, coefficients: np.ndarray, gradient: bool, per_shape: bool = False):
        """``sum_jn c_jn h_n(x - c_j)`` (P,), or its gradient (P, 2); ``per_shape``: each scatterer's
        term apart, (P, M) or (P, M, 2)."""
        c, k = self.cylinders.centers, self.wavenumber
        if not gradient:
            return outgoing_field(pts, c, coefficients, k, per_cylinder=per_shape, orders=self.orders)
        gx, gy = gradient_coefficients(coefficients, k)
        return np.stack(
            [outgoing_field(pts, c, g, k, per_cylinder=per_shape, orders=self.orders + 1) for g in (gx, gy)],
            axis=-1,
        )

    def _shape_potential(self, j: int, pts: np.ndarray, interior: bool, gradient: bool = False) -> np.ndarray:
        """Shape j's own scattered (or interior) field at ``pts`` (or its gradient) from its layer potentials."""
        from .curves import _rotation
        from .layer_potential import potential

        shapes, k, nmax = self.cylinders, self.wavenumber, self._system.nmax
        nj = int(self.orders[j])
        alpha = float(shapes.angles[j])
        if shapes.circular[j]:  # the closed-form interior expansion (a circle's T-matrix is analytic)
            return self._interior(j, pts, gradient=gradient)
        material = shapes.interior(j, self.medium, k)
        rot = _rotation(alpha)
        local = (pts - shapes.centers[j]) @ rot  # x' = R(-alpha)(x - c)
        m = np.arange(-nj, nj + 1)
        e = self.exciting_coefficients[j, nmax - nj : nmax + nj + 1] * np.exp(1j * m * alpha)
        out = potential(shapes.curves[j], shapes.kind[j], k, material, nj, local, e, inside=interior, gradient=gradient)
        return out @ rot.T if gradient else out  # a local gradient back to the global frame

    def total(self, points) -> np.ndarray:
        """Total pressure (P,): incident plus scattered in the fluid, the interior field inside a
        penetrable cylinder, and 0 inside rigid and soft ones (no acoustic field there); the same
        for :class:`scatter.Shapes`, by their layer potentials within their circumscribed circles."""
        pts = points_array(points)
        if self._is_shapes:
            return self._shape_values(pts, total=True)
        inside = self.cylinders.containing(pts)
        out = np.zeros(len(pts), dtype=complex)
        fluid = inside < 0
        if fluid.any():
            q = pts[fluid]
            out[fluid] = self.source.field(q, self.wavenumber) + outgoing_field(
                q, self.cylinders.centers, self.coefficients, self.wavenumber, orders=self.orders
            )
        for j in np.unique(inside[inside >= 0]):
            if self.cylinders.kind[j] == "penetrable":
                sel = inside == j
                out[sel] = self._interior(j, pts[sel], gradient=False)
        return out

    def pressure_gradient(self, points, field: str = "total") -> np.ndarray:
        """``grad P`` (P, 2) in Pa/m of the ``"total"``, ``"scattered"`` or ``"incident"`` field.

        Inside a penetrable cylinder the total field's gradient is the interior one; the scattered
        and incident gradients are defined in the fluid only (the incident one everywhere).
        """
        valid = ("total", "scattered", "incident")
        if field not in valid:
            raise ValueError(f"unknown field {field!r}; valid fields are {list(valid)}")
        pts = points_array(points)
        if field == "incident":
            return self.source.gradient(pts, self.wavenumber)
        if self._is_shapes:
            return self._shape_values(pts, total=field == "total", gradient=True)
        inside = self.cylinders.containing(pts)
        if field == "scattered":
            self.cylinders.require_outside(pts, "points where the scattered field is evaluated")
        out = np.zeros((len(pts), 2), dtype=complex)
        fluid = inside < 0
        if fluid.any():
            q = pts[fluid]
            gx, gy = gradient_coefficients(self.coefficients, self.wavenumber)
            c = self.cylinders.centers
            out[fluid, 0] = outgoing_field(q, c, gx, self.wavenumber, orders=self.orders + 1)
            out[fluid, 1] = outgoing_field(q, c, gy, self.wavenumber, orders=self.orders + 1)
            if field == "total":
                out[fluid] += self.source.gradient(q, self.wavenumber)
        for j in np.unique(inside[inside >= 0]):
            if self.cylinders.kind[j] == "penetrable":
                sel = inside == j
                out[sel] = self._interior(j, pts[sel], gradient=True)
        return out

    def velocity(self, points) -> np.ndarray:
        """Total particle velocity ``v = grad P / (i w rho)`` (P, 2) in m/s (Euler's equation),
        with the interior density inside penetrable cylinders."""
        pts = points_array(points)
        rho = np.full(len(pts), self.medium.density)
        inside = self.cylinders.containing(pts)
        interior_rho = self.cylinders.density[inside[inside >= 0]]
        rho[inside >= 0] = np.where(np.isnan(interior_rho), self.medium.density, interior_rho)
        omega = 2.0 * np.pi * self.frequency
        return self.pressure_gradient(pts) / (1j * omega * rho)[:, None]

    def interior(self, index: int, points) -> np.ndarray:
        """Pressure (P,) of penetrable cylinder ``index``'s interior expansion at points (P, 2) m
        (valid for ``|x - c_j| <= a_j``, the surface included: for checking boundary conditions)."""
        return self._interior(index, self._interior_points(index, points), gradient=False)

    def interior_gradient(self, index: int, points) -> np.ndarray:
        """``grad P`` (P, 2) of the interior expansion of penetrable cylinder ``index`` (as :meth:`interior`)."""
        return self._interior(index, self._interior_points(index, points), gradient=True)

    def _interior_points(self, index: int, points) -> np.ndarray:
        if self._is_shapes:
            raise ValueError(
                "interior expansions belong to circular cylinders; a shape's interior field is Solution.total at points "
                "inside it (its layer potentials)"
            )
        if self.cylinders.kind[index] != "penetrable":
            raise ValueError(
                f"cylinder {index} is {self.cylinders.kind[index]}: only penetrable cylinders have an interior field"
            )
        pts = points_array(points)
        r = np.linalg.norm(pts - self.cylinders.centers[index], axis=1)
        if (r > self.cylinders.radii[index] * (1 + 1e-12)).any():
            raise ValueError(
                f"the interior expansion of cylinder {index} is valid only within its radius "
                f"{self.cylinders.radii[index]} m"
            )
        return pts

    def _interior(self, j: int, pts: np.ndarray, gradient: bool) -> np.ndarray:
        tm = self._system.tm
        k1 = tm.interior_k[j]
        coeff = tm.interior[j] * self.exciting_coefficients[j]
        rel = pts - self.cylinders.centers[j]
        if not gradient:
            return regular_waves(rel, k1, self._system.nmax) @ coeff
        gx, gy = gradient_coefficients(coeff, k1)
        waves = regular_waves(rel, k1, self._system.nmax + 1)
        return np.stack([waves @ gx, waves @ gy], axis=-1)

    # -- far field ------------------------------------------------------------------------------
    def far_field(self, angles) -> np.ndarray:
        """Far-field pattern ``f(theta)`` (Q,) at angles (Q,) rad, with
        ``u_sc ~ sqrt(2/(pi k r)) e^{i(kr - pi/4)} f(theta)`` about the centroid of the centres."""
        ang = np.atleast_1d(np.asarray(angles, dtype=float))
        _, e, _ = far_field_operator(self.cylinders.centers, self.wavenumber, self._system.nmax, ang)
        return np.einsum("tjn,jn->t", e, self.coefficients)

    def tscs(self) -> float:
        """Total scattering cross-section in m: ``(4/k) b^H R b = (2/(pi k)) int |f|^2 dtheta``.

        The scattered power divided by the intensity of a unit-amplitude plane wave; for a unit
        plane wave it is the classical cross-section (valid for any incident field).
        """
        _, phase, modal, _ = far_field_factors(self.cylinders.centers, self.wavenumber, self._system.nmax)
        f = np.sum(phase * (modal @ self.coefficients.T), axis=1)
        return float(4.0 / (self.wavenumber * len(f)) * np.sum(np.abs(f) ** 2))
