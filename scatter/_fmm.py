"""A fast multipole product for the iterative solver: every pair's Graf translation ``S x`` in
``O(M)`` work per product instead of the direct ``O(M^2 N^2)``.

The product is the one of :func:`scatter._translation_kernels.translate`,
``y_{jn} = sum_{l != j} sum_m h_{m-n}(c_j - c_l) x_{lm}`` with ``h_q(v) = H_q(k |v|) e^{i q phi(v)}``
(Martin 2006, eq. 4.53). The cylinders are sorted into a uniform quadtree (levels ``2..D``, boxes of
side ``s_l``; Greengard & Rokhlin, J. Comput. Phys. 73 (1987) 325, for the tree and its lists;
Rokhlin, J. Comput. Phys. 86 (1990) 414, for the Helmholtz form). Pairs in the same or adjacent leaf
boxes are summed directly; the rest go through box expansions, each step one of Graf's addition
theorems (DLMF 10.23.7; Martin 2006, Thm. 2.12), which all have the form of one Toeplitz product
``out_n = sum_m w_{m-n}(v) in_m`` with ``w_d(v) = Z_d(k |v|) e^{i d phi(v)}``:

- cylinder to leaf box (P2M) and child to parent (M2M), outgoing to outgoing:
  ``h_m(r - c) = sum_n j_{m-n}(C - c) h_n(r - C)`` for ``|r - C| > |C - c|``, ``Z = J``;
- box to box in the interaction list (M2L), outgoing to regular:
  ``h_m(r - C_s) = sum_n h_{m-n}(C_t - C_s) j_n(r - C_t)`` for ``|r - C_t| < |C_t - C_s|``, ``Z = H``;
- parent to child (L2L) and leaf box to cylinder (L2P), regular to regular: ``Z = J`` again.

The adjoint ``S^H`` has the entries ``conj(H_d) e^{i d phi}`` (the docstring of ``translate``): the
same chain with ``H^(2) = conj(H^(1))`` in the M2L step (Graf's theorem holds for every cylinder
function; ``J`` is real for the real wavenumber of a lossless medium).

The products are applied directly, not by FFT: the box expansions' high orders are small and the
M2L waves above ``k R`` large, and a pointwise product in the angle domain would spread the rounding
of the large terms over the small ones (the low-frequency breakdown of the diagonal form).

Each level's order ``p_l`` is the smallest whose first neglected term of the M2L series,
``|J_{p+1}(k rho_l) H_{p+1}(k (2 s_l - rho_l))|``, is below the tolerance, ``rho_l`` being the
largest ``|c - C| + a`` of the level's boxes (a cylinder's balanced waves are of the size of its
field on its own surface, radius ``a``; the interaction list's boxes are at least ``2 s_l`` apart).
That is an estimate, not a bound (it leaves out the series' geometric tail, the truncation of both
expansions and the sum over up to 27 boxes per level): measured against the direct product in the
balanced norm of :mod:`scatter.iterative` (tests/test_fmm.py) the error lay between 1e-5 and 1.3
times the tolerance. Where the rule cannot be met (a level needing more than ``_ORDER_CAP`` orders:
long layouts at high frequency; boxes too small for their cylinders; waves that overflow at low
frequency) the product raises ``ValueError`` and ``product="auto"`` falls back to the direct one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from scipy import special

from ._translation_kernels import block_hankels, recur_waves, wave_scratch
from .bessel import hankel_orders, outgoing_waves, regular_waves

__all__ = ["FMMProduct", "LEAF_CYLINDERS"]

#: Mean cylinders per non-empty leaf box the tree aims at: the direct near field (the 3 x 3 leaf
#: boxes around each cylinder) against the leaf level's M2L.
LEAF_CYLINDERS = 6
#: The largest ``rho / (2 s - rho)`` a leaf level below level 2 may have (the M2L series'
#: convergence ratio); a leaf level beyond it (cylinders large against the box) is dropped for its
#: parent. Level 2 is kept whatever its ratio, and refused (:func:`_level_order`) at 1 and above.
_MAX_RATIO = 0.75
_ORDER_CAP = 400
_REASSOCIATE = {"reassoc", "contract"}


@njit(cache=True, parallel=True, fastmath=_REASSOCIATE)
def _toeplitz_kernel(out, oc, pout, ir, ii, ic, pin, ptr, src, wid, wr, wi, qc):
    width = 2 * pin + 1
    for t in prange(out.shape[0]):
        for e in range(ptr[t], ptr[t + 1]):
            xr = ir[src[e], ic - pin : ic + pin + 1]  # slices: indices from 0, no wraparound test
            xi = ii[src[e], ic - pin : ic + pin + 1]
            for n in range(-pout, pout + 1):
                ar = wr[wid[e], qc - n - pin : qc - n + pin + 1]
                ai = wi[wid[e], qc - n - pin : qc - n + pin + 1]
                sr = 0.0
                si = 0.0
                for i in range(width):
                    sr += ar[i] * xr[i] - ai[i] * xi[i]
                    si += ar[i] * xi[i] + ai[i] * xr[i]
                out[t, oc + n] += complex(sr, si)


def _toeplitz(out, oc, pout, inp, ic, pin, ptr, src, wid, waves, qc):
    """``out[t, oc + n] += sum_{e in ptr[t]..ptr[t+1]} sum_m waves[wid[e], qc + m - n] inp[src[e], ic + m]``
    for ``|n| <= pout``, ``|m| <= pin``: one Graf translation per list entry, targets in parallel
    (real and imaginary parts apart, so that the sums over ``m`` vectorize)."""
    _toeplitz_kernel(
        out, oc, pout, np.ascontiguousarray(inp.real), np.ascontiguousarray(inp.imag), ic, pin,
        ptr, src, wid, waves[0], waves[1], qc,
    )  # fmt: skip


@njit(cache=True, parallel=True, fastmath=_REASSOCIATE)
def _near(centers, x, nin, low, nout, k, conjugate, leaf_ptr, leaf_cyl, near_ptr, near_cyl, pair_ptr, h01):
    """The direct part: ``y_{jn} = sum_{l near j, l != j} sum_{|m| <= low} h_{m-n}(c_j - c_l) x_{lm}``
    for ``|n| <= nout`` (``conj(H)`` for the adjoint), the partners of each leaf box's cylinders
    being the cylinders of the 3 x 3 boxes around it; ``h01[pair_ptr[b] + i P + p]`` holds ``H_0, H_1``
    of target ``i`` and partner ``p`` of box ``b``. Real and imaginary parts in rows over the
    partners, as in :func:`scatter._translation_kernels.translate`, so that the sums vectorize."""
    m_count = centers.shape[0]
    wout = 2 * nout + 1
    y = np.zeros((m_count, wout), dtype=np.complex128)
    qe = nout + low
    sign_im = -1.0 if conjugate else 1.0
    for b in prange(leaf_ptr.size - 1):
        p0, p1 = near_ptr[b], near_ptr[b + 1]
        npart = p1 - p0
        xr = np.empty((2 * low + 1, npart))
        xi = np.empty((2 * low + 1, npart))
        for p in range(npart):
            el = near_cyl[p0 + p]
            for m in range(-low, low + 1):
                xr[low + m, p] = x[el, nin + m].real
                xi[low + m, p] = x[el, nin + m].imag
        hr, hi, zinv, er, ei, pr, pi, wr, wi = wave_scratch(qe, npart)
        for it in range(leaf_ptr[b], leaf_ptr[b + 1]):
            j = leaf_cyl[it]
            row = pair_ptr[b] + (it - leaf_ptr[b]) * npart
            for p in range(npart):
                el = near_cyl[p0 + p]
                dx = centers[j, 0] - centers[el, 0]
                dy = centers[j, 1] - centers[el, 1]
                r = np.hypot(dx, dy)
                if el == j:
                    dx, dy, r = 1.0, 0.0, 1.0
                er[p] = dx / r
                ei[p] = dy / r
                zinv[p] = 1.0 / (k * r)
                hr[0, p] = h01[row + p, 0].real
                hi[0, p] = sign_im * h01[row + p, 0].imag
                hr[1, p] = h01[row + p, 1].real
                hi[1, p] = sign_im * h01[row + p, 1].imag
                pr[p] = 1.0
                pi[p] = 0.0
                wr[qe, p] = hr[0, p]
                wi[qe, p] = hi[0, p]
            recur_waves(npart, qe, hr, hi, zinv, er, ei, pr, pi, wr, wi)
            for p in range(npart):
                if near_cyl[p0 + p] == j:
                    for q in range(2 * qe + 1):
                        wr[q, p] = 0.0
                        wi[q, p] = 0.0
            for n in range(-nout, nout + 1):
                sr = 0.0
                si = 0.0
                for m in range(-low, low + 1):
                    d = qe + m - n
                    mi = low + m
                    for p in range(npart):
                        sr += wr[d, p] * xr[mi, p] - wi[d, p] * xi[mi, p]
                        si += wr[d, p] * xi[mi, p] + wi[d, p] * xr[mi, p]
                y[j, nout + n] = complex(sr, si)
    return y


def _conj_waves(vectors: np.ndarray, k: float, qmax: int) -> np.ndarray:
    """``conj(H_d(k |v|)) e^{i d phi(v)}`` (the adjoint's M2L waves): ``conj(h_d)`` of the mirror
    image ``(v_x, -v_y)``, whose phase is ``e^{-i d phi}``."""
    return np.conj(outgoing_waves(vectors * np.array([1.0, -1.0]), k, qmax))


def _toeplitz_matrix(waves: np.ndarray, pin: int, pout: int) -> np.ndarray:
    """(2 pin + 1, 2 pout + 1) ``mat[m, n] = w_{m-n}`` from waves ``w_d``, ``d = -(pin + pout)..``, so
    that ``out = inp @ mat`` is ``out_n = sum_m w_{m-n} inp_m`` for rows of coefficients."""
    q = (waves.size - 1) // 2
    m = np.arange(-pin, pin + 1)[:, None]
    n = np.arange(-pout, pout + 1)[None, :]
    return np.ascontiguousarray(waves[q + m - n])


def _level_order(k: float, rho: float, side: float, tol: float) -> int:
    """The smallest ``p`` with ``|J_n(k rho) H_n(k (2 side - rho))| <= tol`` for every ``n > p`` up
    to the cap (module docstring)."""
    if rho / (2 * side - rho) >= 1.0 or 2 * side <= rho:
        raise ValueError(
            f"the fast multipole product's boxes of {side:g} m are too small for their cylinders (expansion radius "
            f"{rho:g} m, the M2L series diverges); use product='direct'"
        )
    n = np.arange(_ORDER_CAP + 2)
    with np.errstate(over="ignore", invalid="ignore"):
        term = np.abs(special.jv(n, k * rho) * special.hankel1(n, k * (2 * side - rho)))
    # where H_n overflows (n far above both arguments) the product is (1 / (pi n)) (rho / R')^n
    # (DLMF 10.19.1-2)
    far = (1 / (np.pi * np.maximum(n, 1))) * (rho / (2 * side - rho)) ** n
    term = np.where(np.isfinite(term), term, far)
    above = np.flatnonzero(term > tol)
    if above.size and above.max() >= _ORDER_CAP:
        raise ValueError(
            f"the fast multipole product needs more than order {_ORDER_CAP} for boxes of {side:g} m at k = {k:g} "
            f"rad/m and tolerance {tol:g}; use product='direct'"
        )
    return int(above.max(initial=-1) + 1)


def _cells(centers: np.ndarray, lo: np.ndarray, root: float, level: int) -> np.ndarray:
    """(M, 2) the integer position of each centre's box at ``level`` (``2^level`` boxes a side)."""
    return np.minimum(((centers - lo) / (root / 2**level)).astype(np.int64), 2**level - 1)


def _csr(keys: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Entries sorted by ``keys`` (0..count-1): (order, pointers)."""
    order = np.argsort(keys, kind="stable")
    ptr = np.zeros(count + 1, dtype=np.int64)
    np.add.at(ptr, keys + 1, 1)
    return order, np.cumsum(ptr)


@dataclass(frozen=True)
class _Level:
    """One level of the tree: its box side, its non-empty boxes' integer positions (B, 2) and
    centres (B, 2), its order, and its interaction list by offset: per offset the target boxes, their
    one source box each, and the M2L Toeplitz matrices of ``H`` and of ``conj(H)``."""

    side: float
    cells: np.ndarray
    centers: np.ndarray
    order: int
    m2l: list  # per offset: (target boxes, source boxes, Toeplitz matrix of H, of conj(H))


class FMMProduct:
    """The translation product ``S x`` (and ``S^H x``) of :func:`scatter._translation_kernels.translate`
    by the fast multipole method (module docstring); built once per layout and wavenumber. A product
    of :data:`scatter.iterative.PRODUCTS`.

    Args:
        centers: (M, 2) m; radii: (M,) m; k: wavenumber (rad/m), real; nmax: the highest order of
            the vectors it is applied to (and of its results, plus one for the gradients);
        tol: the relative accuracy of each level's M2L series; leaf: mean cylinders per leaf box.
    """

    def __init__(self, centers, radii, k: float, nmax: int, tol: float, leaf: int = LEAF_CYLINDERS):
        if not (isinstance(k, (int, float, np.floating, np.integer)) and np.isfinite(k) and k > 0):
            raise ValueError(
                f"the fast multipole product needs a real positive wavenumber (its adjoint uses conj(H) = H^(2)); got {k!r}"
            )
        centers = np.ascontiguousarray(centers, dtype=float)
        radii = np.asarray(radii, dtype=float)
        if not (np.isfinite(tol) and 0 < tol < 1):
            raise ValueError(f"the fast multipole tolerance must lie in (0, 1); got {tol}")
        self.centers, self.k, self.nmax, self.tol = centers, float(k), int(nmax), float(tol)
        m = len(centers)
        lo = centers.min(axis=0)
        extent = float(np.max(centers.max(axis=0) - lo))
        root = max(extent, 1e-9) * (1 + 1e-9) + 1e-12
        depth = self._depth(centers, lo, root, m, leaf, radii)
        self.depth = depth
        self.levels: list[_Level | None] = [None, None]
        for level in range(2, depth + 1):
            side = root / 2**level
            ij = _cells(centers, lo, root, level)
            keys = ij[:, 0] * 2**level + ij[:, 1]
            uniq, inverse = np.unique(keys, return_inverse=True)
            cells = np.stack([uniq // 2**level, uniq % 2**level], axis=1)
            box_centers = lo + (cells + 0.5) * side
            rho = float(np.max(np.hypot(*(centers - box_centers[inverse]).T) + radii))
            order = _level_order(self.k, rho, side, self.tol)
            self.levels.append(self._interactions(level, side, uniq, cells, box_centers, order))
        leaf_level = self.levels[depth]  # ``inverse``: each cylinder's leaf box, from the last level
        nbox = len(leaf_level.cells)
        order_cyl, self.leaf_ptr = _csr(inverse, nbox)
        self.leaf_cyl = order_cyl.astype(np.int64)
        self._near_lists(leaf_level, inverse)
        pd = leaf_level.order
        qmax = self.nmax + 1 + pd
        p2m = regular_waves(leaf_level.centers[inverse] - centers, self.k, qmax)  # j_d(C - c)
        l2p = regular_waves(centers - leaf_level.centers[inverse], self.k, qmax)  # j_d(c - C)
        self.p2m = (np.ascontiguousarray(p2m.real), np.ascontiguousarray(p2m.imag))
        self.l2p = (np.ascontiguousarray(l2p.real), np.ascontiguousarray(l2p.imag))
        self.qmax = qmax
        # L2P's lists: each cylinder takes its one leaf box, with its own waves
        self.l2p_lists = (np.arange(m + 1, dtype=np.int64), inverse.astype(np.int64), np.arange(m, dtype=np.int64))
        self.m2m, self.l2l = {}, {}
        quad = np.array([[0, 0], [0, 1], [1, 0], [1, 1]])
        for level in range(2, depth):
            parent, child = self.levels[level], self.levels[level + 1]
            pp, pc = parent.order, child.order
            offsets = (quad - 0.5) * child.side  # C_child - C_parent by quadrant
            up = regular_waves(-offsets, self.k, pp + pc)  # j_d(C_parent - C_child)
            down = regular_waves(offsets, self.k, pp + pc)
            n = 2**level
            parent_keys = parent.cells[:, 0] * n + parent.cells[:, 1]
            pk = (child.cells // 2)[:, 0] * n + (child.cells // 2)[:, 1]
            parent_index = np.searchsorted(parent_keys, pk)
            quadrant = (child.cells[:, 0] % 2) * 2 + (child.cells[:, 1] % 2)
            self.m2m[level], self.l2l[level] = [], []
            for q in range(4):
                sel = np.flatnonzero(quadrant == q)
                if sel.size:
                    self.m2m[level].append((parent_index[sel], sel, _toeplitz_matrix(up[q], pc, pp)))
                    self.l2l[level].append((parent_index[sel], sel, _toeplitz_matrix(down[q], pp, pc)))

    @staticmethod
    def _depth(centers, lo, root, m, leaf, radii) -> int:
        depth = 2
        while True:
            level = depth + 1
            ij = _cells(centers, lo, root, level)
            occupied = len(np.unique(ij[:, 0] * 2**level + ij[:, 1]))
            side = root / 2**level
            rho = side / np.sqrt(2) + float(radii.max())
            if m / occupied < leaf or rho / (2 * side - rho) > _MAX_RATIO or level > 20:
                return depth
            depth = level

    def _interactions(self, level, side, keys, cells, box_centers, order) -> _Level:
        """The interaction list of every box at ``level``: the children of its parent's neighbours
        that are not its own neighbours (offsets in ``[-3, 3]^2`` outside ``[-1, 1]^2``)."""
        offsets = np.array([(a, b) for a in range(-3, 4) for b in range(-3, 4) if max(abs(a), abs(b)) >= 2])
        tgt, src = [], []
        n = 2**level
        for a, b in offsets:
            cand = cells + np.array([a, b])
            inside = (cand >= 0).all(axis=1) & (cand < n).all(axis=1)
            adjacent = (np.abs(cand // 2 - cells // 2) <= 1).all(axis=1)
            ck = cand[:, 0] * n + cand[:, 1]
            pos = np.clip(np.searchsorted(keys, ck), 0, len(keys) - 1)
            ok = inside & adjacent & (keys[pos] == ck)
            t = np.flatnonzero(ok)
            tgt.append(t)
            src.append(pos[ok])
        vectors = -offsets * side  # C_t - C_s
        with np.errstate(over="ignore", invalid="ignore"):
            hw, hcw = outgoing_waves(vectors, self.k, 2 * order), _conj_waves(vectors, self.k, 2 * order)
        if not (np.isfinite(hw).all() and np.isfinite(hcw).all()):
            raise ValueError(
                f"the fast multipole product's M2L waves H_q(k R) overflow for boxes of {side:g} m at k = {self.k:g} "
                f"rad/m up to order {2 * order} (boxes much smaller than a wavelength); use product='direct'"
            )
        m2l = [
            (t, sidx, _toeplitz_matrix(hw[o], order, order), _toeplitz_matrix(hcw[o], order, order))
            for o, (t, sidx) in enumerate(zip(tgt, src))
            if t.size
        ]
        return _Level(side=side, cells=cells, centers=box_centers, order=order, m2l=m2l)

    def _near_lists(self, leaf_level: _Level, inverse) -> None:
        """Per leaf box: the cylinders of the 3 x 3 boxes around it, and ``H_0, H_1`` of every pair
        of its own cylinders with them (scipy)."""
        cells = leaf_level.cells
        n = 2**self.depth
        keys = cells[:, 0] * n + cells[:, 1]
        near_ptr, near_cyl = [0], []
        pair_ptr, pairs_t, pairs_p = [0], [], []
        for b in range(len(cells)):
            partners = []
            for a in (-1, 0, 1):
                for c in (-1, 0, 1):
                    cx, cy = cells[b, 0] + a, cells[b, 1] + c
                    if not (0 <= cx < n and 0 <= cy < n):
                        continue
                    pos = np.searchsorted(keys, cx * n + cy)
                    if pos < len(keys) and keys[pos] == cx * n + cy:
                        partners.append(self.leaf_cyl[self.leaf_ptr[pos] : self.leaf_ptr[pos + 1]])
            partners = np.concatenate(partners)
            near_cyl.append(partners)
            near_ptr.append(near_ptr[-1] + partners.size)
            targets = self.leaf_cyl[self.leaf_ptr[b] : self.leaf_ptr[b + 1]]
            pairs_t.append(np.repeat(targets, partners.size))
            pairs_p.append(np.tile(partners, targets.size))
            pair_ptr.append(pair_ptr[-1] + targets.size * partners.size)
        self.near_ptr = np.array(near_ptr, dtype=np.int64)
        self.near_cyl = np.concatenate(near_cyl).astype(np.int64)
        self.pair_ptr = np.array(pair_ptr[:-1], dtype=np.int64)
        t, p = np.concatenate(pairs_t), np.concatenate(pairs_p)
        z = self.k * np.hypot(*(self.centers[t] - self.centers[p]).T)
        z = np.where(t == p, 1.0, z)  # a cylinder with itself: any finite value (the kernel zeroes it)
        self.h01 = hankel_orders(z, 1)

    @property
    def orders(self) -> list[int]:
        """The expansion order of each level 2..D."""
        return [lv.order for lv in self.levels[2:]]

    def apply(self, x: np.ndarray, adjoint: bool = False, low: int | None = None, nout: int | None = None):
        """``S x`` (or ``S^H x``) for padded ``x`` (M, 2 nmax + 1) whose orders above ``low`` are zero;
        the result (M, 2 nout + 1), ``nout`` up to ``nmax + 1`` (default ``nmax``)."""
        nin = self.nmax
        low = nin if low is None else int(low)
        nout = nin if nout is None else int(nout)
        if not (0 <= low <= nin and 0 <= nout <= nin + 1):
            raise ValueError(f"low must lie in 0..{nin} and nout in 0..{nin + 1}; got {low}, {nout}")
        x = np.ascontiguousarray(x, dtype=np.complex128)
        if x.shape != (len(self.centers), 2 * nin + 1):
            raise ValueError(f"x must be (M, 2 nmax + 1) = {(len(self.centers), 2 * nin + 1)}; got {x.shape}")
        args = (self.leaf_ptr, self.leaf_cyl, self.near_ptr, self.near_cyl, self.pair_ptr, self.h01)
        y = _near(self.centers, x, nin, low, nout, self.k, bool(adjoint), *args)
        depth = self.depth
        leaf = self.levels[depth]
        pd = leaf.order
        mult = {depth: np.zeros((len(leaf.cells), 2 * pd + 1), dtype=np.complex128)}
        _toeplitz(mult[depth], pd, pd, x, nin, low, self.leaf_ptr, self.leaf_cyl, self.leaf_cyl, self.p2m, self.qmax)
        for level in range(depth - 1, 1, -1):  # M2M, by quadrant: one child per parent each
            mult[level] = np.zeros((len(self.levels[level].cells), 2 * self.levels[level].order + 1), complex)
            for parent, child, mat in self.m2m[level]:
                mult[level][parent] += mult[level + 1][child] @ mat
        local = {}
        for level in range(2, depth + 1):
            lv = self.levels[level]
            local[level] = np.zeros((len(lv.cells), 2 * lv.order + 1), dtype=np.complex128)
            for target, source, mat, mat_c in lv.m2l:  # by offset: one source per target each
                local[level][target] += mult[level][source] @ (mat_c if adjoint else mat)
            if level > 2:  # L2L, by quadrant
                for parent, child, mat in self.l2l[level - 1]:
                    local[level][child] += local[level - 1][parent] @ mat
        far = np.zeros((len(self.centers), 2 * nout + 1), dtype=np.complex128)
        _toeplitz(far, nout, nout, local[depth], pd, pd, *self.l2p_lists, self.l2p, self.qmax)
        return y + far

    def translation_gradient(self, mu: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The centre gradient's translation term (:func:`scatter._translation_kernels.translation_gradient`)
        from two products with one order more: since ``grad h_q`` holds ``h_{q -+ 1}`` and
        ``h_{m-n-1} = h_{m-(n+1)}``, the row part is ``sum_n mu_{jn} (y_{j,n+1} -+ y_{j,n-1})`` with
        ``y = S b``, and the column part ``sum_m b_{jm} (z_{j,m-1} -+ z_{j,m+1})`` with
        ``z = S^T mu = conj(S^H conj(mu))`` (``(S_lj)_{nm} = h_{m-n}(c_l - c_j)``)."""
        nmax, k = self.nmax, self.k
        y = self.apply(b, False, nout=nmax + 1)
        z = np.conj(self.apply(np.conj(mu), True, nout=nmax + 1))
        up, down = y[:, 2:], y[:, :-2]  # y_{n+1}, y_{n-1} for n = -nmax..nmax
        zl, zh = z[:, :-2], z[:, 2:]  # z_{m-1}, z_{m+1}
        gx = np.sum(mu * (up - down), axis=1) - np.sum(b * (zl - zh), axis=1)
        gy = np.sum(mu * (up + down), axis=1) - np.sum(b * (zl + zh), axis=1)
        return np.stack([0.5 * k * gx, 0.5j * k * gy], axis=1)

    def pair_hankels(self, rows: np.ndarray | None = None, cols: np.ndarray | None = None) -> np.ndarray:
        """``H_0, H_1`` of the pairs between ``rows`` and ``cols`` (None: every cylinder), computed
        for the asking block: the product keeps no ``M x M`` table."""
        every = np.arange(len(self.centers))
        return block_hankels(self.centers, every if rows is None else rows, every if cols is None else cols, self.k)
