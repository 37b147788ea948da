"""Compiled stencil kernels (Numba, ``prange`` over rows, float32 state, denormals flushed).

Staggered 4th-order differences ``D f = (9/8)(f_{+1/2} - f_{-1/2}) - (1/24)(f_{+3/2} - f_{-3/2})``
(Levander 1988). Next to rigid and soft cylinders they blend into 2nd order with a weight ``w`` per
face (1 in open fluid, 0 at the surface): the gradient on a face is ``G p = d1 + w (d1/8 - d3/24)``
and the divergence in a cell ``D v = d1 v + d1(w v)/8 - d3(w v)/24``, so that ``D = -G^T`` and the
scheme conserves energy exactly as without blending. The outer wall uses 2nd order.
Coefficients arrive pre-multiplied by ``dt / dx``.

Velocity:  ``v = a v - f b D p``       (``a, f`` the PML factors of the face's row or column)
Pressure:  ``p -= k (Dx vx + Dy vy)``  in Omega, split ``px, py`` with their own factors in the PML.
The pressure sweep also accumulates, row by row (float32 within a row, float64 across rows), the
energies of Omega's cells
``sum (p - p_inc)^2``, the same over the focus rectangle weighted by the cells' area fractions in it,
``sum fy_j fx_i (p - p_inc)^2``, and ``sum p_inc^2``.
"""

from __future__ import annotations

import platform

import numba as nb
import numpy as np
from numba import prange

__all__ = ["add_source", "accumulate_dft", "flush_denormals", "restore_denormals"]

C1 = np.float32(9.0 / 8.0)
C3 = np.float32(-1.0 / 24.0)
EIGHTH = np.float32(1.0 / 8.0)
F24 = np.float32(1.0 / 24.0)

if platform.machine().lower() in ("x86_64", "amd64", "i686", "x86"):
    from llvmlite import ir
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    def _csr_fn(builder, name):
        fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(8).as_pointer()])
        return cgutils.get_or_insert_function(builder.module, fnty, name)

    @intrinsic
    def _ftz_on(typingctx):
        """Set FTZ and DAZ in this thread's MXCSR; return the previous MXCSR."""

        def codegen(context, builder, signature, args):
            i32 = ir.IntType(32)
            slot = cgutils.alloca_once(builder, i32)
            ptr = builder.bitcast(slot, ir.IntType(8).as_pointer())
            builder.call(_csr_fn(builder, "llvm.x86.sse.stmxcsr"), [ptr])
            old = builder.load(slot)
            builder.store(builder.or_(old, ir.Constant(i32, 0x8040)), slot)
            builder.call(_csr_fn(builder, "llvm.x86.sse.ldmxcsr"), [ptr])
            return old

        return types.int32(), codegen

    @intrinsic
    def _csr_restore(typingctx, value):
        """Write ``value`` back to this thread's MXCSR."""

        def codegen(context, builder, signature, args):
            slot = cgutils.alloca_once(builder, ir.IntType(32))
            builder.store(args[0], slot)
            builder.call(_csr_fn(builder, "llvm.x86.sse.ldmxcsr"), [builder.bitcast(slot, ir.IntType(8).as_pointer())])
            return context.get_dummy_value()

        return types.void(types.int32), codegen

    @nb.njit(cache=True, inline="always")
    def flush_denormals():
        """Flush denormals to zero in this thread (they cost ~100 cycles per operation on many
        x86 cores); returns the state to hand back to :func:`restore_denormals`, so the calling
        thread (the Python main thread takes part in ``prange``) keeps IEEE semantics afterwards."""
        return _ftz_on()

    @nb.njit(cache=True, inline="always")
    def restore_denormals(state):
        _csr_restore(state)
else:  # pragma: no cover - other architectures keep IEEE denormals

    @nb.njit(cache=True, inline="always")
    def flush_denormals():
        return np.int32(0)

    @nb.njit(cache=True, inline="always")
    def restore_denormals(state):
        pass


# Every inner loop below reads and writes through row views that share the loop index; shifted
# loads from the array being written would look like a loop-carried dependence to LLVM and stop
# vectorization (measured: 9x slower).


@nb.njit(inline="always", fastmath=True)
def _blended(d1, d3, w):
    """4th-order staggered difference from the one- and three-half-cell differences, blended to
    2nd order by the weight w (w = 1 gives 9/8 d1 - 1/24 d3)."""
    return d1 + w * (EIGHTH * d1 - F24 * d3)


