"""The multiple-scattering system: the problem every frequency-domain solver starts from, and what a
solved system provides to :class:`scatter.Solution`, :mod:`scatter.gradients` and :mod:`scatter.energy`.

The Foldy-Lax equations of :mod:`scatter.multiple`, balanced by ``D = diag |H_n(k a_j)|``,

    (I - D T S D^-1) x = D T a,    x = D b,

are posed once (:func:`prepare`: the T-matrices, the unknowns, the balancing, the check that the
orders stay within double precision, the incident coefficients) and solved by one of
:data:`scatter.SOLVERS`: a builder ``(cylinders, source, medium, frequency, k, orders, **options)
-> System`` (the dense LU of :func:`scatter.multiple.assemble_and_solve`, GMRES of
:func:`scatter.iterative.iterative_solve`). A new solver is one more builder returning a subclass of
:class:`System`; a new matrix-free translation product is one more entry of
:data:`scatter.iterative.PRODUCTS`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar

import numpy as np

from .bessel import hankel_orders
from .boundary_integral import shape_t_matrices
from .cylinders import Cylinders
from .medium import Medium
from .shapes import Shapes
from .sources import Source
from .tmatrix import CylinderTMatrix, t_matrix

__all__ = ["Problem", "System", "check_problem", "prepare", "unknowns"]


def check_problem(cylinders, source, medium, circumscribed: bool = True) -> None:
    """Refuse anything but a :class:`scatter.Cylinders` (or :class:`scatter.Shapes` whose circumscribed
    circles are apart, unless ``circumscribed`` is False: the FDTD needs no re-expansion), a
    :class:`scatter.Source` outside every scatterer and a :class:`scatter.Medium`, naming what was given."""
    if isinstance(cylinders, Shapes):
        if circumscribed:
            cylinders.bounding()  # raises where the circumscribed circles overlap
    elif not isinstance(cylinders, Cylinders):
        raise ValueError(f"cylinders must be a scatter.Cylinders or scatter.Shapes; got {type(cylinders).__name__}")
    if not isinstance(source, Source):
        raise ValueError(
            f"source must provide the scatter.Source protocol (check_outside, singular_points, field, gradient, "
            f"coefficients, coefficient_gradients), as scatter.LineSource and scatter.PlaneWave do; got "
            f"{type(source).__name__}"
        )
    if not isinstance(medium, Medium):
        raise ValueError(f"medium must be a scatter.Medium; got {type(medium).__name__}")
    source.check_outside(cylinders)


def unknowns(orders: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``active`` (M, 2 nmax + 1) bool, the padded entries within each cylinder's order, and ``flat``
    (U,), their indices in the padded ravel: the compact unknowns of every solver."""
    nmax = int(orders.max())
    nn = np.arange(-nmax, nmax + 1)
    active = np.abs(nn)[None, :] <= orders[:, None]
    return active, np.flatnonzero(active.ravel())


