"""Compiled loops of :mod:`scatter.iterative`: Graf translations between every pair of cylinders,
computed on the fly, so that the ``M x M`` blocks of the Foldy-Lax matrix are never stored; and
:class:`DirectProduct`, the iterative solver's product made of them.

Per ordered pair ``(j, l)`` the outgoing waves ``h_q(c_j - c_l) = H_q(k r) e^{i q phi}`` come from
the upward recurrence of ``H_q`` (DLMF 10.6.1, as in :func:`scatter.bessel.hankel_orders`: stable
for ``H^(1)``, whose ``Y_q`` part dominates above ``q ~ k r``) started from ``H_0, H_1`` computed
outside (scipy, one pair of values per pair of cylinders), ``H_{-q} = (-1)^q H_q`` and powers of
``e^{i phi}`` by repeated products. Storage is ``O(M^2)`` numbers (``H_0, H_1``) instead of the
``O(M^2 N^2)`` of the dense matrix.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .bessel import hankel_orders

#: LLVM may reorder the sums of the translation product (vectorized; the result changes by rounding,
#: ~1e-15 relative, measured): no other fast-math licence (NaN and infinity keep their meaning).
_REASSOCIATE = {"reassoc", "contract"}


@njit(cache=True, inline="always")
def _waves(h0, h1, dx, dy, k, qmax, hbuf, out):
    """``out[qmax + q] = h_q((dx, dy))`` for ``q = -qmax..qmax`` (``hbuf``: qmax + 1 scratch)."""
    r = np.hypot(dx, dy)
    z = k * r
    hbuf[0] = h0
    if qmax >= 1:
        hbuf[1] = h1
    for m in range(1, qmax):
        hbuf[m + 1] = (2.0 * m / z) * hbuf[m] - hbuf[m - 1]
    e = complex(dx / r, dy / r)
    power = complex(1.0, 0.0)
    out[qmax] = hbuf[0]
    sign = 1.0
    for q in range(1, qmax + 1):
        power = power * e
        sign = -sign
        out[qmax + q] = hbuf[q] * power
        out[qmax - q] = sign * hbuf[q] * power.conjugate()


@njit(cache=True, inline="always")
def _pair_waves(centers, h01, j, el, k, qmax, hbuf, out):
    """``out[qmax + q] = h_q(c_j - c_l)`` for the pair ``(j, el)`` (see :func:`_waves`)."""
    _waves(
        h01[j, el, 0],
        h01[j, el, 1],
        centers[j, 0] - centers[el, 0],
        centers[j, 1] - centers[el, 1],
        k,
        qmax,
        hbuf,
        out,
    )


@njit(cache=True, inline="always")
def wave_scratch(qe, count):
    """The scratch of :func:`recur_waves` for ``count`` partners: ``hr, hi`` (qe + 2, count),
    ``zinv, er, ei, pr, pi`` (count,), ``wr, wi`` (2 qe + 1, count)."""
    hr = np.empty((qe + 2, count))
    hi = np.empty((qe + 2, count))
    wr = np.empty((2 * qe + 1, count))
    wi = np.empty((2 * qe + 1, count))
    return hr, hi, np.empty(count), np.empty(count), np.empty(count), np.empty(count), np.empty(count), wr, wi


@njit(cache=True, inline="always")
def recur_waves(count, qe, hr, hi, zinv, er, ei, pr, pi, wr, wi):
    """From ``H_0, H_1`` (rows 0, 1 of ``hr + i hi``), ``1 / (k r)`` and ``e^{i phi}`` (``er + i ei``)
    of ``count`` partners, with ``pr, pi`` = 1, 0 and ``wr, wi[qe]`` = ``H_0``: the waves
    ``wr[qe + d] + i wi[qe + d] = H_d e^{i d phi}``, ``d = -qe..qe``, in rows over the partners."""
    for m in range(1, qe):  # H_{m+1} = (2 m / z) H_m - H_{m-1} (a real factor: conj(H) obeys it too)
        for el in range(count):
            f = 2.0 * m * zinv[el]
            hr[m + 1, el] = f * hr[m, el] - hr[m - 1, el]
            hi[m + 1, el] = f * hi[m, el] - hi[m - 1, el]
    sign = 1.0
    for q in range(1, qe + 1):  # e^{i q phi} by repeated products; H_{-q} e^{-i q phi} = (-1)^q H_q conj(e^{i q phi})
        sign = -sign
        for el in range(count):
            a = pr[el] * er[el] - pi[el] * ei[el]
            b = pr[el] * ei[el] + pi[el] * er[el]
            pr[el] = a
            pi[el] = b
            hre = hr[q, el]
            him = hi[q, el]
            wr[qe + q, el] = hre * a - him * b
            wi[qe + q, el] = hre * b + him * a
            wr[qe - q, el] = sign * (hre * a + him * b)
            wi[qe - q, el] = sign * (him * a - hre * b)


@njit(cache=True, inline="always")
def _row_waves(centers, h01, k, j, qe, conjugate, hr, hi, zinv, er, ei, pr, pi, wr, wi):
    """The waves of row ``j`` over every partner ``l``, by order difference: ``wr[qe + d, l] + i
    wi[qe + d, l] = H~_d(k r_jl) e^{i d phi_jl}`` for ``d = -qe..qe``, with ``H~ = H`` or, if
    ``conjugate``, ``conj(H)``; zero at ``l = j``. Real and imaginary parts in rows over ``l``, so
    that each loop over the partners vectorizes (the other arrays: (qe + 1, M) and (M,) scratch)."""
    m_count = centers.shape[0]
    sign_im = -1.0 if conjugate else 1.0
    for el in range(m_count):
        dx = centers[j, 0] - centers[el, 0]
        dy = centers[j, 1] - centers[el, 1]
        r = np.hypot(dx, dy)
        if el == j:  # any finite values: the column is zeroed below
            dx, dy, r = 1.0, 0.0, 1.0
        er[el] = dx / r
        ei[el] = dy / r
        zinv[el] = 1.0 / (k * r)
        hr[0, el] = h01[j, el, 0].real
        hi[0, el] = sign_im * h01[j, el, 0].imag
        if qe >= 1:
            hr[1, el] = h01[j, el, 1].real
            hi[1, el] = sign_im * h01[j, el, 1].imag
        pr[el] = 1.0
        pi[el] = 0.0
        wr[qe, el] = hr[0, el]
        wi[qe, el] = hi[0, el]
    recur_waves(m_count, qe, hr, hi, zinv, er, ei, pr, pi, wr, wi)
    for q in range(2 * qe + 1):
        wr[q, j] = 0.0
        wi[q, j] = 0.0


@njit(cache=True, parallel=True, fastmath=_REASSOCIATE)
def translate(centers, h01, k, nmax, x, adjoint, low):
    """The translation part of the Foldy-Lax operator applied to padded coefficients ``x`` (M, W).

    Forward (``adjoint`` False): ``y_{jn} = sum_{l != j} sum_m h_{m-n}(c_j - c_l) x_{lm}``, i.e.
    ``y = S x`` with ``(S_{jl})_{nm} = h_{m-n}(c_j - c_l)`` (Martin 2006, eq. 4.53). Adjoint:
    ``y = S^H x``, ``(S^H)_{(jn),(lm)} = conj(h_{n-m}(c_l - c_j)) = conj((-1)^{n-m} h_{n-m}(c_j - c_l))``,
    which at ``d = m - n`` is ``conj(H_d) e^{i d phi}`` (``h_{-d} = (-1)^d H_d e^{-i d phi}``, DLMF
    10.4.2): the forward waves with ``H`` conjugated and the phase kept.

    Rows ``j`` in parallel; each holds the waves of all its partners by order difference
    (:func:`_row_waves`, the orders ``|m - n| <= nmax + low`` only), and ``y_{jn} = sum_m sum_l
    w_{m-n, l} x_{lm}`` is a sum over the partners that vectorizes, three orders ``n`` at a time
    sharing each load of ``x`` (the M = 1,000 lattice of docs/benchmarks.md: solve, TSCS and gradient
    in 13.5 s against 31.2 s with the earlier pass over the pairs).

    Args:
        centers: (M, 2) m; h01: (M, M, 2) ``H_0, H_1`` of ``k |c_j - c_l|`` (diagonal unused);
        k: wavenumber (rad/m); nmax: highest order (W = 2 nmax + 1); x: (M, W) complex;
        low: the highest order ``|m|`` of ``x`` that may be non-zero (``nmax``: all; a lower one
            skips the rest, ``(2 low + 1) / W`` of the sums: the coarse level's products).
    """
    m_count = centers.shape[0]
    w = 2 * nmax + 1
    qe = nmax + low  # the highest |m - n| the product meets
    m_lo, m_hi = nmax - low, nmax + low + 1
    xr = np.ascontiguousarray(x.real.T)  # (W, M): the partners along rows
    xi = np.ascontiguousarray(x.imag.T)
    y = np.zeros((m_count, w), dtype=np.complex128)
    for j in prange(m_count):
        hr, hi, zinv, er, ei, pr, pi, wr, wi = wave_scratch(qe, m_count)
        _row_waves(centers, h01, k, j, qe, adjoint, hr, hi, zinv, er, ei, pr, pi, wr, wi)
        n0 = 0
        while n0 + 3 <= w:  # orders n0, n0 + 1, n0 + 2: d = m - n is qe + mm - n0 minus 0, 1, 2
            s0r = 0.0
            s0i = 0.0
            s1r = 0.0
            s1i = 0.0
            s2r = 0.0
            s2i = 0.0
            for mm in range(m_lo, m_hi):  # |mm - n| <= qe for every n: no order falls outside
                d = qe + mm - n0
                for el in range(m_count):
                    ar = xr[mm, el]
                    ai = xi[mm, el]
                    s0r += wr[d, el] * ar - wi[d, el] * ai
                    s0i += wr[d, el] * ai + wi[d, el] * ar
                    s1r += wr[d - 1, el] * ar - wi[d - 1, el] * ai
                    s1i += wr[d - 1, el] * ai + wi[d - 1, el] * ar
                    s2r += wr[d - 2, el] * ar - wi[d - 2, el] * ai
                    s2i += wr[d - 2, el] * ai + wi[d - 2, el] * ar
            y[j, n0] = complex(s0r, s0i)
            y[j, n0 + 1] = complex(s1r, s1i)
            y[j, n0 + 2] = complex(s2r, s2i)
            n0 += 3
        for n in range(n0, w):
            sr = 0.0
            si = 0.0
            for mm in range(m_lo, m_hi):
                d = qe + mm - n
                for el in range(m_count):
                    sr += wr[d, el] * xr[mm, el] - wi[d, el] * xi[mm, el]
                    si += wr[d, el] * xi[mm, el] + wi[d, el] * xr[mm, el]
            y[j, n] = complex(sr, si)
    return y


def coarse_translations(centers, h01, k, p):
    """The translation matrix between the orders ``|n| <= p`` of every pair, transposed: ``out[(l m),
    (j n)] = h_{m-n}(c_j - c_l)`` ((M w)^2, ``w = 2 p + 1``, padded order, zero blocks ``j = l``), so
    that ``out.T`` is the Fortran-ordered ``S`` of :func:`translate` restricted to those orders (LAPACK
    factorizes it in place, without a copy).

    Args:
        centers, h01, k: as in :func:`translate`; p: the highest order kept.
    """
    every = np.arange(centers.shape[0], dtype=np.int64)
    return coarse_block(centers, h01, k, p, every, every, True)


@njit(cache=True, parallel=True)
def coarse_block(centers, h01, k, p, rows, cols, transposed=False):
    """The block of ``S`` restricted to the orders ``|n| <= p`` between the cylinders ``rows`` and
    ``cols``: ``out[a w + n, b w + m] = h_{m-n}(c_{rows[a]} - c_{cols[b]})`` ((len(rows) w,
    len(cols) w), C order; zero where ``rows[a] = cols[b]``), or with ``transposed`` its transpose
    in C order; the hierarchical coarse level (:mod:`scatter._hodlr`) compresses it block by block.

    Args:
        centers, k, p: as in :func:`coarse_translations`; h01: (len(rows), len(cols), 2) ``H_0, H_1``
            of ``k |c_{rows[a]} - c_{cols[b]}|`` (the block's own, so that no ``M x M`` table is
            needed); rows, cols: cylinder indices (int64).
    """
    w = 2 * p + 1
    qmax = 2 * p
    if transposed:
        out = np.zeros((cols.size * w, rows.size * w), dtype=np.complex128)
    else:
        out = np.zeros((rows.size * w, cols.size * w), dtype=np.complex128)
    for a in prange(rows.size):  # each thread writes the rows (or columns) of its own cylinder
        j = rows[a]
        hbuf = np.empty(qmax + 2, dtype=np.complex128)
        wav = np.empty(2 * qmax + 1, dtype=np.complex128)
        for b in range(cols.size):
            el = cols[b]
            if j == el:
                continue
            dx = centers[j, 0] - centers[el, 0]
            dy = centers[j, 1] - centers[el, 1]
            _waves(h01[a, b, 0], h01[a, b, 1], dx, dy, k, qmax, hbuf, wav)
            for n in range(w):
                for mm in range(w):
                    if transposed:
                        out[b * w + mm, a * w + n] = wav[qmax + mm - n]
                    else:
                        out[a * w + n, b * w + mm] = wav[qmax + mm - n]
    return out


@njit(cache=True, parallel=True)
def translation_gradient(centers, h01, k, nmax, mu, b, chunks):
    """``sum_l G_{jl} - sum_l G_{lj}`` (M, 2) complex, with ``G_{jl} = sum_q C_{jl,q} grad h_q(c_j - c_l)``,
    ``C_{jl,q} = sum_n mu_{jn} b_{l,n+q}``, ``q = -2 nmax..2 nmax``, and
    ``grad h_q = ((k/2)(h_{q-1} - h_{q+1}), (ik/2)(h_{q-1} + h_{q+1}))`` (:mod:`scatter.bessel`): the
    centre gradient's translation term is ``2 Re`` of it (:mod:`scatter.gradients`).

    One pass over the ordered pairs: each ``G_{jl}`` is added to row ``j`` and subtracted from row
    ``l``; the rows ``j`` are split into ``chunks`` blocks run in parallel, each with its own
    (M, 2) accumulator for the subtracted part, summed at the end (no two threads write one entry).

    Args:
        mu: (M, W) ``conj(lam) T``; b: (M, W) scattered coefficients; h01: (M, M, 2) as in :func:`translate`.
    """
    m_count = centers.shape[0]
    w = 2 * nmax + 1
    qmax = 2 * nmax + 1
    rows = np.zeros((m_count, 2), dtype=np.complex128)
    cols = np.zeros((chunks, m_count, 2), dtype=np.complex128)
    step = (m_count + chunks - 1) // chunks
    for chunk in prange(chunks):
        hbuf = np.empty(qmax + 1, dtype=np.complex128)
        wav = np.empty(2 * qmax + 1, dtype=np.complex128)
        for j in range(chunk * step, min(m_count, (chunk + 1) * step)):
            gx_row = complex(0.0, 0.0)
            gy_row = complex(0.0, 0.0)
            for el in range(m_count):
                if el == j:
                    continue
                _pair_waves(centers, h01, j, el, k, qmax, hbuf, wav)
                gx = complex(0.0, 0.0)
                gy = complex(0.0, 0.0)
                for qi in range(-(qmax - 1), qmax):
                    c = complex(0.0, 0.0)
                    for n in range(max(0, -qi), min(w, w - qi)):  # n + q within the padded orders
                        c += mu[j, n] * b[el, n + qi]
                    lo = wav[qmax + qi - 1]
                    hi = wav[qmax + qi + 1]
                    gx += c * (lo - hi)
                    gy += c * (lo + hi)
                gx_row += gx
                gy_row += gy
                cols[chunk, el, 0] += gx
                cols[chunk, el, 1] += gy
            rows[j, 0] = gx_row
            rows[j, 1] = gy_row
    out = rows - cols.sum(axis=0)
    out[:, 0] *= 0.5 * k
    out[:, 1] *= 0.5j * k
    return out


def pair_hankels(centers: np.ndarray, k: float) -> np.ndarray:
    """(M, M, 2) ``H_0, H_1`` of ``k |c_j - c_l|`` (Cephes via scipy; the diagonal left at 0)."""
    m = len(centers)
    out = np.zeros((m, m, 2), dtype=np.complex128)
    i, j = np.triu_indices(m, 1)
    h = hankel_orders(k * np.hypot(*(centers[i] - centers[j]).T), 1)
    out[i, j] = out[j, i] = h
    return out


def block_hankels(centers: np.ndarray, rows: np.ndarray, cols: np.ndarray, k: float) -> np.ndarray:
    """(len(rows), len(cols), 2) ``H_0, H_1`` of ``k |c_rows - c_cols|`` (a cylinder with itself: 0)."""
    z = k * np.hypot(*(centers[rows][:, None, :] - centers[cols][None, :, :]).transpose(2, 0, 1))
    same = z == 0.0
    out = hankel_orders(np.where(same, 1.0, z), 1)
    out[same] = 0.0
    return out


class DirectProduct:
    """The translation product ``S x`` (and ``S^H x``) summed over every pair by :func:`translate`,
    from a table of every pair's ``H_0, H_1`` (``O(M^2)`` numbers, ``O(M^2 N^2)`` work per product;
    exact to rounding). A product of :data:`scatter.iterative.PRODUCTS`.

    Args:
        centers: (M, 2) m; radii: (M,) m (unused: the pair sum needs no boxes); k: wavenumber
            (rad/m); nmax: the highest order of the vectors it is applied to; tol: unused (exact).
    """

    def __init__(self, centers, radii, k: float, nmax: int, tol: float):
        self.centers, self.k, self.nmax = centers, k, int(nmax)
        self.h01 = pair_hankels(centers, k)

    def apply(self, x: np.ndarray, adjoint: bool = False, low: int | None = None) -> np.ndarray:
        """``S x`` (or ``S^H x``) for padded ``x`` (M, 2 nmax + 1) whose orders above ``low`` are zero."""
        low = self.nmax if low is None else int(low)
        if not 0 <= low <= self.nmax:  # the compiled loop does not check its bounds
            raise ValueError(f"low must be an order in 0..{self.nmax} (the highest of the system); got {low}")
        return translate(self.centers, self.h01, self.k, self.nmax, np.ascontiguousarray(x), adjoint, low)

    def translation_gradient(self, mu: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The centre gradient's translation term (:func:`translation_gradient`) for ``mu`` and the
        scattered coefficients ``b``, one pass over the ordered pairs."""
        from numba import get_num_threads

        chunks = max(1, min(len(self.centers), 4 * get_num_threads()))  # a few blocks per thread balance the load
        return translation_gradient(self.centers, self.h01, self.k, self.nmax, mu, b, chunks)

    def pair_hankels(self, rows: np.ndarray | None = None, cols: np.ndarray | None = None) -> np.ndarray:
        """``H_0, H_1`` of the pairs between ``rows`` and ``cols`` (None: every cylinder), from the table."""
        return self.h01 if rows is None and cols is None else self.h01[np.ix_(rows, cols)]
