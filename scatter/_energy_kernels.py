"""Compiled loops of :mod:`scatter.energy`: multipole fields and projections at boundary nodes.

Per node and cylinder the Hankel functions ``H_0..H_{N+2}`` come from the upward recurrence
(DLMF 10.6.1) started from ``H_0, H_1`` computed outside (scipy), and ``e^{i n theta}`` from
repeated products, so no table of size nodes x cylinders x orders is ever stored.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_MAX_ORDER = 128


@njit(cache=True, inline="always")
def _hankels(h0, h1, z, top, buf):
    buf[0] = h0
    buf[1] = h1
    for m in range(1, top):
        buf[m + 1] = (2.0 * m / z) * buf[m] - buf[m - 1]


@njit(cache=True, inline="always")
def _node(points, normals, centers, h01, j, q, k, top, buf):
    """Polar geometry of node q about centre j, with ``buf`` = H_0..H_top of ``k r``: returns
    ``r, k r, n . e_r, n . e_theta, e^{i theta}``."""
    dx = points[q, 0] - centers[j, 0]
    dy = points[q, 1] - centers[j, 1]
    r = np.hypot(dx, dy)
    z = k * r
    _hankels(h01[j, q, 0], h01[j, q, 1], z, top, buf)
    cr, sr = dx / r, dy / r
    return r, z, normals[q, 0] * cr + normals[q, 1] * sr, normals[q, 1] * cr - normals[q, 0] * sr, complex(cr, sr)


@njit(cache=True)
def boundary_fields(points, normals, centers, h01, coeffs, orders, k):
    """``u, d_n u, u_k, d_n u_k`` (Q,) complex at nodes ``points`` (Q, 2) with normals (Q, 2) for
    ``u = sum_{jn} coeffs[j, n + N] h_n(x - c_j)``; ``h01`` (M, Q, 2) holds ``H_0, H_1`` of ``k r``.

    Orders ``+n`` and ``-n`` share ``|H_n|`` (``H_{-n} = (-1)^n H_n``, likewise ``H'``) and conjugate
    phases, so each pair is one iteration.
    """
    q_n, m_n = points.shape[0], centers.shape[0]
    nmax = (coeffs.shape[1] - 1) // 2
    u = np.zeros(q_n, np.complex128)
    du = np.zeros(q_n, np.complex128)
    uk = np.zeros(q_n, np.complex128)
    duk = np.zeros(q_n, np.complex128)
    buf = np.empty(_MAX_ORDER + 3, np.complex128)
    for j in range(m_n):
        nj = orders[j]
        for q in range(q_n):
            r, z, nr, nt, e1 = _node(points, normals, centers, h01, j, q, k, nj + 1, buf)
            acc0 = 0j
            acc1 = 0j
            acc2 = 0j
            acc3 = 0j
            e = complex(1.0, 0.0)
            sgn = 1.0
            for n in range(0, nj + 1):
                h = buf[n]
                hd = 0.5 * (buf[n - 1] - buf[n + 1]) if n > 0 else -buf[1]
                ap = coeffs[j, n + nmax] * e
                am = sgn * coeffs[j, nmax - n] * e.conjugate() if n > 0 else 0j
                sm, df = ap + am, ap - am
                acc0 += h * sm
                acc1 += (nr * k) * hd * sm + (nt * n / r) * 1j * h * df
                acc2 += r * hd * sm
                acc3 += (-nr * (z - n * n / z)) * h * sm + (nt * n) * 1j * hd * df
                e = e * e1
                sgn = -sgn
            u[q] += acc0
            du[q] += acc1
            uk[q] += acc2
            duk[q] += acc3
    return u, du, uk, duk


@njit(cache=True)
def boundary_projections(points, normals, centers, h01, orders, nmax, k, a, b):
    """``g[j, n + nmax] = sum_q conj(h_n) a_q - conj(d_n h_n) b_q`` about each centre for
    ``|n| <= orders[j]``, complex (M, 2 nmax + 1)."""
    q_n, m_n = points.shape[0], centers.shape[0]
    g = np.zeros((m_n, 2 * nmax + 1), np.complex128)
    buf = np.empty(_MAX_ORDER + 3, np.complex128)
    for j in range(m_n):
        nj = orders[j]
        for q in range(q_n):
            r, _, nr, nt, e1 = _node(points, normals, centers, h01, j, q, k, nj + 1, buf)
            e = complex(1.0, 0.0)
            sgn = 1.0
            aq, bq = a[q], b[q]
            for n in range(0, nj + 1):
                h = buf[n]
                hd = 0.5 * (buf[n - 1] - buf[n + 1]) if n > 0 else -buf[1]
                ha = h.conjugate() * aq
                radial = ((nr * k) * hd).conjugate() * bq
                angular = ((nt * n / r) * 1j * h).conjugate() * bq
                g[j, nmax + n] += e.conjugate() * (ha - radial - angular)
                if n > 0:
                    g[j, nmax - n] += sgn * e * (ha - radial + angular)
                e = e * e1
                sgn = -sgn
    return g
