"""The front door: ``solve(cylinders, source, frequency, medium, order=None, method="tmatrix")``."""

from __future__ import annotations

import functools
import warnings
from typing import TYPE_CHECKING

import numpy as np

from ._checks import positive_scalar
from .cylinders import Cylinders
from .medium import Medium
from .multiple import assemble_and_solve
from .shapes import Shapes
from .solution import Solution
from .system import System, check_problem
from .truncation import (
    CHECK_SAMPLE,
    DEFAULT_TOL,
    a_posteriori_error,
    check_tol,
    default_orders,
    estimated_error,
    untrusted,
)

if TYPE_CHECKING:
    from .fdtd.steady import FDTDSolution

__all__ = ["solve", "SOLVERS", "TIME_DOMAIN", "resolve_orders", "choose_method", "AUTO_DENSE_UNKNOWNS"]


def _tolerance(order_tol: float | None) -> float:
    """The truncation's relative accuracy: ``order_tol``, checked, or :data:`scatter.truncation.DEFAULT_TOL`."""
    return check_tol(DEFAULT_TOL if order_tol is None else order_tol)


def resolve_orders(
    cylinders: Cylinders, source, k: float, order, order_tol: float | None = None, *, medium: Medium, checked=True
) -> np.ndarray:
    """Per-cylinder orders (M,) from ``order``: ``None`` (automatic for ``order_tol``, default
    :data:`scatter.truncation.DEFAULT_TOL`, see :mod:`scatter.truncation`), one int for all cylinders,
    or M ints. Given both an order and a tolerance, warns where the order is estimated to miss it
    (:func:`scatter.truncation.estimated_error`). For shapes, ``checked`` adds the a-posteriori check
    of :func:`_checked_orders` (a few solves; sweeps and designs, which solve many times, skip it)."""
    m = len(cylinders)
    if order is None and isinstance(cylinders, Shapes):
        return _shape_orders(cylinders, source, k, _tolerance(order_tol), medium, checked=checked)
    if isinstance(cylinders, Shapes):
        if not cylinders.circular.all():
            order_tol = None  # the a-priori estimate of a given order reads circles: no warning for shapes
        cylinders = cylinders.bounding()  # the estimates below read circles
    if order is None:
        return default_orders(cylinders, source, k, _tolerance(order_tol), medium=medium)
    arr = np.asarray(order)
    if arr.dtype.kind not in "iu" and not (arr.dtype.kind == "f" and np.all(arr == np.round(arr))):
        raise ValueError(f"order must be None, a non-negative integer or {m} of them; got {order!r}")
    arr = np.broadcast_to(arr.astype(int), (m,)) if arr.ndim == 0 else arr.astype(int)
    if arr.shape != (m,) or (arr < 0).any():
        raise ValueError(f"order must be None, a non-negative integer or {m} of them; got {order!r}")
    if order_tol is not None:
        tol = check_tol(order_tol)
        est = estimated_error(cylinders, source, k, arr, medium=medium)
        worst = int(np.argmax(est))
        if est[worst] > tol:
            warnings.warn(
                f"order {int(arr[worst])} of cylinder {worst} is estimated to leave a relative error {est[worst]:.2g}, "
                f"above order_tol = {tol:g} ({int((est > tol).sum())} of {m} cylinders miss it): leave order=None "
                "to choose the orders for the tolerance, or raise them",
                RuntimeWarning,
                stacklevel=3,
            )
    return np.array(arr)


#: Relative size under which a shape's computed T-matrix entries are round-off.
_ROUND_OFF = 1e-14