@dataclass(frozen=True, eq=False)
class Problem:
    """The balanced multiple-scattering problem of one layout at one frequency, ready to solve.

    Padded arrays are (M, 2 nmax + 1) over orders ``-nmax..nmax`` with zeros outside each cylinder's
    own order; compact vectors hold the U active unknowns in the order of ``flat``.

    Attributes:
        cylinders, source, medium, frequency: the problem; k: its wavenumber (rad/m);
        orders: (M,) int, each cylinder's truncation; tm: the single-cylinder T-matrices;
        active, flat: the unknowns (:func:`unknowns`);
        scale: (U,) ``D = |H_n(k a_j)|`` of each unknown; dt: (U,) ``D T``, the balanced T-matrices
        (their diagonals for shapes, whose full blocks ``apply_dt`` applies);
        incident: the incident coefficients ``a``, padded (zero outside each cylinder's order).
    """

    cylinders: Cylinders
    source: Source
    medium: Medium
    frequency: float
    k: float
    orders: np.ndarray
    tm: CylinderTMatrix
    active: np.ndarray
    flat: np.ndarray
    scale: np.ndarray
    dt: np.ndarray
    incident: np.ndarray

    @property
    def nmax(self) -> int:
        return int(self.orders.max())

    def padded(self, compact: np.ndarray) -> np.ndarray:
        """The padded (M, 2 nmax + 1) array of a compact vector (U,), zero outside the unknowns."""
        out = np.zeros(self.active.shape, dtype=complex)
        out.ravel()[self.flat] = compact
        return out

    @property
    def full_blocks(self) -> bool:
        """Whether the scatterers' T-matrices are full (shapes) rather than diagonal (circles)."""
        return self.tm.blocks is not None

    def apply_dt(self, x: np.ndarray, adjoint: bool = False) -> np.ndarray:
        """``D T x`` (or ``(D T)^H x``) for compact ``x`` of shape (U,) or (U, R): diagonal for circles,
        each shape's block ``D_j T_j`` on its own unknowns for shapes."""
        if not self.full_blocks:
            dt = np.conj(self.dt) if adjoint else self.dt
            return dt * x if x.ndim == 1 else dt[:, None] * x
        stack = self._block_stack
        if stack is not None:  # one width: a batched product
            m, w = stack.shape[:2]
            stack = stack.conj().transpose(0, 2, 1) if adjoint else stack
            return np.matmul(stack, x.reshape(m, w, -1)).reshape(x.shape)
        out = np.empty(x.shape, dtype=complex)
        start = 0
        for block in self.balanced_blocks:
            stop = start + block.shape[0]
            out[start:stop] = (block.conj().T if adjoint else block) @ x[start:stop]
            start = stop
        return out

    @cached_property
    def balanced_blocks(self) -> list[np.ndarray]:
        """Each shape's ``D_j T_j`` restricted to its own orders (full T-matrices only; computed once)."""
        nmax = self.nmax
        out = []
        for j, nj in enumerate(self.orders):
            sl = slice(nmax - nj, nmax + nj + 1)
            out.append(self.tm.hankel_scale[j, sl, None] * self.tm.blocks[j, sl, sl])
        return out

    @cached_property
    def _block_stack(self) -> np.ndarray | None:
        """The blocks stacked (M, W, W) where every shape has the same order, else None."""
        blocks = self.balanced_blocks
        return np.stack(blocks) if len({b.shape[0] for b in blocks}) == 1 else None


def _translations_finite(centers: np.ndarray, k: float, nmax: int) -> bool:
    """Whether ``H_q(k d)`` stays finite up to ``q = 2 nmax + 1`` (the highest order difference of
    the translations) at the closest pair, where the upward recurrence grows fastest (``|H_q|``
    decreases with the distance): the whole translation matrix's check, without the matrix."""
    if len(centers) < 2:
        return True
    from scipy.spatial import cKDTree

    d, _ = cKDTree(centers).query(centers, k=2)
    return bool(np.isfinite(hankel_orders(np.array([k * d[:, 1].min()]), 2 * nmax + 1)).all())


def prepare(cylinders: Cylinders, source, medium: Medium, frequency: float, k: float, orders: np.ndarray) -> Problem:
    """The prologue every solver shares: the T-matrices for ``orders`` (M,), the unknowns, the
    balancing ``D`` and ``D T``, the overflow check, and the incident coefficients.

    Raises:
        ValueError: where ``D``, ``D T`` or the translations ``H_q(k |c_j - c_l|)`` overflow double
            precision at these orders (high orders on small radii or close pairs).
    """
    nmax = int(orders.max())
    tm = (
        shape_t_matrices(cylinders, medium, k, orders)
        if isinstance(cylinders, Shapes)
        else t_matrix(cylinders, medium, k, orders)
    )
    active, flat = unknowns(orders)
    scale = tm.hankel_scale.ravel()[flat]
    dt = (tm.hankel_scale * tm.t).ravel()[flat]
    if (
        not np.isfinite(dt).all()
        or not np.isfinite(scale).all()
        or not _translations_finite(cylinders.centers, k, nmax)
    ):
        raise ValueError(
            f"the multipole orders {orders.tolist()} overflow double precision for these radii and "
            "distances; use a lower order"
        )
    a = source.coefficients(cylinders.centers, k, nmax)
    return Problem(
        cylinders, source, medium, frequency, k, orders, tm, active, flat, scale, dt, np.where(active, a, 0.0)
    )


