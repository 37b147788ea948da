"""Design optimization: the layout (centres and / or radii of cylinders, centres and / or rotation
angles of shapes) that minimizes or maximizes an objective built from the multiple-scattering
solution, on its exact adjoint gradients.

The problem is

    min_x  s J(x) / |J(x0)|,   J(x) = sum_f w_f sum_t c_t J_t(solution(layout(x), f)),
    s.t.   lower <= x <= upper,   g(x) >= 0,

with ``s = +1`` to minimize and ``-1`` to maximize, ``J_t`` the terms of an :class:`Objective`
(:class:`TSCS`, :class:`RegionEnergy`, :class:`PointIntensity`, :class:`Custom`) and ``g`` the
design's non-overlap rows: the surface gaps ``|c_i - c_j| - a_i - a_j - min_gap`` of every pair that
can change and come close, and the clearances ``|c_j - p| - a_j - clearance`` of the keep-out points
(a line source, the focal points of the objective). For :class:`scatter.Shapes` the ``a_j`` are the
circumradii ``R_j`` (:attr:`scatter.Shapes.radii`): the T-matrix method needs the circumscribed
circles apart, so the rows are the gaps of those circles, constant in the rotation angles. Each
term returns its value and its gradient with respect to all centres (M, 2) and the third
per-scatterer parameter ``p`` (M,): the radii of cylinders, the rotation angles of shapes
(``d_params``; one adjoint solve each, :mod:`scatter.gradients`); a design pulls them back to its
parameters ``x`` by the chain rule of its affine layout.

Methods (:data:`METHODS`, scipy.optimize): ``"SLSQP"`` (sequential least squares QP: the constraints
directly; small and medium problems), ``"trust-constr"`` (interior point: many constraints) and
``"L-BFGS-B"`` (bounds only: for designs whose bounds keep every pair apart, so that no
gap row is needed; refused otherwise). The rows are tightened by ``MARGIN`` so that the result is
strictly feasible, and the best feasible iterate is returned should the last one not be. Where a
line search probes a layout that cannot be solved (overlapping cylinders, a cylinder on a keep-out
point), the objective is continued from the last solvable point ``p`` on the segment towards it as
``J(p) - s rho |x - p|^2`` with ``rho = 10 |J(p)|``: the optimizer is pushed back without a solve.

Reference for the adjoint gradients and their use in layout design: Amirkulova & Norris, *J. Acoust.
Soc. Am.* 140 (2016); Amirkulova et al., *J. Acoust. Soc. Am.* 147 (2020).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ._checks import finite_array, points_array
from .bessel import outgoing_waves
from .cylinders import Cylinders
from .region import Rectangle
from .shapes import Shapes
from .spectrum import check_frequencies, sweep

__all__ = [
    "TSCS",
    "RegionEnergy",
    "PointIntensity",
    "Custom",
    "Objective",
    "FreeDesign",
    "DesignObjective",
    "DesignResult",
    "METHODS",
    "MARGIN",
    "optimize_design",
]

#: The constraint rows are tightened by this much (m) so that the result is strictly feasible.
MARGIN = 1e-7
#: Whatever ``min_gap``, two cylinders keep a surface gap of at least this share of the sum of their
#: radii: nearly touching cylinders need more multipole orders than double precision holds.
GAP_FLOOR = 2e-3


def _third(layout) -> str:
    """The name of a layout's third per-scatterer parameter: the radii of cylinders, the rotation
    angles of shapes (what each term's ``d_params`` is the derivative in)."""
    return "d_angles" if isinstance(layout, Shapes) else "d_radii"


# -- objective terms ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class TSCS:
    """The total scattering cross-section ``sigma = (4/k) b^H R b`` in m (:meth:`scatter.Solution.tscs`).

    Called on a solution, returns ``(sigma, d_centers (M, 2) m/m, d_params (M,))``: ``d_params`` the
    derivative in the radii (m/m) of cylinders, in the rotation angles (m/rad) of shapes."""

    def __call__(self, solution):
        from .gradients import tscs_gradient

        return tscs_gradient(solution)

    def keep_out(self) -> np.ndarray:
        return np.zeros((0, 2))


@dataclass(frozen=True)
class RegionEnergy:
    """``(1/2) int |P_sc|^2 dA`` over the fluid part of ``region`` in Pa^2 m^2 (:func:`scatter.region_energy`)."""

    region: Rectangle

    def __post_init__(self):
        if not isinstance(self.region, Rectangle):
            raise ValueError(f"region must be a scatter.Rectangle; got {type(self.region).__name__}")

    def __call__(self, solution):
        from .energy import region_energy

        return region_energy(solution, self.region, gradient=True)

    def keep_out(self) -> np.ndarray:
        return np.zeros((0, 2))


@dataclass(frozen=True, eq=False)
class PointIntensity:
    """``sum_p w_p |P(x_p)|^2`` in Pa^2 of the ``"total"`` or ``"scattered"`` pressure at points
    (P, 2) m, which the cylinders must keep clear of (they become keep-out points of the design).

    Gradient: with ``u`` the field, ``g_{jn} = sum_p w_p u(x_p) conj(h_n(x_p - c_j))`` projected on
    the outgoing waves (the incident field does not depend on the layout), one adjoint solve
    (:func:`scatter.gradients.gradient_from_projections`): ``(value, d_centers (M, 2) Pa^2/m,
    d_params (M,))``, ``d_params`` in Pa^2/m for radii of cylinders, Pa^2/rad for angles of shapes.
    For shapes the points must lie outside every circumscribed circle (where the expansions converge).
    """

    points: np.ndarray
    weights: np.ndarray | None = None
    field: str = "total"

    def __post_init__(self):
        pts = points_array(self.points)
        w = np.ones(len(pts)) if self.weights is None else finite_array("weights", self.weights, "of shape (P,)")
        if w.shape != (len(pts),):
            raise ValueError(f"weights must have shape ({len(pts)},), one per point; got {w.shape}")
        if self.field not in ("total", "scattered"):
            raise ValueError(f"field must be 'total' or 'scattered'; got {self.field!r}")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "weights", w)

    def __call__(self, solution):
        from .gradients import gradient_from_projections

        system = solution.system
        u = solution.total(self.points) if self.field == "total" else solution.scattered(self.points)
        value = float(np.sum(self.weights * np.abs(u) ** 2))
        rel = self.points[None, :, :] - system.cylinders.centers[:, None, :]  # (M, P, 2)
        h = outgoing_waves(rel, system.k, system.nmax + 1)  # (M, P, 2 nmax + 3)
        g_ext = np.einsum("p,jpn->jn", self.weights * u, h.conj())
        d_centers, d_params = gradient_from_projections(system, g_ext)
        return value, d_centers, d_params

    def keep_out(self) -> np.ndarray:
        return self.points