def _shape_orders(shapes: Shapes, source, k: float, tol: float, medium: Medium, checked: bool = True) -> np.ndarray:
    """Per-shape orders by the estimate of :mod:`scatter.truncation` on the circumscribed circles, with
    each non-circular shape's own T-matrix profile ``max_m (|T_{+-n,m}|, |T_{m,+-n}|)`` (from
    :func:`scatter.boundary_integral.shape_t_matrix`, counted as zero past the orders computed and
    below round-off of its largest entry) in place of the circle's ``|T_n|``, and the singularities of a
    neighbour's field anywhere within its circumscribed circle (not at a circle's limit point); never
    fewer than the circumscribed circles' own orders (:func:`scatter.truncation.default_orders`).
    ``checked`` adds the a-posteriori check (:func:`_checked_orders`)."""
    from .boundary_integral import shape_t_matrix
    from .tmatrix import t_matrix
    from .truncation import MAX_ORDER, _log_estimates, _orders_from_estimates, neighbour_distance, singularity_distance

    bounding = shapes.bounding()
    width = MAX_ORDER + 2
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        profile = np.abs(t_matrix(bounding, medium, k, np.full(len(shapes), MAX_ORDER + 1)).t[:, MAX_ORDER + 1 :])
    rho = singularity_distance(bounding, source)
    if not shapes.circular.all():
        rho = np.minimum(rho, neighbour_distance(bounding))
    # never fewer orders than the circumscribed circle would take in the same layout: past the few
    # orders its size resolves, a shape's profile falls like one regular wave |J_n(k R)| (the
    # incident or the scattered side), slower than a circle's |J_n(k R)|^2, and the estimate's round-off
    # floor would otherwise cut it at the quadrature's 1e-14 (order 10 for the closely packed C-shapes
    # of studies/shapes_design.py at order_tol 1e-8, whose a-posteriori check takes 34-38; the
    # circumscribed circles' estimate gives 29)
    circle_orders = default_orders(bounding, source, k, tol, medium=medium)
    top = np.minimum(circle_orders + 12, MAX_ORDER + 1)
    while True:
        for j, curve in enumerate(shapes.curves):
            if shapes.circular[j]:
                continue
            interior = shapes.interior(j, medium, k)
            tm = shape_t_matrix(curve, shapes.kind[j], k, interior=interior, order=int(top[j]), tol=tol)
            mag = np.abs(tm.t)
            n = tm.order
            rows = np.maximum(mag.max(axis=1), mag.max(axis=0))  # orders -n..n
            prof = np.zeros(width)
            prof[: n + 1] = np.maximum(rows[n:], rows[n::-1])
            # below round-off of the largest entry the profile counts as zero: the estimate's formula,
            # made for a circle's |T_n| ~ |J_n|^2, reads the slower one-wave fall of a shape's resolved
            # tail as never settling (without this floor the C-shape lattice of studies/shapes_design.py
            # goes to the 80-order cap); the circumscribed circles' orders stand in for the tail (below)
            floor = np.flatnonzero(prof[: n + 1] < _ROUND_OFF * prof.max())
            if floor.size:
                prof[floor[0] :] = 0.0
            profile[j] = prof
        orders = _orders_from_estimates(bounding, tol, *_log_estimates(bounding, source, k, medium, profile, rho))
        orders = np.where(shapes.circular, orders, np.maximum(orders, circle_orders))
        short = (~shapes.circular) & (orders > top - 4) & (top < MAX_ORDER + 1)
        if not short.any():
            break
        top = np.where(short, np.minimum(top + 12, MAX_ORDER + 1), top)
    if not checked or shapes.circular.all() or len(shapes) < 2:
        return orders
    return _checked_orders(shapes, source, k, tol, medium, orders)[0]


#: Orders added per step of the shapes' a-posteriori truncation check.
SHAPE_CHECK_STEP = 4


def _checked_orders(
    shapes: Shapes, source, k: float, tol: float, medium: Medium, orders: np.ndarray, build=None, frequency=None
) -> tuple[np.ndarray, System]:
    """The a-posteriori check of the shapes' orders: solve at ``orders`` and at ``orders +``
    :data:`SHAPE_CHECK_STEP`, and raise every order by the step until the scattered coefficients
    change by at most ``tol`` (relative, 2-norm; the orders gained count as change). The a-priori
    estimate is the circles' (:mod:`scatter.truncation`); for shapes close together it can fall
    short, because the field of an elongated or non-convex neighbour has its singularities near its
    circumscribed circle, and its re-expansion about a shape converges as slowly as
    ``(R_j / (d - rho_l))^n``. A layout of circles, or of one shape, is not checked.

    Returns the accepted orders and the system solved at them by ``build`` (a builder of
    :data:`SOLVERS` with its options bound; default ``"auto"``), which :func:`solve` returns
    without solving it again."""
    from .truncation import MAX_ORDER

    if frequency is None:
        frequency = k * medium.sound_speed / (2 * np.pi)
    build = SOLVERS["auto"] if build is None else build

    def solved(o):
        return build(shapes, source, medium, frequency, k, o)

    low = solved(orders)
    if shapes.circular.all() or len(shapes) < 2:
        return orders, low
    while True:
        high = np.minimum(orders + SHAPE_CHECK_STEP, MAX_ORDER)
        if np.array_equal(high, orders):
            warnings.warn(
                f"the shapes' orders reached the cap {MAX_ORDER} before their coefficients settled to order_tol = "
                f"{tol:g}; pass order= explicitly to go further",
                RuntimeWarning,
                stacklevel=4,
            )
            return orders, low
        upper = solved(high)
        b_lo, b_hi = low.scattered, upper.scattered
        pad = (b_hi.shape[1] - b_lo.shape[1]) // 2
        change = np.linalg.norm(b_hi - np.pad(b_lo, ((0, 0), (pad, pad)))) / max(np.linalg.norm(b_hi), 1e-300)
        if change <= tol:
            return orders, low
        orders, low = high, upper


