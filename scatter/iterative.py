"""The multiple-scattering system solved by GMRES with a matrix-free product: large arrays without
a dense matrix.

The same balanced Foldy-Lax system as :mod:`scatter.multiple`, ``(I - D T S D^-1) x = D T a`` with
``x = D b``, ``D = diag |H_n(k a_j)|``, is solved by restarted GMRES (Saad & Schultz, SIAM J. Sci.
Stat. Comput. 7 (1986); ``scipy.sparse.linalg.gmres``). Its diagonal blocks are the identity:
multiplying by the single-cylinder T-matrices is already the block-Jacobi preconditioner, so GMRES
sees the interactions only. For dense arrays the near interactions converge slowly (a lattice of
spacing 1 m at 1 kHz took 1,540 iterations at M = 300; 71 with boxes of 75), so the preconditioner also solves each
spatial box of about ``box`` cylinders exactly (``P`` = the balanced matrix restricted to the
interactions within each box, LU-factorized box by box: ``O(M box N^2)`` memory, boxes from a k-d
split so that none holds more than ``box``; right-preconditioned,
so the residual GMRES minimizes is the true one). The product ``S b`` is computed on the fly by a compiled kernel
(:mod:`scatter._translation_kernels`): memory ``O(M^2)`` for ``H_0, H_1`` of each pair plus
``O(M N)`` vectors, against ``O(M^2 N^2)`` for the dense matrix, and no factorization (``O(M^3
N^3)``); or, from :data:`FMM_MIN_CYLINDERS` cylinders (``product="auto"``), by the fast multipole
method (:mod:`scatter._fmm`: ``O(M)`` work and memory per product, its orders estimated for ``rtol``; at M =
10,000, order 12, one product on one thread 0.53 s against 33.9 s direct,
benchmarks/results/fmm.txt). Adjoint solves (the gradients of :mod:`scatter.gradients`) run GMRES
on the conjugate transposed operator. With a coarse level (below) the boxes change no iteration
count (:data:`BOX_UNKNOWNS`), so ``box="auto"`` takes none there.

Long-range coupling in the strongly scattering orders makes the iterations grow with the array (a
lattice of rigid cylinders, r = 0.3 m at spacing 1 m and 1 kHz, order 7, boxes of 64: 23, 91 and 324
iterations at M = 100, 300 and 1,000). A coarse level removes most of it: the balanced matrix
restricted to the orders ``|n| <= p`` of every cylinder, ``A_c = R A R^T``, is factorized once, and
the preconditioner is the two-level multiplicative one ``P^-1 = B^-1 + R^T A_c^-1 R (I - A B^-1)``
(``B``: the boxes; the coarse correction of two-grid and deflation methods, "A-DEF2" in Tang,
Nabben, Vuik & Erlangga, J. Sci. Comput. 39 (2009) 340), which costs one more product per iteration,
restricted to the coarse orders (with the direct product a fraction ``(2 p + 1) / W`` of a full
one's multiply-adds, and only the waves of orders up to ``nmax + p``; with the FMM only its near
field and its cylinder-to-box step shrink, the box expansions cost what a full product's do). ``p`` (automatic) is the highest order that
scatters strongly, ``max_j |T_{j,p}| >= COARSE_T``: the orders above it scatter weakly and their
interactions converge in few iterations. On the lattice (p = 2): 10, 14 and 23 iterations at M =
100, 300 and 1,000, and 41 at 3,000 (its coarse level hierarchical, below).

Up to ``COARSE_MAX_UNKNOWNS`` coarse unknowns ``A_c`` is factorized densely; beyond, where its LU
would hold ``16 U_c^2`` bytes (3.6 GB for the lattice at M = 3,000), hierarchically
(:mod:`scatter._hodlr`: the interactions between the halves of the array, recursively, compressed to
``COARSE_HODLR_TOL``), which keeps the order ``p`` and so the iteration count: an approximate
inverse of ``A_c`` is still a fixed linear operator, and GMRES converges to the same ``rtol``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
import scipy.linalg as sla
from scipy.sparse.linalg import LinearOperator, gmres

from common.progress import progress_bar

from ._fmm import FMMProduct
from ._translation_kernels import DirectProduct
from .cylinders import Cylinders
from .medium import Medium
from .multiple import DenseLU, translation_matrix
from .system import System, prepare

if TYPE_CHECKING:
    from ._hodlr import HODLR

__all__ = [
    "IterativeSystem",
    "CoarseLevel",
    "GMRESError",
    "TranslationProduct",
    "iterative_solve",
    "DEFAULT_RTOL",
    "BOX_UNKNOWNS",
    "PRODUCTS",
    "FMM_MIN_CYLINDERS",
]

#: GMRES's relative residual ``||r|| / ||rhs||`` by default: coefficients agree with the dense LU to ~1e-9.
DEFAULT_RTOL = 1e-11
DEFAULT_RESTART = 200
DEFAULT_MAXITER = 2000  # restart cycles (scipy's meaning), not iterations
#: Unknowns per preconditioner box when ``box="auto"`` (the default) and there is no coarse level:
#: ``round(BOX_UNKNOWNS / W)`` cylinders of mean width ``W = 2 N + 1``. Without a coarse level the
#: boxes cut the iterations (a 1,000-cylinder lattice at order 7: 324, 180 and 103 with boxes of 64,
#: 128 and 256, at 0.52, 0.78 and 1.59 GB); with one they change nothing, so ``"auto"`` takes none
#: there (single cylinders: the T-matrices alone). Measured once each (2026-12-21, the FMM product):
#: the lattice at M = 1,000, order 7, 23 / 24 iterations (solve / adjoint) with boxes of 64 and
#: without; at M = 3,000, order 12, 41 / 43 with 960, 480, 240 unknowns per box and without (70, 58,
#: 55 and 50 s with the gradient); a mixed layout of 1,000 (tests/test_iterative.py's, orders 6-17)
#: 7 / 7 with 960, 240 and without; a nearly touching lattice (gap 0.05 m, M = 400, order 40, the
#: direct product) 16 / 16-17. All by hand, not kept.
BOX_UNKNOWNS = 960
DEFAULT_BOX = "auto"
#: The coarse level holds every order ``n`` with ``max_j |T_{j n}| >=`` this (the lattice above:
#: ``|T_n|`` = 0.65, 0.32, 0.17, 0.012 for n = 0..3, so p = 2; p = 1 left its 180 iterations at 182).
COARSE_T = 0.05
#: The most padded unknowns, ``M (2 p + 1)``, of a coarse level factorized densely; above it the
#: level is factorized hierarchically (:mod:`scatter._hodlr`), its order kept. Measured once each by
#: hand on the lattice at order 12 (p = 2; 2026-12-21, no boxes, the FMM product from 500), solve + gradient:
#: M = 1,000 (5,000 coarse unknowns) 12.8 s dense against 9.2 s hierarchical (the same 23 / 24
#: iterations), M = 500 5.4 against 4.6 s, M = 400 (2,000) 2.2 s dense against 2.6 s with one
#: iteration more.
COARSE_MAX_UNKNOWNS = 2000
#: The hierarchical coarse level's relative accuracy per compressed block, and cylinders per leaf
#: (the M = 1,000 lattice took 23 iterations with 1e-3, 1e-4 and 1e-6, as with the dense LU; at
#: M = 3,000, 41 with 1e-3 and 1e-6, the factors 385 against 567 MB).
COARSE_HODLR_TOL = 1e-3
COARSE_HODLR_LEAF = 128
#: ``product="auto"`` takes the fast multipole product (:data:`PRODUCTS`) from this many cylinders,
#: where the two were measured level on the lattice of docs/scatter.md, and the direct one below.
FMM_MIN_CYLINDERS = 500
#: ``progress=None`` shows the GMRES iterations from this many cylinders (the lattice at M = 3,000:
#: 38-54 s with the gradient; at 10,000, 6 minutes: benchmarks/results/designer.txt).
PROGRESS_MIN_CYLINDERS = 3000


class GMRESError(RuntimeError):
    """GMRES did not reach its tolerance."""


class TranslationProduct(Protocol):
    """What the iterative solver asks of a translation product: ``S x`` with ``(S_{jl})_{nm} =
    h_{m-n}(c_j - c_l)`` (zero blocks ``j = l``; Martin 2006, eq. 4.53) without the matrix.

    A product is built as ``cls(centers (M, 2), radii (M,), k, nmax, tol)`` once per layout and
    wavenumber (``tol``: the relative accuracy it may trade for speed, the GMRES tolerance; ``nmax``:
    the highest order of the vectors) and raises ``ValueError`` where it cannot meet ``tol``;
    :data:`PRODUCTS` names them.

    - ``apply(x, adjoint=False, low=None)``: ``S x`` (or ``S^H x``) for padded ``x`` (M, 2 nmax + 1)
      whose orders above ``low`` (default ``nmax``) are zero, padded like ``x``;
    - ``translation_gradient(mu, b)``: the centre gradient's translation term (M, 2) complex,
      ``sum_l G_{jl} - sum_l G_{lj}`` (:meth:`scatter.system.System.translation_gradient`) for
      ``mu`` and the scattered coefficients ``b``, both padded;
    - ``pair_hankels(rows=None, cols=None)``: (len(rows), len(cols), 2) ``H_0, H_1`` of
      ``k |c_rows - c_cols|``, zero for a cylinder with itself (None: every cylinder), from which the
      preconditioner's coarse level assembles its own translations.
    """

    def apply(self, x: np.ndarray, adjoint: bool = False, low: int | None = None) -> np.ndarray: ...

    def translation_gradient(self, mu: np.ndarray, b: np.ndarray) -> np.ndarray: ...

    def pair_hankels(self, rows: np.ndarray | None = None, cols: np.ndarray | None = None) -> np.ndarray: ...


#: The translation products by name (:class:`TranslationProduct`): every pair summed directly
#: (``O(M^2 N^2)`` per product, an ``M x M`` table of ``H_0, H_1``) or by the fast multipole method
#: (:mod:`scatter._fmm`, ``O(M)``, no ``M x M`` table, its orders estimated for the GMRES tolerance);
#: ``product="auto"`` takes the FMM from :data:`FMM_MIN_CYLINDERS` cylinders. A new product is one
#: more class with the three methods of :class:`TranslationProduct`, registered here.
PRODUCTS: dict[str, type[TranslationProduct]] = {"direct": DirectProduct, "fmm": FMMProduct}


@dataclass(frozen=True)
class CoarseLevel:
    """The coarse level of the preconditioner: the orders ``|n| <= order`` of every cylinder.

    Attributes:
        order: ``p``; unknowns: their compact indices (U_c,); factor: the factorization of ``A_c``,
        its dense LU (:class:`scatter.multiple.DenseLU`) or its hierarchical one
        (:class:`scatter._hodlr.HODLR`), each with ``solve(r, adjoint)``.
    """

    order: int
    unknowns: np.ndarray
    factor: DenseLU | HODLR

    def solve(self, r: np.ndarray, adjoint: bool) -> np.ndarray:
        """``A_c^-1 r`` (or ``A_c^-H r``)."""
        return self.factor.solve(r, adjoint)


@dataclass(kw_only=True, eq=False)
class IterativeSystem(System):
    """A multiple-scattering problem solved by GMRES (a :class:`scatter.system.System`; the public
    face is :class:`scatter.Solution`): the translations are applied on the fly by ``product``
    (:data:`PRODUCTS`), no M x M matrix is stored.

    Attributes:
        product: the :class:`TranslationProduct`; blocks: (compact indices, :class:`scatter.multiple.DenseLU`)
        of each preconditioner box; coarse: the :class:`CoarseLevel`, or None; rtol, restart,
        maxiter: GMRES's settings; progress: a progress bar of each GMRES solve's iterations.
    """

    method = "iterative"  # (a class attribute, not a field)
    product: TranslationProduct
    blocks: list
    coarse: CoarseLevel | None
    rtol: float = DEFAULT_RTOL
    restart: int = DEFAULT_RESTART
    maxiter: int = DEFAULT_MAXITER
    progress: bool = False

    def _operator(self, adjoint: bool, low: int | None = None) -> LinearOperator:
        """``A`` (or ``A^H``); ``low``: the highest order the vectors it is applied to hold."""
        problem, product = self.problem, self.product
        scale = problem.scale
        u = self.flat.size

        def forward(x):  # x - D T S D^-1 x
            return x - problem.apply_dt(product.apply(self.padded(x.ravel() / scale), low=low).ravel()[self.flat])

        # (D T)^H of a shape mixes its orders: the vector S^H sees is no longer confined to ``low``
        low_back = None if problem.full_blocks else low

        def backward(y):  # y - D^-1 S^H (D T)^H y
            kick = product.apply(self.padded(problem.apply_dt(y.ravel(), adjoint=True)), adjoint=True, low=low_back)
            return y - kick.ravel()[self.flat] / scale

        return LinearOperator((u, u), matvec=backward if adjoint else forward, dtype=complex)

    def _preconditioned(self, adjoint: bool) -> tuple[LinearOperator, callable]:
        """``A P^-1`` and ``P^-1``: right preconditioning by the boxes and, where there is one, the
        coarse level (module docstring); for ``adjoint``, the same construction for ``A^H`` (the boxes'
        and the coarse level's LU solved transposed-conjugate, ``B^-H + R^T A_c^-H R (I - A^H B^-H)``,
        which is not ``P^-H`` but has the spectrum of ``P^-1 A`` (it is A-DEF2 of ``A^H``))."""
        op = self._operator(adjoint)
        blocks = self.blocks
        u = self.flat.size

        def boxes(v):
            v = v.ravel()
            out = v.copy()
            for idx, lu in blocks:
                out[idx] = lu.solve(v[idx], adjoint)
            return out

        if self.coarse is None:
            return LinearOperator((u, u), matvec=lambda y: op.matvec(boxes(y)), dtype=complex), boxes
        coarse = self.coarse
        low = self._operator(adjoint, low=coarse.order)

        def correction(r):  # R^T A_c^-1 R r
            out = np.zeros_like(r)
            out[coarse.unknowns] = coarse.solve(r[coarse.unknowns], adjoint)
            return out

        def product(y):  # A P^-1 y = A B^-1 y + A z, z = R^T A_c^-1 R (y - A B^-1 y): z holds low orders only
            y = y.ravel()
            ab = op.matvec(boxes(y))
            return ab + low.matvec(correction(y - ab))

        def inverse(y):
            y = y.ravel()
            b = boxes(y)
            return b + correction(y - op.matvec(b))

        return LinearOperator((u, u), matvec=product, dtype=complex), inverse

    def _gmres(self, rhs: np.ndarray, adjoint: bool, name: str) -> np.ndarray:
        op = self._operator(adjoint)
        pre, inverse = self._preconditioned(adjoint)
        count = [0]
        norm = float(np.linalg.norm(rhs))
        if norm == 0.0:
            self.iterations[name], self.residuals[name] = 0, 0.0
            return np.zeros_like(rhs)
        bar = progress_bar(self.progress, None, f"GMRES {name} ({len(self.cylinders)} cylinders)", leave=False)

        def callback(pr_norm):
            count[0] += 1
            bar.update()
            bar.set_postfix(residual=f"{float(pr_norm):.1e}", rtol=f"{self.rtol:.0e}")

        try:
            y, info = gmres(
                pre,
                rhs,
                rtol=self.rtol,
                atol=0.0,
                restart=min(self.restart, rhs.size),
                maxiter=self.maxiter,
                callback=callback,
                callback_type="pr_norm",
            )
        finally:
            bar.close()
        x = inverse(y)
        residual = float(np.linalg.norm(rhs - op.matvec(x)) / norm)
        self.iterations[name], self.residuals[name] = count[0], residual
        if info != 0 or not np.isfinite(residual) or residual > 10 * self.rtol:
            raise GMRESError(
                f"GMRES did not reach its tolerance rtol = {self.rtol:g} for the {name} of M = {len(self.cylinders)} "
                f"cylinders ({self.flat.size} unknowns): relative residual {residual:.3g} after {count[0]} iterations "
                f"(restart {min(self.restart, rhs.size)}, maxiter {self.maxiter} restart cycles); raise maxiter, restart "
                "or rtol, or use the dense solver (method='tmatrix')"
            )
        return x

    def adjoint(self, g: np.ndarray) -> np.ndarray:
        """Solve ``(I - T S)^H lam = g`` for padded ``g`` by GMRES; returns padded ``lam``."""
        scale = self.problem.scale
        name = f"adjoint {sum(k.startswith('adjoint') for k in self.iterations) + 1}"
        lam_bal = self._gmres(g.ravel()[self.flat] / scale, True, name)
        return self.padded(scale * lam_bal)

    def translation_gradient(self, mu: np.ndarray) -> np.ndarray:
        """``sum_l G_{jl} - sum_l G_{lj}`` (M, 2) complex (see :mod:`scatter.gradients`), by the product."""
        return self.product.translation_gradient(np.ascontiguousarray(mu), self.scattered)


def _boxes(centers: np.ndarray, box: int) -> list[np.ndarray]:
    """Indices of the cylinders of each box: ``ceil(M / box)`` boxes of nearly equal size (at most
    ``box``), by splitting the centres across their longer extent, recursively, each part taking its
    share of the boxes (a k-d tree with unequal splits: collinear or clustered layouts get boxes of
    the asked size too, and no box is much smaller than it must be: larger boxes, fewer iterations)."""
    from ._hodlr import split_across

    out, todo = [], [(np.arange(len(centers)), -(-len(centers) // box))]
    while todo:
        idx, count = todo.pop()
        if count <= 1:
            out.append(idx)
            continue
        left = count // 2
        first, second = split_across(centers, idx, int(round(len(idx) * left / count)))
        todo += [(first, left), (second, count - left)]
    return sorted(out, key=lambda i: int(i.min()))


def _box_size(box, orders: np.ndarray, coarse: bool = False) -> int:
    """Cylinders per preconditioner box: ``box`` itself, or for ``"auto"`` 1 (no boxes) where there
    is a coarse level and otherwise about :data:`BOX_UNKNOWNS` unknowns' worth at the orders' mean
    width (at least 1)."""
    if isinstance(box, str):
        if box != "auto":
            raise ValueError(f"box must be 'auto' or a positive number of cylinders; got {box!r}")
        if coarse:
            return 1
        return max(1, int(round(BOX_UNKNOWNS / float(np.mean(2 * np.asarray(orders) + 1)))))
    if isinstance(box, bool) or not isinstance(box, (int, np.integer)):
        raise ValueError(f"box must be 'auto' or a positive number of cylinders; got {box!r}")
    return int(box)


def _compact_positions(size: int, flat: np.ndarray) -> np.ndarray:
    """(size,) the compact index of each padded unknown (-1 where it is not one)."""
    position = np.full(size, -1)
    position[flat] = np.arange(flat.size)
    return position


def _dt_rows(tm, padded: np.ndarray, mat: np.ndarray) -> np.ndarray:
    """``(D T)_PP mat`` in place for the padded unknowns ``P = padded`` (rows of ``mat``): a row scaling
    for circles; for shapes each one's full block ``D_j T_j`` restricted to its unknowns in ``P``
    (within a box, all of them: exact; on a coarse level, its low orders: the coarse block of T, a
    preconditioner's approximation)."""
    if tm.blocks is None:
        mat *= (tm.hankel_scale * tm.t).ravel()[padded][:, None]
        return mat
    width = tm.blocks.shape[1]
    owner, order = padded // width, padded % width
    for j in np.unique(owner):
        rows = np.flatnonzero(owner == j)
        sub = order[rows]
        block = tm.hankel_scale[j, sub, None] * tm.blocks[j][np.ix_(sub, sub)]
        mat[rows] = block @ mat[rows]
    return mat


def _balanced_lu(smat: np.ndarray, padded: np.ndarray, tm) -> DenseLU:
    """The LU of the balanced matrix ``I - (D T) S D^-1`` of the translations ``smat`` between the
    padded unknowns ``padded`` (the assembly of :mod:`scatter.multiple`), balanced and factorized in
    place in Fortran order (``smat`` is copied only if it is not Fortran-ordered)."""
    amat = _dt_rows(tm, padded, np.asfortranarray(smat))
    np.negative(amat, out=amat)
    amat /= tm.hankel_scale.ravel()[padded][None, :]
    amat[np.diag_indices_from(amat)] += 1.0
    return DenseLU(*sla.lu_factor(amat, overwrite_a=True, check_finite=False))


def _box_blocks(centers, k, tm, active, flat, box: int) -> list:
    """Per box: the compact indices of its unknowns and the LU of the balanced matrix of the
    interactions within it, ``I - (D T)_B S_BB D_B^-1`` (the assembly of :mod:`scatter.multiple`)."""
    nmax = (active.shape[1] - 1) // 2
    width = 2 * nmax + 1
    position = _compact_positions(active.size, flat)
    blocks = []
    for idx in _boxes(centers, box):
        padded = (idx[:, None] * width + np.arange(width)[None, :]).ravel()
        keep = active.ravel()[padded]
        padded = padded[keep]
        _, kmat = translation_matrix(centers[idx], k, nmax, keep)
        blocks.append((position[padded], _balanced_lu(kmat, padded, tm)))
        del kmat
    return blocks


def _coarse_order(tm, active: np.ndarray, orders: np.ndarray, coarse) -> int | None:
    """The coarse level's order: ``coarse`` itself (an int, at most the highest order), None, or for
    ``"auto"`` the highest order ``n`` with ``max_j |T_{j n}| >= COARSE_T`` (None below order 0)."""
    if coarse is None:
        return None
    nmax = int(orders.max())
    if isinstance(coarse, str):
        if coarse != "auto":
            raise ValueError(f"coarse must be 'auto', None or a non-negative order; got {coarse!r}")
        # |T_{-n}| = |T_n| for a circular cylinder (for a shape: the largest entry of row -n or n);
        # orders above a cylinder's own do not count
        mag = np.abs(tm.t) if tm.blocks is None else np.abs(tm.blocks).max(axis=2)
        mag = np.maximum(mag, mag[:, ::-1])
        strength = np.where(active, mag, 0.0)[:, nmax:].max(axis=0)
        p = int(np.flatnonzero(strength >= COARSE_T).max(initial=-1))
        return None if p < 0 else p
    if isinstance(coarse, bool) or not isinstance(coarse, (int, np.integer)) or coarse < 0:
        raise ValueError(f"coarse must be 'auto', None or a non-negative order; got {coarse!r}")
    return min(int(coarse), nmax)


def _coarse_level(centers, product: TranslationProduct, k, tm, orders, flat, p: int) -> CoarseLevel:
    """The factors of ``A_c = I - (D T S D^-1)`` restricted to the orders ``|n| <= min(p, n_j)`` of
    each cylinder ``j``: up to ``COARSE_MAX_UNKNOWNS`` padded unknowns (``M (2 p + 1)``) its dense LU,
    assembled by :func:`scatter._translation_kernels.coarse_translations` in Fortran order and made
    balanced in place (one ``U_c^2`` array at its peak when every cylinder has order ``p`` or more);
    beyond, its hierarchical factorization (:mod:`scatter._hodlr`, relative accuracy
    ``COARSE_HODLR_TOL`` per block), whose blocks :func:`scatter._translation_kernels.coarse_block`
    generates from the product's ``H_0, H_1`` of each block's pairs: the coarse level is a
    preconditioner, so an approximate inverse serves."""
    from ._translation_kernels import coarse_block, coarse_translations

    m, nmax = len(centers), int(orders.max())
    width = 2 * nmax + 1
    n = np.arange(-p, p + 1)
    keep = (np.abs(n)[None, :] <= orders[:, None]).ravel()  # (M (2p + 1),) padded in the coarse orders
    padded = ((np.arange(m) * width)[:, None] + (nmax + n)[None, :]).ravel()[keep]  # in the full padding
    unknowns = _compact_positions(m * width, flat)[padded]
    if m * (2 * p + 1) <= COARSE_MAX_UNKNOWNS:
        amat = coarse_translations(
            centers, product.pair_hankels(), k, p
        )  # S_c transposed, C order: S_c in Fortran order
        amat = (amat if keep.all() else amat[np.ix_(keep, keep)]).T
        return CoarseLevel(p, unknowns, _balanced_lu(amat, padded, tm))
    from ._hodlr import HODLR

    keep = keep.reshape(m, 2 * p + 1)
    every = bool(keep.all())  # every cylinder holds all the coarse orders: no selection

    def kernel(rows, cols):  # S_c between the coarse unknowns of two sets of cylinders
        out = coarse_block(centers, product.pair_hankels(rows, cols), k, p, rows, cols)
        return out if every else out[np.ix_(keep[rows].ravel(), keep[cols].ravel())]

    # A_c = I + (-(D T)) S_c D^-1 (for shapes: the diagonal of each T, a preconditioner's approximation)
    left = -(tm.hankel_scale * tm.t).ravel()[padded]
    right = 1.0 / tm.hankel_scale.ravel()[padded]
    hodlr = HODLR(centers, keep.sum(axis=1), kernel, left, right, tol=COARSE_HODLR_TOL, leaf=COARSE_HODLR_LEAF)
    return CoarseLevel(p, unknowns, hodlr)


def iterative_solve(
    cylinders: Cylinders,
    source,
    medium: Medium,
    frequency: float,
    k: float,
    orders: np.ndarray,
    rtol: float = DEFAULT_RTOL,
    restart: int = DEFAULT_RESTART,
    maxiter: int = DEFAULT_MAXITER,
    box="auto",
    coarse="auto",
    product="auto",
    progress=None,
) -> IterativeSystem:
    """Assemble the balanced system's pieces for ``orders`` (M,) and solve it by GMRES, preconditioned
    by exact solves within spatial boxes of about ``box`` cylinders (1: the single-cylinder blocks only;
    ``"auto"``: about :data:`BOX_UNKNOWNS` unknowns each)
    and a coarse level of the orders ``|n| <= coarse`` of every cylinder (``"auto"``: the strongly
    scattering orders, module docstring; None: no coarse level), the translations by ``product``
    (:data:`PRODUCTS`; ``"auto"``: the FMM from :data:`FMM_MIN_CYLINDERS` cylinders, its accuracy
    ``rtol``), a progress bar of each GMRES solve's iterations if ``progress`` (None: from
    :data:`PROGRESS_MIN_CYLINDERS` cylinders, where a solve takes tens of seconds or more)."""
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ValueError(f"the GMRES tolerance rtol must lie in (0, 1); got {rtol}")
    chosen = product == "auto"
    if chosen:
        product = "fmm" if len(cylinders) >= FMM_MIN_CYLINDERS else "direct"
    if not (isinstance(product, str) and product in PRODUCTS):
        raise ValueError(f"unknown product {product!r}; valid products are {sorted([*PRODUCTS, 'auto'])}")
    for name, value in (("restart", restart), ("maxiter", maxiter), ("box", _box_size(box, orders))):
        if int(value) < 1:
            raise ValueError(f"GMRES {name} must be a positive integer; got {value}")
    start = time.perf_counter()
    problem = prepare(cylinders, source, medium, frequency, k, orders)
    tm, active, flat, nmax = problem.tm, problem.active, problem.flat, problem.nmax
    p = _coarse_order(tm, active, orders, coarse)
    box = _box_size(box, orders, coarse=p is not None)
    centers = cylinders.centers
    try:
        operator = PRODUCTS[product](centers, cylinders.radii, k, nmax, float(rtol))
    except ValueError as exc:  # a product that cannot meet its tolerance here (the FMM: module docstring)
        if not chosen:
            raise
        warnings.warn(f"{exc}: product='auto' takes the direct product instead", RuntimeWarning, stacklevel=4)
        operator = DirectProduct(centers, cylinders.radii, k, nmax, float(rtol))
    system = IterativeSystem(
        problem=problem,
        product=operator,
        blocks=_box_blocks(centers, k, tm, active, flat, int(box)) if int(box) > 1 else [],
        coarse=None if p is None else _coarse_level(centers, operator, k, tm, orders, flat, p),
        rtol=float(rtol),
        restart=int(restart),
        maxiter=int(maxiter),
        progress=len(cylinders) >= PROGRESS_MIN_CYLINDERS if progress is None else bool(progress),
        iterations={},
        residuals={},
    )
    assembled = time.perf_counter()
    x = system._gmres(problem.apply_dt(problem.incident.ravel()[flat]), False, "solve")
    b = system.padded(x / problem.scale)
    system.scattered = b
    system.exciting = np.where(active, problem.incident + operator.apply(b), 0.0)
    system.timings = {"assembly": assembled - start, "solve": time.perf_counter() - assembled}
    return system
