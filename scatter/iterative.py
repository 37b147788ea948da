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
N^3)``). Adjoint solves (the gradients of :mod:`scatter.gradients`) run GMRES on the conjugate
transposed operator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy import special
from scipy.sparse.linalg import LinearOperator, gmres

from .cylinders import Cylinders
from .medium import Medium
from .multiple import ScatteringSystem, translation_matrix, unknowns
from .tmatrix import t_matrix

__all__ = ["IterativeSystem", "GMRESError", "iterative_solve", "DEFAULT_RTOL"]

#: GMRES's relative residual ``||r|| / ||rhs||`` by default: coefficients agree with the dense LU to ~1e-9.
DEFAULT_RTOL = 1e-11
DEFAULT_RESTART = 200
DEFAULT_MAXITER = 2000  # restart cycles (scipy's meaning), not iterations
#: Cylinders per preconditioner box (blocks of ~1,900 unknowns at order 7). Larger boxes cut the
#: iterations at O(M box N^2) memory: a 1,000-cylinder lattice at order 7 took 324 iterations with
#: boxes of 64 (0.52 GB), 180 with 128 (0.78 GB) and 103 with 256 (1.59 GB).
DEFAULT_BOX = 128


class GMRESError(RuntimeError):
    """GMRES did not reach its tolerance."""


@dataclass
class IterativeSystem(ScatteringSystem):
    """A multiple-scattering problem solved by GMRES (internal; the public face is :class:`scatter.Solution`).

    ``lu`` and ``translation_waves`` are None: the translations are recomputed on the fly from
    ``h01`` (M, M, 2), ``H_0, H_1`` of ``k |c_j - c_l|``.
    """

    method = "iterative"  # (a class attribute, not a field)
    h01: np.ndarray = None
    blocks: list = None  # (compact indices, LU factors) of each preconditioner box
    rtol: float = DEFAULT_RTOL
    restart: int = DEFAULT_RESTART
    maxiter: int = DEFAULT_MAXITER
    iterations: dict = None  # GMRES iterations of the "solve" and of each "adjoint" solve
    residuals: dict = None  # their final relative residuals ||rhs - A x|| / ||rhs||

    def _translate(self, padded: np.ndarray, adjoint: bool = False) -> np.ndarray:
        from ._translation_kernels import translate

        return translate(self.cylinders.centers, self.h01, self.k, self.nmax, np.ascontiguousarray(padded), adjoint)

    def _operator(self, adjoint: bool) -> LinearOperator:
        scale = self.tm.hankel_scale.ravel()[self.flat]
        dt = (self.tm.hankel_scale * self.tm.t).ravel()[self.flat]
        u = self.flat.size

        def forward(x):  # x - D T S D^-1 x
            return x - dt * self._translate(self.padded(x.ravel() / scale)).ravel()[self.flat]

        def backward(y):  # y - D^-1 S^H (D T)^H y
            return y - self._translate(self.padded(np.conj(dt) * y.ravel()), adjoint=True).ravel()[self.flat] / scale

        return LinearOperator((u, u), matvec=backward if adjoint else forward, dtype=complex)

    def _preconditioned(self, adjoint: bool) -> tuple[LinearOperator, callable]:
        """``A P^-1`` (or ``A^H P^-H``) and ``P^-1`` (``P^-H``): right preconditioning by the boxes."""
        op = self._operator(adjoint)
        blocks = self.blocks or []

        def inverse(v):
            v = v.ravel()
            out = v.copy()
            for idx, lu in blocks:
                out[idx] = sla.lu_solve(lu, v[idx], trans=2 if adjoint else 0, check_finite=False)
            return out

        u = self.flat.size
        return LinearOperator((u, u), matvec=lambda y: op.matvec(inverse(y)), dtype=complex), inverse

    def _gmres(self, rhs: np.ndarray, adjoint: bool, name: str) -> np.ndarray:
        op = self._operator(adjoint)
        pre, inverse = self._preconditioned(adjoint)
        count = [0]

        def callback(_):
            count[0] += 1

        norm = float(np.linalg.norm(rhs))
        if norm == 0.0:
            self.iterations[name], self.residuals[name] = 0, 0.0
            return np.zeros_like(rhs)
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
        scale = self.tm.hankel_scale.ravel()[self.flat]
        name = f"adjoint {sum(k.startswith('adjoint') for k in self.iterations) + 1}"
        lam_bal = self._gmres(g.ravel()[self.flat] / scale, True, name)
        return self.padded(scale * lam_bal)

    def translation_gradient(self, mu: np.ndarray) -> np.ndarray:
        """``sum_l G_{jl} - sum_l G_{lj}`` (M, 2) complex (see :mod:`scatter.gradients`), on the fly."""
        from numba import get_num_threads

        from ._translation_kernels import translation_gradient

        m = len(self.cylinders)
        chunks = max(1, min(m, 4 * get_num_threads()))  # a few blocks per thread balance the load
        mu = np.ascontiguousarray(mu)
        return translation_gradient(self.cylinders.centers, self.h01, self.k, self.nmax, mu, self.scattered, chunks)