@nb.njit(parallel=True, fastmath=True, cache=True)
def _velocity(p, vx, vy, bx, by, wx, wy, ax, fx, ay, fy, blend):
    n = p.shape[0]
    m = n - 3
    a_in, f_in = ax[2 : n - 1], fx[2 : n - 1]
    for j in prange(n):
        csr = flush_denormals()
        p0, pm1, pp1, pm2 = p[j, 2 : n - 1], p[j, 1 : n - 2], p[j, 3:n], p[j, 0 : n - 3]
        v, b, w = vx[j, 2 : n - 1], bx[j, 2 : n - 1], wx[j, 2 : n - 1]
        if blend:  # two loops, not a branch in one (see _pressure)
            for i in range(m):
                v[i] = a_in[i] * v[i] - f_in[i] * b[i] * _blended(p0[i] - pm1[i], pp1[i] - pm2[i], w[i])
        else:
            for i in range(m):
                v[i] = a_in[i] * v[i] - f_in[i] * b[i] * (C1 * (p0[i] - pm1[i]) + C3 * (pp1[i] - pm2[i]))
        for i in (1, n - 1):
            vx[j, i] = ax[i] * vx[j, i] - fx[i] * bx[j, i] * (p[j, i] - p[j, i - 1])
        restore_denormals(csr)
    for j in prange(1, n):
        csr = flush_denormals()
        a, f = ay[j], fy[j]
        p0, pm1, v, b, w = p[j], p[j - 1], vy[j], by[j], wy[j]
        if 2 <= j <= n - 2:
            pp1, pm2 = p[j + 1], p[j - 2]
            if blend:
                for i in range(n):
                    v[i] = a * v[i] - f * b[i] * _blended(p0[i] - pm1[i], pp1[i] - pm2[i], w[i])
            else:
                for i in range(n):
                    v[i] = a * v[i] - f * b[i] * (C1 * (p0[i] - pm1[i]) + C3 * (pp1[i] - pm2[i]))
        else:
            for i in range(n):
                v[i] = a * v[i] - f * b[i] * (p0[i] - pm1[i])
        restore_denormals(csr)


@nb.njit(inline="always", fastmath=True)
def _split_edge(p, px, py, vx, vy, kp, apx, fpx, a_y, f_y, j, i, row4):
    """One PML cell at the outer wall column (2nd order across x). Cylinders never reach the PML,
    so the stencils here need no order blending."""
    ddx = vx[j, i + 1] - vx[j, i]
    d1 = vy[j + 1, i] - vy[j, i]
    ddy = C1 * d1 + C3 * (vy[j + 2, i] - vy[j - 1, i]) if row4 else d1
    k = kp[j, i]
    px[j, i] = apx[i] * px[j, i] - fpx[i] * k * ddx
    py[j, i] = a_y * py[j, i] - f_y * k * ddy
    p[j, i] = px[j, i] + py[j, i]


@nb.njit(inline="always", fastmath=True)
def _split_range(p, px, py, vx, vy, kp, apx, fpx, a_y, f_y, j, i0, i1, row4):
    """PML cells i0 <= i < i1 of row j (1 <= i0, i1 <= n - 1): 4th order across x."""
    m = i1 - i0
    x1, x0, x2, xm = vx[j, i0 + 1 : i1 + 1], vx[j, i0:i1], vx[j, i0 + 2 : i1 + 2], vx[j, i0 - 1 : i1 - 1]
    y1, y0 = vy[j + 1, i0:i1], vy[j, i0:i1]
    y2 = vy[j + 2, i0:i1] if row4 else y1
    ym = vy[j - 1, i0:i1] if row4 else y0
    k = kp[j, i0:i1]
    qx, qy, pr = px[j, i0:i1], py[j, i0:i1], p[j, i0:i1]
    a_x, f_x = apx[i0:i1], fpx[i0:i1]
    for i in range(m):
        ddx = C1 * (x1[i] - x0[i]) + C3 * (x2[i] - xm[i])
        e1 = y1[i] - y0[i]
        ddy = C1 * e1 + C3 * (y2[i] - ym[i]) if row4 else e1
        a = a_x[i] * qx[i] - f_x[i] * k[i] * ddx
        b = a_y * qy[i] - f_y * k[i] * ddy
        qx[i] = a
        qy[i] = b
        pr[i] = a + b