def _iterative(cylinders, source, medium, frequency, k, orders, **gmres) -> System:
    """:func:`scatter.iterative.iterative_solve`, imported on first use (with its compiled kernels)."""
    from .iterative import iterative_solve

    return iterative_solve(cylinders, source, medium, frequency, k, orders, **gmres)


#: ``method="auto"`` takes the dense LU up to this many unknowns (where it is as fast as GMRES or
#: faster: on the benchmark's lattice at order 7, with the gradient, 0.23 s against 0.31 s at M = 100,
#: 1,500 unknowns, and GMRES 1.4x faster at M = 150; benchmarks/results/iterative_auto.txt) and
#: while its memory fits; GMRES beyond.
AUTO_DENSE_UNKNOWNS = 1500


def choose_method(cylinders: Cylinders, orders: np.ndarray) -> str:
    """``"tmatrix"`` (dense LU) for at most :data:`AUTO_DENSE_UNKNOWNS` unknowns whose dense solve fits
    in half the available memory, ``"iterative"`` (GMRES, matrix-free) otherwise."""
    from .multiple import (  # looked up at each call, so that a stand-in memory reading is seen
        available_memory,
        dense_bytes,
    )

    u = int(np.sum(2 * orders + 1))
    have = available_memory()
    fits = have is None or dense_bytes(len(cylinders), 2 * int(orders.max()) + 1) <= 0.5 * have
    return "tmatrix" if u <= AUTO_DENSE_UNKNOWNS and fits else "iterative"


def _auto(cylinders, source, medium, frequency, k, orders, **gmres) -> System:
    """The dense builder or GMRES's, by :func:`choose_method`."""
    if choose_method(cylinders, orders) == "tmatrix":
        if gmres:
            raise ValueError(
                f"GMRES options {sorted(gmres)} were given but method='auto' chose the dense solver for "
                f"{int(np.sum(2 * orders + 1))} unknowns: pass method='iterative' to use them"
            )
        return assemble_and_solve(cylinders, source, medium, frequency, k, orders)
    return _iterative(cylinders, source, medium, frequency, k, orders, **gmres)


#: Frequency-domain solvers by name, each a builder ``(cylinders, source, medium, frequency, k,
#: orders, **options) -> System`` (:class:`scatter.system.System`, which :class:`Solution` wraps):
#: the T-matrix by dense LU (:func:`scatter.multiple.assemble_and_solve`, exact to truncation), by
#: GMRES with a matrix-free product (``"iterative"``, :func:`scatter.iterative.iterative_solve` and
#: its options), and the choice between them by size (``"auto"``, :func:`choose_method`).
SOLVERS = {"tmatrix": assemble_and_solve, "iterative": _iterative, "auto": _auto}
#: The time-domain method :func:`solve` also takes: the FDTD run to steady state,
#: :func:`scatter.fdtd.solve_steady` (``points_per_wavelength=20`` and its other options), whose
#: result is a :class:`scatter.fdtd.FDTDSolution` (fields on a grid), not a :class:`Solution`.
TIME_DOMAIN = "fdtd"