def _pair_hankels(centers: np.ndarray, k: float) -> np.ndarray:
    """(M, M, 2) ``H_0, H_1`` of ``k |c_j - c_l|`` (Cephes via scipy; the diagonal left at 0)."""
    m = len(centers)
    out = np.zeros((m, m, 2), dtype=np.complex128)
    i, j = np.triu_indices(m, 1)
    z = k * np.hypot(*(centers[i] - centers[j]).T)
    h0 = special.j0(z) + 1j * special.y0(z)
    h1 = special.j1(z) + 1j * special.y1(z)
    out[i, j, 0] = out[j, i, 0] = h0
    out[i, j, 1] = out[j, i, 1] = h1
    return out


def _translations_finite(centers: np.ndarray, k: float, nmax: int) -> bool:
    """Whether ``H_q(k d)`` stays finite up to ``q = 2 nmax + 1`` at the closest pair (where the
    recurrence grows fastest): the dense assembly's overflow check, without the matrix."""
    from .bessel import hankel_orders

    if len(centers) < 2:
        return True
    from scipy.spatial import cKDTree

    d, _ = cKDTree(centers).query(centers, k=2)
    return bool(np.isfinite(hankel_orders(np.array([k * d[:, 1].min()]), 2 * nmax + 1)).all())


def _boxes(centers: np.ndarray, box: int) -> list[np.ndarray]:
    """Indices of the cylinders of each box: ``ceil(M / box)`` boxes of nearly equal size (at most
    ``box``), by splitting the centres across their longer extent, recursively, each part taking its
    share of the boxes (a k-d tree with unequal splits: collinear or clustered layouts get boxes of
    the asked size too, and no box is much smaller than it must be: larger boxes, fewer iterations)."""
    out, todo = [], [(np.arange(len(centers)), -(-len(centers) // box))]
    while todo:
        idx, count = todo.pop()
        if count <= 1:
            out.append(idx)
            continue
        pts = centers[idx]
        axis = int(np.argmax(np.ptp(pts, axis=0)))
        order = idx[np.argsort(pts[:, axis], kind="stable")]
        left = count // 2
        cut = int(round(len(order) * left / count))
        todo += [(order[:cut], left), (order[cut:], count - left)]
    return sorted(out, key=lambda i: int(i.min()))


def _box_blocks(centers, k, tm, active, flat, box: int) -> list:
    """Per box: the compact indices of its unknowns and the LU of the balanced matrix of the
    interactions within it, ``I - (D T)_B S_BB D_B^-1`` (the assembly of :mod:`scatter.multiple`)."""
    nmax = (active.shape[1] - 1) // 2
    width = 2 * nmax + 1
    position = np.full(active.size, -1)
    position[flat] = np.arange(flat.size)
    scale_all = tm.hankel_scale.ravel()
    dt_all = (tm.hankel_scale * tm.t).ravel()
    blocks = []
    for idx in _boxes(centers, box):
        padded = (idx[:, None] * width + np.arange(width)[None, :]).ravel()
        keep = active.ravel()[padded]
        padded = padded[keep]
        _, kmat = translation_matrix(centers[idx], k, nmax, keep)
        # Fortran order: lu_factor then factorizes in place instead of copying
        amat = np.asfortranarray(-dt_all[padded][:, None] * kmat / scale_all[padded][None, :])
        del kmat
        amat[np.diag_indices_from(amat)] += 1.0
        blocks.append((position[padded], sla.lu_factor(amat, overwrite_a=True, check_finite=False)))
    return blocks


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
    box: int = DEFAULT_BOX,
) -> IterativeSystem:
    """Assemble the balanced system's pieces for ``orders`` (M,) and solve it by GMRES, preconditioned
    by exact solves within spatial boxes of about ``box`` cylinders (1: the single-cylinder blocks only)."""
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ValueError(f"the GMRES tolerance rtol must lie in (0, 1); got {rtol}")
    for name, value in (("restart", restart), ("maxiter", maxiter), ("box", box)):
        if int(value) < 1:
            raise ValueError(f"GMRES {name} must be a positive integer; got {value}")
    start = time.perf_counter()
    nmax = int(orders.max())
    tm = t_matrix(cylinders, medium, k, orders)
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
    system = IterativeSystem(
        cylinders=cylinders,
        source=source,
        medium=medium,
        frequency=frequency,
        k=k,
        orders=orders,
        tm=tm,
        active=active,
        flat=flat,
        translation_waves=None,
        lu=None,
        incident=np.where(active, a, 0.0),
        scattered=None,
        exciting=None,
        h01=_pair_hankels(cylinders.centers, k),
        blocks=_box_blocks(cylinders.centers, k, tm, active, flat, int(box)) if int(box) > 1 else [],
        rtol=float(rtol),
        restart=int(restart),
        maxiter=int(maxiter),
        iterations={},
        residuals={},
    )
    assembled = time.perf_counter()
    a_c = a.ravel()[flat]
    x = system._gmres(dt * a_c, False, "solve")
    b = system.padded(x / scale)
    system.scattered = b
    system.exciting = system.incident + system._translate(b)
    system.exciting = np.where(active, system.exciting, 0.0)
    system.timings = {"assembly": assembled - start, "solve": time.perf_counter() - assembled}
    return system