@nb.njit(parallel=True, fastmath=True, cache=True)
def _pressure(p, px, py, vx, vy, kp, wx, wy, apx, fpx, apy, fpy, npml, pinc, e_sc, e_focus, e_inc, focus, blend):
    """Pressure update. With ``blend`` the divergence weights each face's velocity by that face's
    4th-order weight, ``D v = d1 v + d1(w v)/8 - d3(w v)/24``, the exact negative transpose of the
    blended gradient: the semi-discrete operator stays self-adjoint (real frequencies, no growth).

    Row sums (no ``dA``) land in ``e_sc``, ``e_focus`` and ``e_inc`` (n,). The focus sum of Omega's
    row ``j`` is ``fy[j] sum_i fx[i] (p - p_inc)^2`` over the columns ``i0 <= i < i1`` (rows
    ``j0 <= j < j1``, indices into Omega; ``focus`` a :class:`~scatter.fdtd.records.FocusArgs`, its
    weights 1 strictly inside): the columns are summed unweighted in float32, then the two cut end
    columns corrected by ``(fx - 1) (p - p_inc)^2`` in float64. No branch or load enters the loop,
    and weights of exactly 1 and 0 (the default quadrant) leave the sum bit for bit the plain one."""
    n = p.shape[0]
    lo, hi = npml, n - npml
    fx, fy, i0, i1, j0, j1 = focus.fx, focus.fy, focus.i0, focus.i1, focus.j0, focus.j1
    for j in prange(n):
        csr = flush_denormals()
        a_y, f_y = apy[j], fpy[j]
        row4 = 1 <= j <= n - 2
        _split_edge(p, px, py, vx, vy, kp, apx, fpx, a_y, f_y, j, 0, row4)
        _split_edge(p, px, py, vx, vy, kp, apx, fpx, a_y, f_y, j, n - 1, row4)
        if not (lo <= j < hi):
            _split_range(p, px, py, vx, vy, kp, apx, fpx, a_y, f_y, j, 1, n - 1, row4)
            e_sc[j] = 0.0
            e_focus[j] = 0.0
            e_inc[j] = 0.0
            restore_denormals(csr)
            continue
        _split_range(p, px, py, vx, vy, kp, apx, fpx, a_y, f_y, j, 1, lo, row4)
        _split_range(p, px, py, vx, vy, kp, apx, fpx, a_y, f_y, j, hi, n - 1, row4)
        m = hi - lo
        x1, x0, x2, xm = vx[j, lo + 1 : hi + 1], vx[j, lo:hi], vx[j, lo + 2 : hi + 2], vx[j, lo - 1 : hi - 1]
        y1, y0, y2, ym = vy[j + 1, lo:hi], vy[j, lo:hi], vy[j + 2, lo:hi], vy[j - 1, lo:hi]
        wx1, wx0, wx2, wxm = wx[j, lo + 1 : hi + 1], wx[j, lo:hi], wx[j, lo + 2 : hi + 2], wx[j, lo - 1 : hi - 1]
        wy1, wy0, wy2, wym = wy[j + 1, lo:hi], wy[j, lo:hi], wy[j + 2, lo:hi], wy[j - 1, lo:hi]
        pr, k, q = p[j, lo:hi], kp[j, lo:hi], pinc[j - lo]
        s_sc = np.float32(0.0)
        s_in = np.float32(0.0)
        # two loops rather than a branch inside one: LLVM would not unswitch it (measured 5x slower)
        if blend:
            for i in range(m):
                d1 = x1[i] - x0[i] + y1[i] - y0[i]
                e1 = wx1[i] * x1[i] - wx0[i] * x0[i] + wy1[i] * y1[i] - wy0[i] * y0[i]
                e3 = wx2[i] * x2[i] - wxm[i] * xm[i] + wy2[i] * y2[i] - wym[i] * ym[i]
                val = pr[i] - k[i] * (d1 + EIGHTH * e1 - F24 * e3)
                pr[i] = val
                d = val - q[i]
                s_sc += d * d
                s_in += q[i] * q[i]
        else:
            for i in range(m):
                val = pr[i] - k[i] * (C1 * (x1[i] - x0[i] + y1[i] - y0[i]) + C3 * (x2[i] - xm[i] + y2[i] - ym[i]))
                pr[i] = val
                d = val - q[i]
                s_sc += d * d
                s_in += q[i] * q[i]
        e_fo = 0.0
        if lo + j0 <= j < lo + j1:
            s_fo = np.float32(0.0)
            for i in range(i0, i1):
                d = pr[i] - q[i]
                s_fo += d * d
            d = pr[i0] - q[i0]
            e_fo = s_fo + (fx[i0] - 1.0) * d * d
            if i1 - 1 > i0:
                d = pr[i1 - 1] - q[i1 - 1]
                e_fo += (fx[i1 - 1] - 1.0) * d * d
            e_fo *= fy[j - lo]
        e_sc[j] = s_sc
        e_focus[j] = e_fo
        e_inc[j] = s_in
        restore_denormals(csr)


@nb.njit(cache=True)
def add_source(p, j0, i0, g, value):
    """``p[j0:, i0:] += value * g`` over the source patch (value = dt c0^2 A Q(t_{n+1/2}) ...)."""
    ny, nx = g.shape
    for j in range(ny):
        for i in range(nx):
            p[j0 + j, i0 + i] += np.float32(value * g[j, i])


@nb.njit(parallel=True, cache=True)
def accumulate_dft(p, re, im, c, s):
    """``re += c p``, ``im += s p`` in float64 (a single-bin DFT term)."""
    n0, n1 = p.shape
    for j in prange(n0):
        for i in range(n1):
            v = np.float64(p[j, i])
            re[j, i] += c * v
            im[j, i] += s * v
