"""Compiled loops of :mod:`scatter.iterative`: Graf translations between every pair of cylinders,
computed on the fly, so that the ``M x M`` blocks of the Foldy-Lax matrix are never stored.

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


@njit(cache=True, parallel=True)
def translate(centers, h01, k, nmax, x, adjoint, low):
    """The translation part of the Foldy-Lax operator applied to padded coefficients ``x`` (M, W).

    Forward (``adjoint`` False): ``y_{jn} = sum_{l != j} sum_m h_{m-n}(c_j - c_l) x_{lm}``, i.e.
    ``y = S x`` with ``(S_{jl})_{nm} = h_{m-n}(c_j - c_l)`` (Martin 2006, eq. 4.53). Adjoint:
    ``y = S^H x``, ``(S^H)_{(jn),(lm)} = conj(h_{n-m}(c_l - c_j)) = conj((-1)^{n-m} h_{n-m}(c_j - c_l))``.

    Args:
        centers: (M, 2) m; h01: (M, M, 2) ``H_0, H_1`` of ``k |c_j - c_l|`` (diagonal unused);
        k: wavenumber (rad/m); nmax: highest order (W = 2 nmax + 1); x: (M, W) complex;
        low: the highest order ``|m|`` of ``x`` that may be non-zero (``nmax``: all; a lower one
            skips the rest, ``(2 low + 1) / W`` of the work: the coarse level's products).
    """
    m_count = centers.shape[0]
    w = 2 * nmax + 1
    qmax = 2 * nmax
    m_lo, m_hi = nmax - low, nmax + low + 1
    y = np.zeros((m_count, w), dtype=np.complex128)
    for j in prange(m_count):
        hbuf = np.empty(qmax + 1, dtype=np.complex128)
        wav = np.empty(2 * qmax + 1, dtype=np.complex128)
        acc = np.zeros(w, dtype=np.complex128)
        for el in range(m_count):
            if el == j:
                continue
            _pair_waves(centers, h01, j, el, k, qmax, hbuf, wav)
            if adjoint:
                for n in range(w):
                    s = complex(0.0, 0.0)
                    for mm in range(m_lo, m_hi):
                        d = n - mm  # order n - m; (-1)^(n-m)
                        v = wav[qmax + d].conjugate()
                        s += (-v if d % 2 else v) * x[el, mm]
                    acc[n] += s
            else:
                for n in range(w):
                    s = complex(0.0, 0.0)
                    for mm in range(m_lo, m_hi):
                        s += wav[qmax + mm - n] * x[el, mm]
                    acc[n] += s
        y[j] = acc
    return y


@njit(cache=True, parallel=True)
def coarse_translations(centers, h01, k, p):
    """The translation matrix between the orders ``|n| <= p`` of every pair, transposed: ``out[(l m),
    (j n)] = h_{m-n}(c_j - c_l)`` ((M w)^2, ``w = 2 p + 1``, padded order, zero blocks ``j = l``), so
    that ``out.T`` is the Fortran-ordered ``S`` of :func:`translate` restricted to those orders (LAPACK
    factorizes it in place, without a copy).

    Args:
        centers, h01, k: as in :func:`translate`; p: the highest order kept.
    """
    m_count = centers.shape[0]
    w = 2 * p + 1
    qmax = 2 * p
    out = np.zeros((m_count * w, m_count * w), dtype=np.complex128)
    for el in prange(m_count):
        hbuf = np.empty(qmax + 2, dtype=np.complex128)
        wav = np.empty(2 * qmax + 1, dtype=np.complex128)
        for j in range(m_count):
            if j == el:
                continue
            _pair_waves(centers, h01, j, el, k, qmax, hbuf, wav)
            for mm in range(w):
                for n in range(w):
                    out[el * w + mm, j * w + n] = wav[qmax + mm - n]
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
