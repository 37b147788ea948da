"""A hierarchical off-diagonal low-rank (HODLR) direct solver: the coarse level of large arrays.

The matrix is ``A = I + L K R``: ``L``, ``R`` diagonal, ``K`` the interactions between cylinders
(zero between a cylinder's own unknowns, each cylinder's unknowns its orders ``-q..q``). The
cylinders are split in two across their longer extent, recursively, down to leaves of at most
``leaf`` cylinders; at every node the matrix of its unknowns is

    A = [[A_11, U_1 V_2^H], [U_2 V_1^H, A_22]] = D + U V^H,   D = diag(A_11, A_22),

with the off-diagonal blocks (the interactions between the two halves, which are well separated on
average and of low numerical rank) compressed to relative accuracy ``tol``, and the inverse applied
by the Sherman-Morrison-Woodbury identity at every level (Ambikasaran & Darve, J. Sci. Comput. 57
(2013) 477, Sec. 3; the HODLR format of Börm, Grasedyck & Hackbusch's hierarchical matrices):

    A^-1 b = D^-1 b - Y K^-1 V^H D^-1 b,   Y = D^-1 U,   K = I + V^H Y,
    A^-H b = D^-H (b - V K^-H Y^H b),

``D^-1`` and ``D^-H`` being the same at the children, and the leaves dense LU factors. Each
off-diagonal block of ``K`` is compressed by a randomized range finder with a rank that doubles
until the sketch holds every singular value above ``tol`` times the largest (Halko, Martinsson &
Tropp, SIAM Rev. 53 (2011) 217, Alg. 4.1 and 5.1), its entries generated column chunk by column
chunk, so that no block is ever held whole: memory ``O(N r log N)`` for ``N`` unknowns of
off-diagonal rank ``r``, against ``N^2`` for the dense LU. Only one block of each pair is
compressed: ``K`` is reciprocal, ``K_ba = (Pi K_ab Pi)^T`` with ``Pi`` the reversal of each
cylinder's orders signed ``(-1)^n`` (for the Graf translations, ``h_{m-n}(c_l - c_j) = (-1)^{m-n}
h_{-(m-n)}(c_j - c_l)``; Martin 2006, eq. 4.53 with DLMF 10.4.2), so ``K_ab ~ U V^H`` gives
``K_ba ~ (Pi conj V)(Pi conj U)^H``.

The solve is a fixed linear operator (an approximate inverse; ``tol`` is relative to each block of
``K``, so the scaling by ``L`` and ``R`` can move the error of ``A^-1`` either way), so it may
serve inside an ordinary (not flexible) Krylov method as a preconditioner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["HODLR"]

#: Extra columns of each sketch beyond the rank it tests (Halko et al. 2011, Sec. 4.2: 5-10 suffice).
_OVERSAMPLE = 10
#: Most bytes of one chunk of a block's generated entries; a block up to 4x this is generated once
#: and kept while it is compressed, a larger one chunk by chunk in each pass.
_CHUNK_BYTES = 64 * 2**20


@dataclass
class _Node:
    """A node of the tree: its ``cylinders`` in the tree's order and their ``size`` unknowns,
    contiguous in that order; a leaf holds ``lu``,
    an inner node its children and the Woodbury factors of its off-diagonal blocks."""

    cylinders: np.ndarray
    size: int
    lu: tuple | None = None
    children: tuple | None = None
    u1: np.ndarray | None = None  # A_12 = u1 v2^H
    v2: np.ndarray | None = None
    u2: np.ndarray | None = None  # A_21 = u2 v1^H
    v1: np.ndarray | None = None
    y1: np.ndarray | None = None  # A_11^-1 u1
    y2: np.ndarray | None = None  # A_22^-1 u2
    k_lu: tuple | None = None


def split_across(centers: np.ndarray, idx: np.ndarray, cut: int) -> tuple[np.ndarray, np.ndarray]:
    """The cylinders ``idx`` in two parts across their longer extent, the first of ``cut`` (the
    k-d split of this tree and of the preconditioner's boxes, :func:`scatter.iterative._boxes`)."""
    pts = centers[idx]
    axis = int(np.argmax(np.ptp(pts, axis=0)))
    order = idx[np.argsort(pts[:, axis], kind="stable")]
    return order[:cut], order[cut:]


class HODLR:
    """The HODLR factorization of a matrix given by its blocks between sets of cylinders.

    Args:
        centers: (M, 2) cylinder centres (m), which decide the tree.
        counts: (M,) the unknowns of each cylinder, odd: its orders ``-q..q``, ``counts = 2 q + 1``.
        kernel: ``kernel(rows, cols)`` -> the dense (sum counts[rows], sum counts[cols]) block of
            ``K`` between the unknowns of the cylinders ``rows`` and ``cols`` (int64 arrays; each
            cylinder's unknowns in order), zero between a cylinder and itself; reciprocal (above).
        left, right: (N,) the diagonals of ``L`` and ``R``, in the caller's order of unknowns.
        tol: relative accuracy of each compressed block of ``K`` (of its largest singular value).
        leaf: most cylinders of a leaf (its block is factorized densely).
        seed: the sketches' generator seed (the factorization is reproducible).
    """

    def __init__(self, centers, counts, kernel, left, right, tol: float = 1e-6, leaf: int = 128, seed: int = 0):
        if not (np.isfinite(tol) and 0 < tol < 1):
            raise ValueError(f"the HODLR tolerance must lie in (0, 1); got {tol}")
        if int(leaf) < 1:
            raise ValueError(f"a HODLR leaf holds at least one cylinder; got leaf = {leaf}")
        self.centers = np.asarray(centers, dtype=float)
        self.counts = np.asarray(counts, dtype=np.int64)
        if (self.counts < 1).any() or (self.counts % 2 != 1).any():
            raise ValueError("each cylinder's unknowns must be its orders -q..q (an odd count, at least 1)")
        self.offsets = np.concatenate([[0], np.cumsum(self.counts)])
        self._kernel = kernel
        self.left = np.asarray(left)
        self.right = np.asarray(right)
        n = int(self.offsets[-1])
        if self.left.shape != (n,) or self.right.shape != (n,):
            raise ValueError(
                f"left and right must hold one value per unknown, ({n},); got {self.left.shape}, {self.right.shape}"
            )
        q = (self.counts - 1) // 2
        self._sign = np.concatenate([(-1.0) ** np.arange(-qq, qq + 1) for qq in q])  # (-1)^n of each unknown
        self._owner = np.repeat(np.arange(len(self.counts)), self.counts)  # the cylinder of each unknown
        self.tol, self.leaf = float(tol), int(leaf)
        self._rng = np.random.default_rng(seed)
        self.ranks: list[list[int]] = []  # per depth: the ranks of its compressed blocks
        self.root = self._factor(np.arange(len(self.counts)), 0)
        # the unknowns in the tree's order: ``b[self.order]`` is what the root solves
        self.order = self._unknowns(self.root.cylinders)

    def _unknowns(self, cylinders: np.ndarray) -> np.ndarray:
        """The caller's indices of the unknowns of ``cylinders``, in their order."""
        return np.concatenate([np.arange(self.offsets[c], self.offsets[c + 1]) for c in cylinders]).astype(np.int64)

    def _flip(self, idx: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``Pi x`` for rows ``x`` over the unknowns ``idx`` (whole cylinders, each in order): each
        cylinder's orders reversed, signed ``(-1)^n``."""
        owner = self._owner[idx]
        lo, hi = self.offsets[owner], self.offsets[owner + 1]
        local = np.arange(idx.size) + (lo + hi - 1 - 2 * idx)  # (j, n) -> (j, -n) within the block
        return self._sign[idx][:, None] * x[local]

    @property
    def nbytes(self) -> int:
        """Bytes held by the factors."""

        def walk(node):
            if node.children is None:
                return node.lu[0].nbytes
            arrays = (node.u1, node.v2, node.u2, node.v1, node.y1, node.y2, node.k_lu[0])
            return sum(a.nbytes for a in arrays) + walk(node.children[0]) + walk(node.children[1])

        return walk(self.root)

    def _compress(self, rows: np.ndarray, cols: np.ndarray, guess: int) -> tuple[np.ndarray, np.ndarray]:
        """``(u, v)`` with ``kernel(rows, cols) ~ u v^H`` to ``tol`` (module docstring), the sketch's
        rank starting from ``guess`` (the blocks of one depth have similar ranks: one pass each)."""
        n1 = int(self.counts[rows].sum())
        n2 = int(self.counts[cols].sum())
        if 16 * n1 * n2 <= 4 * _CHUNK_BYTES:  # generated once, kept while it is compressed
            kept = [(self._kernel(rows, cols), 0, n2)]

            def pieces():
                return kept
        else:
            per = max(1, int(_CHUNK_BYTES // (16 * n1 * max(1, n2 // len(cols)))))  # cylinders per chunk
            chunks = [cols[i : i + per] for i in range(0, len(cols), per)]
            widths = np.cumsum([0] + [int(self.counts[c].sum()) for c in chunks])

            def pieces():
                for c, lo, hi in zip(chunks, widths[:-1], widths[1:]):
                    yield self._kernel(rows, c), lo, hi

        # the sketch grows until its singular values fall below tol (the test columns added keep the
        # earlier ones: each growth is one more pass over the block), then one pass projects the block
        sketch = np.zeros((n1, 0), dtype=complex)
        add = min(max(1, guess) + _OVERSAMPLE, n1, n2)
        while True:
            omega = self._rng.standard_normal((n2, add)) + 1j * self._rng.standard_normal((n2, add))
            more = np.zeros((n1, add), dtype=complex)
            for piece, lo, hi in pieces():
                more += piece @ omega[lo:hi]
            sketch = np.concatenate([sketch, more], axis=1)
            width = sketch.shape[1]
            q, r = np.linalg.qr(sketch)  # the sketch's singular values are r's
            s = np.linalg.svd(r, compute_uv=False)
            seen = int(np.sum(s > self.tol * s[0])) if s[0] > 0 else 0
            if seen < width - _OVERSAMPLE // 2 or width >= min(n1, n2):  # the sketch saw the tail
                break
            add = min(width, min(n1, n2) - width)  # double it
        core = np.empty((q.shape[1], n2), dtype=complex)
        qh = np.ascontiguousarray(q.conj().T)
        for piece, lo, hi in pieces():
            core[:, lo:hi] = qh @ piece
        uc, s, vh = np.linalg.svd(core, full_matrices=False)
        keep = int(np.sum(s > self.tol * s[0])) if s.size and s[0] > 0 else 0
        return (q @ uc[:, :keep]) * s[:keep], vh[:keep].conj().T

    def _factor(self, cylinders: np.ndarray, depth: int) -> _Node:
        size = int(self.counts[cylinders].sum())
        if len(cylinders) <= self.leaf:
            idx = self._unknowns(cylinders)
            amat = self.left[idx][:, None] * self._kernel(cylinders, cylinders) * self.right[idx][None, :]
            amat[np.diag_indices_from(amat)] += 1.0
            return _Node(cylinders, size, lu=sla.lu_factor(amat, overwrite_a=True, check_finite=False))
        left, right = split_across(self.centers, cylinders, len(cylinders) // 2)
        a, b = self._factor(left, depth + 1), self._factor(right, depth + 1)
        # the first guess of a depth: twice the deepest ranks' (its blocks are twice as large)
        seen = self.ranks[depth] if depth < len(self.ranks) else []
        below = self.ranks[depth + 1] if depth + 1 < len(self.ranks) else []
        guess = int(1.25 * max(seen)) + 8 if seen else 2 * max(below) + 8 if below else 32
        u, v = self._compress(a.cylinders, b.cylinders, guess)  # K_ab ~ u v^H; K_ba ~ (Pi conj v)(Pi conj u)^H
        ia, ib = self._unknowns(a.cylinders), self._unknowns(b.cylinders)
        u1, v2 = self.left[ia][:, None] * u, np.conj(self.right[ib])[:, None] * v
        u2 = self.left[ib][:, None] * self._flip(ib, np.conj(v))
        v1 = np.conj(self.right[ia])[:, None] * self._flip(ia, np.conj(u))
        y1, y2 = self._solve(a, u1, False), self._solve(b, u2, False)
        r12, r21 = u1.shape[1], u2.shape[1]
        kmat = np.eye(r12 + r21, dtype=complex)
        kmat[:r12, r12:] = v2.conj().T @ y2
        kmat[r12:, :r12] = v1.conj().T @ y1
        while len(self.ranks) <= depth:
            self.ranks.append([])
        self.ranks[depth] += [r12, r21]
        node = _Node(
            np.concatenate([a.cylinders, b.cylinders]), size, children=(a, b), u1=u1, v2=v2, u2=u2, v1=v1, y1=y1, y2=y2
        )
        node.k_lu = sla.lu_factor(kmat, check_finite=False)
        return node

    def _solve(self, node: _Node, b: np.ndarray, adjoint: bool) -> np.ndarray:
        if node.children is None:
            return sla.lu_solve(node.lu, b, trans=2 if adjoint else 0, check_finite=False)
        a, c = node.children
        r12 = node.u1.shape[1]
        b1, b2 = b[: a.size], b[a.size :]
        if not adjoint:
            z1, z2 = self._solve(a, b1, False), self._solve(c, b2, False)
            # v^H z as conj(v^T conj(z)): no conjugated copy of the (n, r) factors
            t = np.concatenate([(node.v2.T @ z2.conj()).conj(), (node.v1.T @ z1.conj()).conj()])
            s = sla.lu_solve(node.k_lu, t, check_finite=False)
            return np.concatenate([z1 - node.y1 @ s[:r12], z2 - node.y2 @ s[r12:]])
        t = np.concatenate([(node.y1.T @ b1.conj()).conj(), (node.y2.T @ b2.conj()).conj()])
        s = sla.lu_solve(node.k_lu, t, trans=2, check_finite=False)
        w1, w2 = b1 - node.v1 @ s[r12:], b2 - node.v2 @ s[:r12]
        return np.concatenate([self._solve(a, w1, True), self._solve(c, w2, True)])

    def solve(self, b: np.ndarray, adjoint: bool = False) -> np.ndarray:
        """``A^-1 b`` (or ``A^-H b``) for ``b`` (N,) or (N, K) in the caller's order of unknowns."""
        b = np.asarray(b)
        if b.shape[0] != self.offsets[-1]:
            raise ValueError(f"the right-hand side must have {self.offsets[-1]} rows (the unknowns); got {b.shape[0]}")
        out = np.empty(b.shape, dtype=np.result_type(b, complex))
        out[self.order] = self._solve(self.root, b[self.order], adjoint)
        return out
