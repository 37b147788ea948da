"""The dense solver of the multiple-scattering system: assemble, balance, factorize, solve.

The field scattered by cylinder ``j`` is ``u_j = sum_n b_{jn} h_n(x - c_j)``; the field exciting it
is the incident field plus every other cylinder's, re-expanded about ``c_j`` by Graf's theorem:

    e_j = a_j + sum_{l != j} S_{jl} b_l,    (S_{jl})_{nm} = h_{m-n}(c_j - c_l),
    b_j = T_j e_j                            (Martin 2006, eq. 4.53; Foldy-Lax equations).

So ``(I - T S) b = T a``. The coefficients of high orders scale like ``J_n(ka)/H_n(ka)`` and would
make this system badly scaled; we solve for the surface amplitudes ``x = D b`` with
``D = diag |H_n(k a_j)|`` instead, ``(I - D T S D^-1) x = D T a``, whose entries stay bounded as the
order grows (:func:`scatter.system.prepare`, shared with the iterative solver). The LU factorization
is kept for the adjoint solves of :mod:`scatter.gradients`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from .bessel import outgoing_waves
from .cylinders import Cylinders
from .medium import Medium
from .system import System, prepare

__all__ = ["DenseSystem", "DenseLU", "assemble_and_solve"]


class DenseLU(NamedTuple):
    """The LU factors ``(lu, piv)`` of a dense matrix ``A`` (scipy's ``lu_factor``), and their solves."""

    lu: np.ndarray
    piv: np.ndarray

    def solve(self, r: np.ndarray, adjoint: bool = False) -> np.ndarray:
        """``A^-1 r`` (or ``A^-H r``)."""
        return sla.lu_solve(self, r, trans=2 if adjoint else 0, check_finite=False)


@dataclass(kw_only=True, eq=False)
class DenseSystem(System):
    """A multiple-scattering problem solved by the dense LU of its balanced matrix (a
    :class:`scatter.system.System`; the public face is :class:`scatter.Solution`).

    Attributes:
        translation_waves: (M, M, 4 nmax + 3) ``h_q(c_j - c_l)``, ``q = -(2nmax+1)..2nmax+1``, 0 on ``j = l``.
        lu: the :class:`DenseLU` of ``I - D T S D^-1``, kept for the adjoint solves.
    """

    method = "tmatrix"  # (a class attribute, not a field)
    translation_waves: np.ndarray
    lu: DenseLU

    def adjoint(self, g: np.ndarray) -> np.ndarray:
        """Solve ``(I - T S)^H lam = g`` for padded ``g``; returns padded ``lam`` (reuses the LU)."""
        scale = self.problem.scale
        return self.padded(scale * self.lu.solve(g.ravel()[self.flat] / scale, adjoint=True))

    def translation_gradient(self, mu: np.ndarray) -> np.ndarray:
        """``sum_l G_{jl} - sum_l G_{lj}`` (M, 2) complex (:meth:`scatter.system.System.translation_gradient`),
        from the stored translation waves."""
        nmax, k = self.nmax, self.k
        width = 2 * nmax + 1
        b2 = np.pad(self.scattered, ((0, 0), (2 * nmax, 2 * nmax)))
        # shifted[l, n_i, q_i] = b_{l, n + q}, n_i = n + nmax, q_i = q + 2 nmax
        shifted = np.lib.stride_tricks.sliding_window_view(b2, 4 * nmax + 1, axis=1)[:, :width, :]
        corr = np.einsum("jn,lnq->jlq", mu, shifted)  # C_{jl,q}
        h = self.translation_waves  # orders -(2nmax+1)..2nmax+1
        lo, hi = h[:, :, :-2], h[:, :, 2:]  # h_{q-1}, h_{q+1} for q = -2nmax..2nmax
        gx = 0.5 * k * np.einsum("jlq,jlq->jl", corr, lo - hi)
        gy = 0.5j * k * np.einsum("jlq,jlq->jl", corr, lo + hi)
        g = np.stack([gx, gy], axis=-1)  # (j, l, 2); zero on the diagonal
        return g.sum(axis=1) - g.sum(axis=0)


def _translation_waves(centers: np.ndarray, k: float, qmax: int) -> np.ndarray:
    """``h_q(c_j - c_l)`` for all ordered pairs, orders ``-qmax..qmax``; zero on the diagonal.

    Only pairs ``j < l`` are evaluated: ``h_q(-v) = (-1)^q h_q(v)`` gives the others.
    """
    m = len(centers)
    h = np.zeros((m, m, 2 * qmax + 1), dtype=complex)
    if m > 1:
        i, j = np.triu_indices(m, 1)
        upper = outgoing_waves(centers[i] - centers[j], k, qmax)
        h[i, j] = upper
        h[j, i] = upper * (-1.0) ** np.abs(np.arange(-qmax, qmax + 1))
    return h


def translation_matrix(centers: np.ndarray, k: float, nmax: int, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The translation waves ``h_q(c_j - c_l)`` (M, M, 4 nmax + 3) and the matrix
    ``S[(j n), (l m)] = h_{m-n}(c_j - c_l)`` restricted to the padded entries where ``keep``
    (M (2 nmax + 1),) is True, in their padded order."""
    m, width = len(centers), 2 * nmax + 1
    nn = np.arange(-nmax, nmax + 1)
    hq = _translation_waves(centers, k, 2 * nmax + 1)
    # S[j, n, l, m] = h_{m-n}(c_j - c_l); index of order q in hq is q + 2 nmax + 1.
    qidx = nn[None, :] - nn[:, None] + 2 * nmax + 1  # [n, m]
    s4 = hq[:, :, qidx]  # (j, l, n, m)
    kmat = np.ascontiguousarray(s4.transpose(0, 2, 1, 3)).reshape(m * width, m * width)
    del s4
    if not keep.all():
        kmat = kmat[np.ix_(keep, keep)]
    return hq, kmat


def dense_bytes(m: int, width: int) -> int:
    """Peak bytes of the dense assembly (complex128): at its peak the translation blocks, the
    system matrix and its LU copy, (M W)^2 each, and the pair waves M^2 (2 W + 1)."""
    return 16 * (3 * (m * width) ** 2 + m * m * (2 * width + 1))


def available_memory() -> int | None:
    """Bytes the machine can give without swapping: ``MemAvailable`` of ``/proc/meminfo`` (free plus
    reclaimable cache), capped by a cgroup v2 limit; None where neither is readable."""
    import os

    have = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    have = int(line.split()[1]) * 1024
    except OSError:
        try:
            have = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            have = None
    try:
        with open("/sys/fs/cgroup/memory.max") as f:
            cap = f.read().strip()
        if cap != "max":
            have = min(have, int(cap)) if have is not None else int(cap)
    except (OSError, ValueError):
        pass
    return have


def _check_memory(m: int, width: int, unknowns: int) -> None:
    need = dense_bytes(m, width)
    have = available_memory()
    if have is None:  # not reported on this platform: do not guess
        return
    if need > have:
        raise MemoryError(
            f"the dense T-matrix solve of M = {m} cylinders ({unknowns} unknowns, padded width {width}) needs about "
            f"{need / 2**30:.1f} GiB and this machine has {have / 2**30:.1f} GiB available: use "
            "scatter.solve(..., method='iterative') (memory O(M^2) pair values, O(M box N^2) preconditioner "
            "factors and the Krylov basis)"
        )


def assemble_and_solve(
    cylinders: Cylinders, source, medium: Medium, frequency: float, k: float, orders: np.ndarray
) -> DenseSystem:
    """Assemble the balanced system for ``orders`` (M,), factorize it and solve for the coefficients
    (the ``"tmatrix"`` builder of :data:`scatter.SOLVERS`)."""
    start = time.perf_counter()
    m = len(cylinders)
    _check_memory(m, 2 * int(orders.max()) + 1, int(np.sum(2 * orders + 1)))
    problem = prepare(cylinders, source, medium, frequency, k, orders)
    hq, kmat = translation_matrix(cylinders.centers, k, problem.nmax, problem.active.ravel())
    scale = problem.scale
    kmat /= scale[None, :]  # K = S D^-1
    amat = -problem.apply_dt(kmat)
    amat[np.diag_indices_from(amat)] += 1.0
    a_c = problem.incident.ravel()[problem.flat]
    assembled = time.perf_counter()
    lu = DenseLU(*sla.lu_factor(amat, overwrite_a=True, check_finite=False))
    x = lu.solve(problem.apply_dt(a_c))
    e_c = a_c + kmat @ x
    return DenseSystem(
        problem=problem,
        translation_waves=hq,
        lu=lu,
        scattered=problem.padded(x / scale),
        exciting=problem.padded(e_c),
        timings={"assembly": assembled - start, "solve": time.perf_counter() - assembled},
    )