@dataclass(frozen=True, eq=False)
class Custom:
    """A user's term: ``function(solution) -> (value, d_centers (M, 2), d_params (M,))``, real and
    finite, its gradient with respect to every centre and to every radius (cylinders) or rotation
    angle (shapes, per rad) (checked at each call)."""

    function: object
    name: str = "custom"

    def __post_init__(self):
        if not callable(self.function):
            raise ValueError(
                f"a Custom term takes a function of a scatter.Solution; got {type(self.function).__name__}"
            )

    def __call__(self, solution):
        m, third = len(solution.cylinders), _third(solution.cylinders)
        try:
            value, dc, dr = self.function(solution)
        except (TypeError, ValueError) as err:
            if "unpack" not in str(err):
                raise
            raise ValueError(f"{self.name} must return (value, d_centers (M, 2), {third} (M,)); {err}") from err
        if any(np.iscomplexobj(v) for v in (value, dc, dr)):
            raise ValueError(f"{self.name} returned complex numbers: the value and its gradient must be real")
        value = np.asarray(value, dtype=float)
        if value.shape != () or not np.isfinite(value):
            raise ValueError(f"{self.name} returned the value {value.tolist()!r}: expected one finite real number")
        dc, dr = np.asarray(dc, dtype=float), np.asarray(dr, dtype=float)
        if dc.shape != (m, 2) or dr.shape != (m,):
            raise ValueError(
                f"{self.name} returned gradients of shapes {dc.shape} and {dr.shape}: expected d_centers ({m}, 2) "
                f"and {third} ({m},), one entry per scatterer of the layout"
            )
        if not (np.isfinite(dc).all() and np.isfinite(dr).all()):
            raise ValueError(f"{self.name} returned a non-finite gradient")
        return float(value), dc, dr

    def keep_out(self) -> np.ndarray:
        return np.zeros((0, 2))


def _evaluate_terms(solution, terms, weights):
    """``(sum_t c_t J_t, its d_centers (M, 2), its d_params (M,))`` of one solution."""
    m = len(solution.cylinders)
    value, dc, dp = 0.0, np.zeros((m, 2)), np.zeros(m)
    for c, term in zip(weights, terms):
        v, gc, gp = term(solution)
        value += c * v
        dc += c * gc
        dp += c * gp
    return value, dc, dp