def _of_problem(name: str, doc: str) -> property:
    return property(lambda self: getattr(self.problem, name), doc=doc)


@dataclass(kw_only=True, eq=False)
class System(ABC):
    """A solved multiple-scattering system: what every frequency-domain solver provides (internal;
    the public face is :class:`scatter.Solution`).

    A solver's builder returns one (:data:`scatter.SOLVERS`); :class:`scatter.Solution`,
    :mod:`scatter.gradients`, :mod:`scatter.energy`, :mod:`scatter.truncation` and
    :mod:`scatter.design` read only what is declared here.

    Attributes:
        method: the solver's name (a class attribute: ``"tmatrix"``, ``"iterative"``).
        problem: the :class:`Problem` solved; its ``cylinders``, ``source``, ``medium``,
            ``frequency``, ``k``, ``orders``, ``nmax``, ``tm``, ``active``, ``flat`` and ``incident``
            (padded ``a``) are read through the system.
        scattered: ``b``, padded, the solution of ``(I - T S) b = T a``.
        exciting: ``e = a + S b``, padded: the field exciting each cylinder.
        timings: wall seconds of ``"assembly"`` (the prologue and the solver's own set-up) and ``"solve"``.
        iterations, residuals: an iterative solver's record, the iterations (and final relative
            residuals ``||rhs - A x|| / ||rhs||``) of its ``"solve"`` and of each ``"adjoint N"``;
            None for a direct solver.
    """

    method: ClassVar[str]
    problem: Problem
    scattered: np.ndarray | None = None
    exciting: np.ndarray | None = None
    timings: dict = field(default_factory=dict)
    iterations: dict | None = None
    residuals: dict | None = None

    cylinders = _of_problem("cylinders", "The scatterers.")
    source = _of_problem("source", "The incident field.")
    medium = _of_problem("medium", "The background fluid.")
    frequency = _of_problem("frequency", "In Hz.")
    k = _of_problem("k", "The background wavenumber, rad/m.")
    orders = _of_problem("orders", "(M,) int, each cylinder's truncation order.")
    nmax = _of_problem("nmax", "The highest order.")
    tm = _of_problem("tm", "The single-cylinder T-matrices (:class:`scatter.tmatrix.CylinderTMatrix`).")
    active = _of_problem("active", "(M, 2 nmax + 1) bool: the padded entries that are unknowns.")
    flat = _of_problem("flat", "(U,) the unknowns' indices in the padded ravel.")
    incident = _of_problem("incident", "The incident coefficients ``a``, padded.")

    def padded(self, compact: np.ndarray) -> np.ndarray:
        """The padded array of a compact vector (U,)."""
        return self.problem.padded(compact)

    @abstractmethod
    def adjoint(self, g: np.ndarray) -> np.ndarray:
        """Solve ``(I - T S)^H lam = g`` for padded ``g``; returns padded ``lam`` (the adjoint solve
        of :mod:`scatter.gradients`, reusing the solver's factorization or preconditioner)."""

    @abstractmethod
    def translation_gradient(self, mu: np.ndarray) -> np.ndarray:
        """``sum_l G_{jl} - sum_l G_{lj}`` (M, 2) complex, the translation term of the centre
        gradient: ``G_{jl} = sum_q C_{jl,q} grad h_q(c_j - c_l)``, ``C_{jl,q} = sum_n mu_{jn} b_{l,n+q}``
        (:mod:`scatter.gradients`)."""