def solve(
    cylinders: Cylinders, source, frequency: float, medium: Medium, order=None, *, method: str = "auto", **options
) -> Solution | FDTDSolution:
    """Solve the time-harmonic scattering of ``source`` by ``cylinders`` in ``medium``.

    ``(Lap + k^2) P = -A delta(x - xs)`` in the fluid (or a plane wave incident), with the boundary
    condition of each cylinder's kind, outgoing (Sommerfeld) radiation at infinity; ``k = 2 pi f / c0``.

    Args:
        cylinders: the scatterers.
        source: :class:`LineSource` or :class:`PlaneWave`.
        frequency: in Hz, positive.
        medium: the background fluid.
        order: multipole truncation: ``None`` chooses it per cylinder from its size and its
            neighbours (:func:`scatter.truncation.default_orders`, relative accuracy ``order_tol``),
            an int for all, or a sequence of M ints.
        method: a key of :data:`SOLVERS`; ``"auto"`` (the default) takes the dense LU for small
            problems and GMRES beyond (:func:`choose_method`); or ``"fdtd"`` (:data:`TIME_DOMAIN`).
        **options: passed to the method (``order_tol``, the truncation's relative accuracy, default
            :data:`scatter.truncation.DEFAULT_TOL`; GMRES's options for ``"iterative"``; the grid's
            for ``"fdtd"``).

    Returns:
        :class:`Solution` for the methods of :data:`SOLVERS`; for ``"fdtd"``, the
        :class:`scatter.fdtd.FDTDSolution` of :func:`scatter.fdtd.solve_steady` (fields on a grid: no
        coefficients, no gradients).
    """
    if not isinstance(method, str) or (method not in SOLVERS and method != TIME_DOMAIN):
        raise ValueError(f"unknown method {method!r}; valid methods are {sorted([*SOLVERS, TIME_DOMAIN])}")
    frequency = positive_scalar("frequency", frequency, "Hz")
    check_problem(cylinders, source, medium, circumscribed=method != TIME_DOMAIN)
    if method == TIME_DOMAIN:
        from .fdtd import solve_steady  # compiled kernels load on first use only

        return solve_steady(cylinders, source, frequency, medium, order=order, **options)
    order_tol = options.pop("order_tol", None)
    k = medium.wavenumber(frequency)
    build = functools.partial(SOLVERS[method], **options)
    if order is None and isinstance(cylinders, Shapes):  # the checked orders' last solve is the solution's
        orders = resolve_orders(cylinders, source, k, None, order_tol, medium=medium, checked=False)
        _, system = _checked_orders(cylinders, source, k, _tolerance(order_tol), medium, orders, build, frequency)
    else:
        orders = resolve_orders(cylinders, source, k, order, order_tol, medium=medium)
        system = build(cylinders, source, medium, frequency, k, orders)
    solution = Solution(system)
    if order is None and not isinstance(cylinders, Shapes):  # (the shapes' orders are conservative)
        _check_truncation(solution, order_tol)
    return solution


#: The a-posteriori check warns above this multiple of ``order_tol``.
CHECK_FACTOR = 10.0


def _check_truncation(solution: Solution, order_tol) -> None:
    """Where the automatic orders' a-priori estimate is not trusted (:func:`scatter.truncation.untrusted`:
    the order cap, a line source within 1.5 radii of a centre), measure the error one order past
    them (:func:`scatter.truncation.a_posteriori_error`) and warn above ``CHECK_FACTOR x order_tol``."""
    system = solution.system
    tol = DEFAULT_TOL if order_tol is None else float(order_tol)
    idx = untrusted(system.cylinders, system.source, system.orders)
    if idx.size == 0:
        return
    if idx.size > CHECK_SAMPLE:  # the untrusted ones the a-priori estimate puts worst
        est = estimated_error(system.cylinders, system.source, system.k, system.orders, medium=system.medium)
        idx = idx[np.argsort(-est[idx], kind="stable")[:CHECK_SAMPLE]]
    err = a_posteriori_error(solution, idx)
    worst = int(np.argmax(err))
    if err[worst] > CHECK_FACTOR * tol:
        j = int(idx[worst])
        warnings.warn(
            f"a-posteriori truncation check: cylinder {j} (order {int(system.orders[j])}) leaves a relative error "
            f"{err[worst]:.2g} one order past its own, above {CHECK_FACTOR:g} x order_tol = {CHECK_FACTOR * tol:g}: "
            "pass a higher order for it (order= with one value per cylinder)",
            RuntimeWarning,
            stacklevel=3,
        )