@dataclass(frozen=True, eq=False)
class Objective:
    """``J = sum_f w_f sum_t c_t J_t`` over ``frequencies`` (Hz) for one ``source`` and ``medium``.

    Called on a layout (:class:`scatter.Cylinders`, or :class:`scatter.Shapes` with every term but
    :class:`RegionEnergy`), returns ``(J, dJ/dcenters (M, 2), dJ/dparams (M,))``, the params the
    radii of cylinders or the rotation angles of shapes.

    Args:
        terms: objective terms (:class:`TSCS`, :class:`RegionEnergy`, :class:`PointIntensity`,
            :class:`Custom`), or one of them.
        source, medium, frequencies: the problem (frequencies (F,) positive Hz, or one).
        weights: (T,) term weights ``c_t`` (default 1 each).
        frequency_weights: (F,) ``w_f`` (default ``1 / F``: a band mean).
        order: multipole truncation as :func:`scatter.solve` (``None``: automatic per layout, one
            for all frequencies, :func:`scatter.spectrum.sweep_orders`).
        method: the frequency-domain solver (``"auto"``, the default: dense or GMRES by size;
            ``"tmatrix"`` or ``"iterative"``).
        n_jobs: frequencies solved at a time (worker processes; terms must then pickle).
    """

    terms: object
    source: object
    medium: object
    frequencies: object
    weights: object = None
    frequency_weights: object = None
    order: object = None
    method: str = "auto"
    n_jobs: int = 1
    options: dict = field(default_factory=dict)

    def __post_init__(self):
        terms = (self.terms,) if callable(self.terms) else tuple(self.terms)
        if not terms or not all(callable(t) and hasattr(t, "keep_out") for t in terms):
            raise ValueError(
                "terms must be objective terms of scatter.design (TSCS, RegionEnergy, PointIntensity, Custom); got "
                f"{self.terms!r}"
            )
        f = check_frequencies(self.frequencies)
        c = np.ones(len(terms)) if self.weights is None else finite_array("weights", self.weights, "(one per term)")
        w = (
            np.full(len(f), 1.0 / len(f))
            if self.frequency_weights is None
            else finite_array("frequency_weights", self.frequency_weights, "(one per frequency)")
        )
        if c.shape != (len(terms),) or w.shape != f.shape:
            raise ValueError(
                f"weights must have shape ({len(terms)},), one per term, and frequency_weights ({len(f)},), one per "
                f"frequency; got {c.shape} and {w.shape}"
            )
        object.__setattr__(self, "terms", terms)
        object.__setattr__(self, "frequencies", f)
        object.__setattr__(self, "weights", c)
        object.__setattr__(self, "frequency_weights", w)

    def keep_out(self) -> np.ndarray:
        """Points (K, 2) the cylinders must keep clear of: the terms' points and a line source's position."""
        pts = [t.keep_out() for t in self.terms]
        pts.append(np.asarray(self.source.singular_points(), dtype=float).reshape(-1, 2))
        return np.concatenate(pts)

    def __call__(self, cylinders: Cylinders | Shapes) -> tuple[float, np.ndarray, np.ndarray]:
        """``(J, dJ/dcenters (M, 2), dJ/dparams (M,))`` of a layout: params the radii of
        :class:`scatter.Cylinders`, the rotation angles (rad) of :class:`scatter.Shapes`."""
        measure = functools.partial(_evaluate_terms, terms=self.terms, weights=self.weights)
        rows = sweep(
            cylinders,
            self.source,
            self.frequencies,
            self.medium,
            measure,
            self.order,
            method=self.method,
            n_jobs=self.n_jobs,
            **self.options,
        )
        value, dc, dr = 0.0, 0.0, 0.0
        for w, (v, gc, gr) in zip(self.frequency_weights, rows):
            value, dc, dr = value + w * v, dc + w * gc, dr + w * gr
        if not np.isfinite(value):
            raise ValueError(f"the objective is {value!r} at this layout: expected a finite value")
        return float(value), dc, dr


# -- the design: parameters, layout, constraints -------------------------------------------------------
class FreeDesign:
    """Centres and / or radii of cylinders, or centres and / or rotation angles of shapes, as design
    parameters, with bounds and non-overlap rows.

    ``x`` holds the centres of the moving scatterers (x then y of each, in index order), then the
    radii of the resizable cylinders or the angles (rad) of the rotating shapes; the other centres,
    radii and angles stay as in ``layout`` (curves, kinds and materials are kept). For shapes the
    rows read the circumscribed circles (radius :attr:`scatter.Shapes.radii`): the T-matrix method
    needs them apart, and they do not change as a shape turns, so a design of angles alone has no
    rows and its centres must start with their circumscribed circles apart.

    Args:
        layout: the starting :class:`scatter.Cylinders` or :class:`scatter.Shapes`.
        move: (M,) bool, which centres are free (True: all; False: none).
        resize: (M,) bool, which radii are free (cylinders only: a shape's size is its curve's).
        center_bounds: ``((x_min, x_max), (y_min, y_max))`` m for every moving centre, or (M, 2, 2)
            per scatterer; default: unbounded.
        radius_bounds: ``(a_min, a_max)`` m for every resizable radius, or (M, 2); default
            ``(1e-3 a_j, inf)`` (cylinders only).
        min_gap: the least distance between two cylinders' surfaces (shapes: between their
            circumscribed circles), m (>= 0).
        keep_out: points (K, 2) the scatterers must stay clear of, and ``clearance`` their least
            distance from any cylinder surface (shapes: circumscribed circle), m.
        rotate: (M,) bool, which rotation angles are free (shapes only).
        angle_bounds: ``(alpha_min, alpha_max)`` rad for every rotating shape, or (M, 2); default:
            unbounded.
    """

    def __init__(
        self,
        layout: Cylinders | Shapes,
        move=True,
        resize=False,
        center_bounds=None,
        radius_bounds=None,
        min_gap: float = 0.0,
        keep_out=None,
        clearance: float = 0.0,
        rotate=False,
        angle_bounds=None,
    ):
        if not isinstance(layout, (Cylinders, Shapes)):
            raise ValueError(f"the layout must be a scatter.Cylinders or scatter.Shapes; got {type(layout).__name__}")
        m = len(layout)
        self.base = layout
        self.shaped = isinstance(layout, Shapes)
        self.move = self._mask("move", move, m)
        self.resize = self._mask("resize", resize, m)
        self.rotate = self._mask("rotate", rotate, m)
        if self.shaped:
            if self.resize.any() or radius_bounds is not None:
                raise ValueError(
                    "resize and radius_bounds are for cylinders: a shape's size is its curve's (scatter.curves); free "
                    "the shapes' rotation angles with rotate= and angle_bounds= instead"
                )
            layout.bounding()  # raises where circumscribed circles overlap: no T-matrix solve there
        elif self.rotate.any() or angle_bounds is not None:
            raise ValueError(
                "a circle has no orientation: rotate and angle_bounds are for scatter.Shapes; free the cylinders' "
                "radii with resize= and radius_bounds= instead"
            )
        if not (self.move.any() or self.resize.any() or self.rotate.any()):
            raise ValueError(
                "nothing to design: set move and / or resize for at least one cylinder (move and / or rotate for a shape)"
            )
        for name, v in (("min_gap", min_gap), ("clearance", clearance)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a non-negative distance in m; got {v!r}")
        self.min_gap, self.clearance = float(min_gap), float(clearance)
        self.keep_out = np.zeros((0, 2)) if keep_out is None else points_array(keep_out)
        movers, sizers = np.flatnonzero(self.move), np.flatnonzero(self.resize | self.rotate)
        self.size = 2 * len(movers) + len(sizers)
        # affine layout: centres = c0 + Jc x, radii = r0 + Jr x, angles = a0 + Ja x
        self.jc = np.zeros((2 * m, self.size))
        self.jr = np.zeros((m, self.size))
        self.ja = np.zeros((m, self.size))
        for k, j in enumerate(movers):
            self.jc[2 * j, 2 * k] = self.jc[2 * j + 1, 2 * k + 1] = 1.0
        for k, j in enumerate(sizers):
            (self.ja if self.shaped else self.jr)[j, 2 * len(movers) + k] = 1.0
        self.c0 = np.where(self.move[:, None], 0.0, layout.centers)
        self.r0 = np.where(self.resize, 0.0, layout.radii)
        self.a0 = np.where(self.rotate, 0.0, layout.angles) if self.shaped else np.zeros(m)
        try:
            cb = np.broadcast_to(
                np.array([[-np.inf, np.inf]] * 2, float) if center_bounds is None else np.asarray(center_bounds, float),
                (m, 2, 2),
            )
            rb = np.broadcast_to(
                np.stack([1e-3 * layout.radii, np.full(m, np.inf)], axis=1)
                if radius_bounds is None
                else np.asarray(radius_bounds, float),
                (m, 2),
            )
            ab = np.broadcast_to(
                np.array([-np.inf, np.inf]) if angle_bounds is None else np.asarray(angle_bounds, float), (m, 2)
            )
        except ValueError as err:
            raise ValueError(
                f"center_bounds must be ((x_min, x_max), (y_min, y_max)) m or ({m}, 2, 2), radius_bounds "
                f"(a_min, a_max) m or ({m}, 2), and angle_bounds (alpha_min, alpha_max) rad or ({m}, 2); {err}"
            ) from err
        if np.isnan(cb).any() or np.isnan(rb).any() or (cb[..., 0] > cb[..., 1]).any() or (rb[:, 0] > rb[:, 1]).any():
            raise ValueError("center_bounds and radius_bounds must be (low, high) pairs with low <= high")
        if np.isnan(ab).any() or (ab[:, 0] > ab[:, 1]).any():
            raise ValueError(f"angle_bounds must be (low, high) pairs in rad with low <= high; got {ab[0].tolist()}")
        if (rb[self.resize, 0] <= 0).any():
            raise ValueError(f"radius_bounds must keep radii positive; got lower bounds {rb[self.resize, 0].tolist()}")
        third = (ab if self.shaped else rb)[sizers]
        self.lower = np.concatenate([cb[movers, :, 0].ravel(), third[:, 0]])
        self.upper = np.concatenate([cb[movers, :, 1].ravel(), third[:, 1]])
        self.x0 = np.concatenate(
            [layout.centers[movers].ravel(), (layout.angles if self.shaped else layout.radii)[sizers]]
        )
        # where each scatterer can be: its centre box (a fixed centre is a point) and its largest radius
        c = layout.centers
        self._reach = (
            np.where(self.move[:, None], cb[..., 0], c),
            np.where(self.move[:, None], cb[..., 1], c),
            np.where(self.resize, rb[:, 1], layout.radii),
        )
        self._pairs = self._relevant_pairs()
        self._keep = self._relevant_keep_out()

    @staticmethod
    def _mask(name, value, m):
        arr = np.asarray(value)
        if arr.dtype != bool:
            raise ValueError(f"{name} must be True, False or ({m},) booleans; got {value!r}")
        arr = np.broadcast_to(arr, (m,)) if arr.ndim == 0 else arr
        if arr.shape != (m,):
            raise ValueError(f"{name} must be True, False or ({m},) booleans; got shape {arr.shape}")
        return np.array(arr)

    def _relevant_pairs(self):
        """Pairs with a free cylinder whose reachable discs can come within ``min_gap``: the distance
        between their centre boxes (a fixed centre is a point box) below the sum of their largest
        radii plus the gap. Others can never touch and need no row."""
        lo, hi, rmax = self._reach
        i, j = np.triu_indices(len(rmax), 1)
        free = self.move[i] | self.move[j] | self.resize[i] | self.resize[j]
        with np.errstate(invalid="ignore"):  # inf - inf of two unbounded boxes: they can meet
            sep = np.maximum(0.0, np.maximum(lo[i] - hi[j], lo[j] - hi[i]))
        sep = np.where(np.isnan(sep), 0.0, sep)
        near = np.hypot(sep[:, 0], sep[:, 1]) < rmax[i] + rmax[j] + self.min_gap
        keep = free & near
        return i[keep], j[keep]

    def _relevant_keep_out(self):
        """(cylinder, point) index pairs of free cylinders whose reachable disc can come within
        ``clearance`` of a keep-out point; the others need no row."""
        lo, hi, rmax = self._reach
        free = np.flatnonzero(self.move | self.resize)
        m, p = np.meshgrid(free, np.arange(len(self.keep_out)), indexing="ij")
        m, p = m.ravel(), p.ravel()
        pts = self.keep_out[p]
        sep = np.maximum(0.0, np.maximum(lo[m] - pts, pts - hi[m]))  # point to the centre box, per axis
        near = np.hypot(sep[:, 0], sep[:, 1]) < rmax[m] + self.clearance
        return m[near], p[near]

    # -- layout ----------------------------------------------------------------------------------
    def centers_radii(self, x) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, float)
        return (self.c0.ravel() + self.jc @ x).reshape(-1, 2), self.r0 + self.jr @ x

    def angles(self, x) -> np.ndarray:
        """The rotation angles (M,) rad of parameters ``x`` (zeros for cylinders)."""
        return self.a0 + self.ja @ np.asarray(x, float)

    def cylinders(self, x) -> Cylinders | Shapes:
        """The layout of parameters ``x``: a :class:`scatter.Cylinders`, or a :class:`scatter.Shapes`
        moved and turned (raises ``ValueError`` where scatterers overlap)."""
        c, r = self.centers_radii(x)
        if self.shaped:
            return self.base.moved(centers=c, angles=self.angles(x))
        return self.base.moved(c, r)

    def pull_back(self, d_centers, d_params) -> np.ndarray:
        """Gradient (n,) with respect to ``x`` from gradients with respect to all centres (M, 2) and
        the third parameters ``d_params`` (M,): the radii of cylinders, the rotation angles of shapes."""
        third = self.ja if self.shaped else self.jr
        return self.jc.T @ np.asarray(d_centers).ravel() + third.T @ np.asarray(d_params)

    # -- constraints -----------------------------------------------------------------------------
    def constraints(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``g(x)`` (K,) m, feasible when all >= 0: the gap rows of the relevant pairs, then the
        clearances of each free cylinder from each keep-out point; and the Jacobian (K, n)."""
        c, r = self.centers_radii(x)
        i, j = self._pairs
        diff = c[i] - c[j]
        dist = np.linalg.norm(diff, axis=1)
        n = diff / np.maximum(dist, 1e-300)[:, None]
        jc = self.jc.reshape(len(r), 2, self.size)
        # the least gap kept: min_gap, and never below GAP_FLOOR of the pair's radii
        floor_on = GAP_FLOOR * (r[i] + r[j]) > self.min_gap
        g_pair = dist - r[i] - r[j] - np.where(floor_on, GAP_FLOOR * (r[i] + r[j]), self.min_gap)
        dr_pair = 1.0 + np.where(floor_on, GAP_FLOOR, 0.0)[:, None]
        jac_pair = np.einsum("kd,kdn->kn", n, jc[i] - jc[j]) - dr_pair * (self.jr[i] + self.jr[j])
        m, p = self._keep
        rel = c[m] - self.keep_out[p]
        dist_k = np.linalg.norm(rel, axis=1)
        ns = rel / np.maximum(dist_k, 1e-300)[:, None]
        g_keep = dist_k - r[m] - self.clearance
        jac_keep = np.einsum("kd,kdn->kn", ns, jc[m]) - self.jr[m]
        return np.concatenate([g_pair, g_keep]), np.concatenate([jac_pair, jac_keep]).reshape(-1, self.size)

    def with_keep_out(self, points) -> "FreeDesign":
        """The same design with more keep-out points (an objective's focal points, a source)."""
        pts = points_array(points) if len(points) else np.zeros((0, 2))
        out = object.__new__(FreeDesign)
        out.__dict__.update(self.__dict__)
        out.keep_out = np.concatenate([self.keep_out, pts])
        out._keep = out._relevant_keep_out()
        return out

    def violations(self, x, tol: float = 1e-9) -> list[str]:
        """What ``x`` breaks, in words (bounds, gaps, clearances)."""
        x = np.asarray(x, float)
        out = [
            f"parameter {k} = {x[k]:.6g} outside [{self.lower[k]:.6g}, {self.upper[k]:.6g}]"
            for k in np.flatnonzero((x < self.lower - tol) | (x > self.upper + tol))
        ]
        g, _ = self.constraints(x)
        i, j = self._pairs
        n_pair = len(i)
        _, r = self.centers_radii(x)
        noun, gap = ("shapes", "gap of their circumscribed circles") if self.shaped else ("cylinders", "surface gap")
        for row in np.flatnonzero(g < -tol):
            if row < n_pair:
                floor = GAP_FLOOR * (r[i[row]] + r[j[row]])
                least = (
                    f"min_gap {self.min_gap} m"
                    if floor <= self.min_gap
                    else f"{floor:.3g} m ({GAP_FLOOR:g} of their radii: nearly touching cylinders cannot be solved)"
                )
                out.append(f"{noun} {i[row]} and {j[row]}: {gap} {g[row] + max(floor, self.min_gap):.4g} m < {least}")
            else:
                k = row - n_pair
                cyl, point = self._keep[0][k], self.keep_out[self._keep[1][k]]
                out.append(
                    f"{noun[:-1]} {cyl}: {g[row] + self.clearance:.4g} m from the keep-out point {point.tolist()} < "
                    f"clearance {self.clearance} m"
                )
        return out

    def is_feasible(self, x, tol: float = 1e-9) -> bool:
        x = np.asarray(x, float)
        if x.shape != (self.size,) or not np.isfinite(x).all():
            return False
        return bool(
            (x >= self.lower - tol).all()
            and (x <= self.upper + tol).all()
            and self.constraints(x)[0].min(initial=np.inf) >= -tol
        )

    def solvable(self, x) -> bool:
        """Within the bounds, every surface gap at least half the least gap of the rows (``min_gap``,
        or ``GAP_FLOOR`` of the pair's radii) and every keep-out point at least half the clearance
        from the cylinders: a layout the solver takes, which a line search may probe short of
        feasibility. Every feasible layout (within the rows' tolerance of 1e-9 m) is solvable."""
        x = np.asarray(x, float)
        if not ((x >= self.lower - 1e-9).all() and (x <= self.upper + 1e-9).all()):
            return False
        g, _ = self.constraints(x)
        i, j = self._pairs
        _, r = self.centers_radii(x)
        least = np.maximum(self.min_gap, GAP_FLOOR * (r[i] + r[j]))
        gaps = g[: len(i)] + least
        return bool((gaps >= 0.5 * least).all() and (g[len(i) :] + 0.5 * self.clearance >= 0).all())


# -- the optimizer -------------------------------------------------------------------------------
class DesignObjective:
    """``J(x)`` of an :class:`Objective` through a design's layout, and its gradient, memoized per
    point; continued outside the solvable set as in the module docstring.

    ``design`` provides ``size``, ``lower``, ``upper``, ``cylinders(x)`` (the layout),
    ``pull_back(d_centers, d_params)`` (the third parameters radii or angles, as the objective's),
    ``constraints(x) -> (g, jac)``, ``is_feasible(x)`` and ``solvable(x)`` (:class:`FreeDesign`, or
    the robot of :mod:`control`); ``sense`` is ``-1`` to minimize, ``+1`` to maximize."""

    def __init__(self, design, objective: Objective, sense: int):
        if sense not in (-1, 1):
            raise ValueError(f"sense must be -1 (minimize) or +1 (maximize); got {sense!r}")
        self.design, self.objective, self.sense = design, objective, int(sense)
        self.evaluations = 0
        self._last = (None, None)
        self._anchor = None

    def value_and_gradient(self, x) -> tuple[float, np.ndarray]:
        x = np.asarray(x, float)
        if self._last[0] is not None and np.array_equal(self._last[0], x):
            return self._last[1]
        if self._anchor is None and not self.design.solvable(x):
            raise ValueError(
                "the first layout asked for cannot be solved (cylinders nearly touching or over a keep-out point)"
            )
        if self.design.solvable(x):
            value, dc, dr = self.objective(self.design.cylinders(x))
            self.evaluations += 1
            out = (value, self.design.pull_back(dc, dr))
            self._anchor = x.copy()
        else:
            lo, hi = 0.0, 1.0
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if self.design.solvable(self._anchor + mid * (x - self._anchor)) else (lo, mid)
            p = self._anchor + lo * (x - self._anchor)
            value, grad = DesignObjective.value_and_gradient(self, p)
            rho = 10.0 * abs(value)
            gap = x - p
            out = (value - self.sense * rho * float(gap @ gap), grad - self.sense * 2.0 * rho * gap)
        self._last = (x.copy(), out)
        return out


@dataclass
class DesignResult:
    """An optimized design.

    Attributes:
        x, x0: the parameters found and the start.
        cylinders: the layout of ``x`` (a :class:`scatter.Cylinders` or :class:`scatter.Shapes`).
        value, initial_value: the objective ``J`` there and at the start (its own units).
        record: per iteration ``iteration, value, violation`` (largest constraint violation, m).
        success, message: the optimizer's report; evaluations: solves of the objective; wall_s.
    """

    x: np.ndarray
    x0: np.ndarray
    cylinders: Cylinders | Shapes
    value: float
    initial_value: float
    record: pd.DataFrame
    success: bool
    message: str
    evaluations: int
    wall_s: float


def _violation(design, x) -> float:
    x = np.asarray(x, float)
    box = max(0.0, float(np.max(design.lower - x, initial=0.0)), float(np.max(x - design.upper, initial=0.0)))
    return max(box, float(max(0.0, -design.constraints(x)[0].min(initial=np.inf))))


def _slsqp(fun, jac, x0, bounds, cons, callback, max_iter, ftol):
    from scipy.optimize import minimize

    return minimize(
        fun,
        x0,
        jac=jac,
        method="SLSQP",
        bounds=bounds,
        constraints=[] if cons is None else [{"type": "ineq", "fun": cons[0], "jac": cons[1]}],
        callback=callback,
        options={"maxiter": max_iter, "ftol": ftol},
    )


def _trust_constr(fun, jac, x0, bounds, cons, callback, max_iter, ftol):
    from scipy.optimize import BFGS, Bounds, NonlinearConstraint, minimize

    lb, ub = np.array(bounds, dtype=float).T
    constraints = [] if cons is None else [NonlinearConstraint(cons[0], 0.0, np.inf, jac=cons[1])]
    return minimize(
        fun,
        x0,
        jac=jac,
        hess=BFGS(),  # quasi-Newton: the exact Hessian of J is not available
        method="trust-constr",
        bounds=Bounds(lb, ub, keep_feasible=True),
        constraints=constraints,
        callback=lambda xk, state=None: callback(xk),
        # the barrier keeps iterates about mu / |grad J| inside an active bound: a tight gtol (and a small
        # first barrier) lets it land within ~1e-7 of the bound
        options={
            "maxiter": max_iter,
            "gtol": 1e-3 * ftol,
            "xtol": 1e-12,
            "barrier_tol": 1e-10,
            "initial_barrier_parameter": 1e-6,
        },
    )


def _lbfgsb(fun, jac, x0, bounds, cons, callback, max_iter, ftol):
    from scipy.optimize import minimize

    if cons is not None:
        raise ValueError(
            f"L-BFGS-B handles bounds only and this design has {len(cons[0](x0))} gap / clearance rows: use 'SLSQP' "
            "or 'trust-constr' (or bounds that keep every pair apart)"
        )
    return minimize(
        fun,
        x0,
        jac=jac,
        method="L-BFGS-B",
        bounds=bounds,
        callback=callback,
        options={"maxiter": max_iter, "ftol": ftol},
    )


#: Optimizers by name (scipy.optimize), each ``(fun, jac, x0, bounds, (g, jac_g), callback, max_iter, ftol)``.
METHODS = {"SLSQP": _slsqp, "trust-constr": _trust_constr, "L-BFGS-B": _lbfgsb}


def optimize_design(
    design,
    objective,
    sense: str | int = "minimize",
    *,
    x0=None,
    method: str = "SLSQP",
    max_iter: int = 200,
    ftol: float = 1e-9,
    progress: bool = False,
    callback=None,
) -> DesignResult:
    """Minimize or maximize an objective over a design (see the module docstring).

    Args:
        design: a :class:`FreeDesign` (its keep-out points are joined by the objective's: focal
            points, a line source), or any object of the protocol of :class:`DesignObjective`.
        objective: an :class:`Objective`, or a :class:`DesignObjective` already bound to ``design``.
        sense: ``"minimize"`` / ``"maximize"`` (or -1 / +1).
        x0: starting parameters (default the design's starting layout, ``design.x0``); must be feasible.
        method: a key of :data:`METHODS`.
        max_iter, ftol: the optimizer's iteration cap and tolerance.
        progress: print each iteration's value and violation.
        callback: ``callback(iteration, x, value)`` after each iteration (e.g. to checkpoint ``x``).

    Returns:
        :class:`DesignResult`.
    """
    start = time.perf_counter()
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; valid methods are {sorted(METHODS)}")
    senses = {"minimize": -1, "maximize": 1, -1: -1, 1: 1}
    if sense not in senses:
        raise ValueError(f"sense must be 'minimize' or 'maximize' (or -1 / +1); got {sense!r}")
    sign = senses[sense]
    if isinstance(objective, DesignObjective):
        bound = objective
        design = bound.design
        if bound.sense != sign:
            raise ValueError(
                f"sense {sense!r} contradicts the objective's own sense {bound.sense} (-1 minimize, +1 maximize)"
            )
    else:
        if not isinstance(objective, Objective):
            raise ValueError(f"objective must be a scatter.design.Objective; got {type(objective).__name__}")
        if isinstance(design, FreeDesign):
            design = design.with_keep_out(objective.keep_out())
        bound = DesignObjective(design, objective, sign)
    if x0 is None:
        if not hasattr(design, "x0"):
            raise ValueError("this design has no starting parameters of its own: pass x0")
        x0 = design.x0
    x0 = np.array(x0, dtype=float)
    if x0.shape != (design.size,) or not np.isfinite(x0).all():
        raise ValueError(f"x0 must be {design.size} finite parameters; got shape {x0.shape}")
    if not design.is_feasible(x0):
        why = design.violations(x0) if hasattr(design, "violations") else []
        raise ValueError("the starting layout is infeasible: " + ("; ".join(why) or "it breaks the design's rows"))
    if isinstance(design, FreeDesign):  # a keep-out point inside a scatterer that cannot move
        cyl = design.cylinders(x0)
        # shapes: their circumscribed circles, outside which alone the T-matrix expansions converge
        circles = cyl.bounding() if design.shaped else cyl
        inside = circles.containing(design.keep_out) if len(design.keep_out) else np.zeros(0, int)
        if (inside >= 0).any():
            k = int(np.flatnonzero(inside >= 0)[0])
            where = "the circumscribed circle of shape" if design.shaped else "cylinder"
            raise ValueError(
                f"the keep-out point {design.keep_out[k].tolist()} (a focal point or the source) lies inside {where} "
                f"{int(inside[k])}: move the point or the {where.rsplit(' ', 1)[-1]}"
            )
    j0, _ = bound.value_and_gradient(x0)
    scale = max(abs(j0), 1e-12)

    def fun(x):
        return -sign * bound.value_and_gradient(x)[0] / scale

    def jac(x):
        return -sign * bound.value_and_gradient(x)[1] / scale

    cons = (lambda x: design.constraints(x)[0] - MARGIN, lambda x: design.constraints(x)[1])
    if len(design.constraints(x0)[0]) == 0:  # nothing can touch: bounds alone
        cons = None
    rows = [(0, j0, _violation(design, x0))]
    best = (j0, x0.copy())
    user_callback = callback

    def better(a, b):
        return -sign * a < -sign * b

    def callback(x):
        nonlocal best
        value = bound.value_and_gradient(x)[0]
        rows.append((len(rows), value, _violation(design, x)))
        if progress:
            print(f"iteration {len(rows) - 1}: J = {value:.6g}, violation {rows[-1][2]:.2g} m", flush=True)
        if design.is_feasible(x) and better(value, best[0]):
            best = (value, np.array(x, float))
        if user_callback is not None:
            user_callback(len(rows) - 1, np.array(x, float), value)

    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # small dense systems: BLAS threads only contend on a few cores
        res = METHODS[method](fun, jac, x0, list(zip(design.lower, design.upper)), cons, callback, int(max_iter), ftol)
    x = np.clip(res.x, design.lower, design.upper)
    value = bound.value_and_gradient(x)[0]
    if not design.is_feasible(x) or better(best[0], value):
        value, x = best
    return DesignResult(
        x=x,
        x0=x0,
        cylinders=design.cylinders(x),
        value=float(value),
        initial_value=float(j0),
        record=pd.DataFrame(rows, columns=["iteration", "value", "violation"]),
        success=bool(res.success),
        message=str(res.message),
        evaluations=bound.evaluations,
        wall_s=time.perf_counter() - start,
    )
