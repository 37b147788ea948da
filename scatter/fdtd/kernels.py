"""Compiled stencil kernels (Numba, ``prange`` over rows, float32 state, denormals flushed).

Staggered 4th-order differences ``D f = (9/8)(f_{+1/2} - f_{-1/2}) - (1/24)(f_{+3/2} - f_{-3/2})``
(Levander 1988), written as ``D = d1 + w (d1/8 - d3/24)`` with ``d1, d3`` the differences over one
and three half-cells and ``w`` the 4th-order weight: 1 in open fluid, blending to 0 (2nd order)
next to rigid and soft cylinders and at the outer wall. Coefficients arrive pre-multiplied by
``dt / dx``.

Velocity:  ``v = a v - f b D p``       (``a, f`` the PML factors of the face's row or column)
Pressure:  ``p -= k (Dx vx + Dy vy)``  in Omega, split ``px, py`` with their own factors in the PML.
The pressure sweep also accumulates, row by row in float64, the energies of Omega's cells
``sum (p - p_inc)^2``, the same over the focus quadrant, and ``sum p_inc^2``.
"""

from __future__ import annotations

import platform

import numba as nb
import numpy as np
from numba import prange

__all__ = ["velocity_kernel", "pressure_kernel", "add_source", "accumulate_dft", "flush_denormals"]

C1 = np.float32(9.0 / 8.0)
C3 = np.float32(-1.0 / 24.0)
EIGHTH = np.float32(1.0 / 8.0)
F24 = np.float32(1.0 / 24.0)

if platform.machine().lower() in ("x86_64", "amd64", "i686", "x86"):
    from llvmlite import ir
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    @intrinsic
    def _ftz(typingctx):
        """Set FTZ and DAZ in this thread's MXCSR (denormal floats cost ~100 cycles each)."""

        def codegen(context, builder, signature, args):
            i32 = ir.IntType(32)
            slot = cgutils.alloca_once(builder, i32)
            i8p = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [i8p])
            st = cgutils.get_or_insert_function(builder.module, fnty, "llvm.x86.sse.stmxcsr")
            ld = cgutils.get_or_insert_function(builder.module, fnty, "llvm.x86.sse.ldmxcsr")
            ptr = builder.bitcast(slot, i8p)
            builder.call(st, [ptr])
            builder.store(builder.or_(builder.load(slot), ir.Constant(i32, 0x8040)), slot)
            builder.call(ld, [ptr])
            return context.get_dummy_value()

        return types.void(), codegen

    @nb.njit(cache=True)
    def flush_denormals():
        _ftz()
else:  # pragma: no cover - other architectures keep IEEE denormals

    @nb.njit(cache=True)
    def flush_denormals():
        pass


def _make_velocity(blend: bool):
    @nb.njit(parallel=True, fastmath=True, cache=True)
    def kernel(p, vx, vy, bx, by, wx, wy, ax, fx, ay, fy):
        n = p.shape[0]
        for j in prange(n):
            flush_denormals()
            row = p[j]
            for i in range(2, n - 1):
                d1 = row[i] - row[i - 1]
                d3 = row[i + 1] - row[i - 2]
                if blend:
                    d = d1 + wx[j, i] * (EIGHTH * d1 - F24 * d3)
                else:
                    d = C1 * d1 + C3 * d3
                vx[j, i] = ax[i] * vx[j, i] - fx[i] * bx[j, i] * d
            for i in (1, n - 1):
                vx[j, i] = ax[i] * vx[j, i] - fx[i] * bx[j, i] * (row[i] - row[i - 1])
        for j in prange(1, n):
            flush_denormals()
            a, f = ay[j], fy[j]
            if 2 <= j <= n - 2:
                for i in range(n):
                    d1 = p[j, i] - p[j - 1, i]
                    d3 = p[j + 1, i] - p[j - 2, i]
                    if blend:
                        d = d1 + wy[j, i] * (EIGHTH * d1 - F24 * d3)
                    else:
                        d = C1 * d1 + C3 * d3
                    vy[j, i] = a * vy[j, i] - f * by[j, i] * d
            else:
                for i in range(n):
                    vy[j, i] = a * vy[j, i] - f * by[j, i] * (p[j, i] - p[j - 1, i])

    return kernel


def _make_pressure(blend: bool):
    @nb.njit(inline="always", fastmath=True)
    def diff(f_m1, f_0, f_1, f_2, w, fourth):
        """Staggered difference at a node from values at -3/2, -1/2, +1/2, +3/2 half-cells."""
        d1 = f_1 - f_0
        if not fourth:
            return d1
        d3 = f_2 - f_m1
        if blend:
            return d1 + w * (EIGHTH * d1 - F24 * d3)
        return C1 * d1 + C3 * d3

    @nb.njit(inline="always", fastmath=True)
    def split(p, px, py, vx, vy, kp, wp, apx, fpx, a_y, f_y, j, i, n, row4):
        col4 = 1 <= i <= n - 2
        w = wp[j, i] if blend else np.float32(1.0)
        ddx = diff(vx[j, i - 1] if col4 else np.float32(0.0), vx[j, i], vx[j, i + 1],
                   vx[j, i + 2] if col4 else np.float32(0.0), w, col4)
        ddy = diff(vy[j - 1, i] if row4 else np.float32(0.0), vy[j, i], vy[j + 1, i],
                   vy[j + 2, i] if row4 else np.float32(0.0), w, row4)
        k = kp[j, i]
        px[j, i] = apx[i] * px[j, i] - fpx[i] * k * ddx
        py[j, i] = a_y * py[j, i] - f_y * k * ddy
        p[j, i] = px[j, i] + py[j, i]

    @nb.njit(parallel=True, fastmath=True, cache=True)
    def kernel(p, px, py, vx, vy, kp, wp, apx, fpx, apy, fpy, npml, pinc, e_sc, e_focus, e_inc):
        n = p.shape[0]
        lo, hi = npml, n - npml
        half = lo + (hi - lo) // 2
        for j in prange(n):
            flush_denormals()
            a_y, f_y = apy[j], fpy[j]
            row4 = 1 <= j <= n - 2
            if not (lo <= j < hi):
                for i in range(n):
                    split(p, px, py, vx, vy, kp, wp, apx, fpx, a_y, f_y, j, i, n, row4)
                e_sc[j] = 0.0
                e_focus[j] = 0.0
                e_inc[j] = 0.0
                continue
            for i in range(lo):
                split(p, px, py, vx, vy, kp, wp, apx, fpx, a_y, f_y, j, i, n, row4)
            for i in range(hi, n):
                split(p, px, py, vx, vy, kp, wp, apx, fpx, a_y, f_y, j, i, n, row4)
            s_sc = 0.0
            s_fo = 0.0
            s_in = 0.0
            jo = j - lo
            pr, kr, v0, v1, vm, vp = p[j], kp[j], vy[j], vy[j + 1], vy[j - 1], vy[j + 2]
            xr = vx[j]
            for i in range(lo, hi):
                d1 = xr[i + 1] - xr[i] + v1[i] - v0[i]
                d3 = xr[i + 2] - xr[i - 1] + vp[i] - vm[i]
                if blend:
                    div = d1 + wp[j, i] * (EIGHTH * d1 - F24 * d3)
                else:
                    div = C1 * d1 + C3 * d3
                val = pr[i] - kr[i] * div
                pr[i] = val
                q = pinc[jo, i - lo]
                d = np.float64(val - q)
                s_sc += d * d
                s_in += np.float64(q) * np.float64(q)
            if j >= half:
                for i in range(half, hi):
                    d = np.float64(pr[i] - pinc[jo, i - lo])
                    s_fo += d * d
            e_sc[j] = s_sc
            e_focus[j] = s_fo
            e_inc[j] = s_in

    return kernel


_VELOCITY = {False: _make_velocity(False), True: _make_velocity(True)}
_PRESSURE = {False: _make_pressure(False), True: _make_pressure(True)}


def velocity_kernel(blend: bool):
    """The velocity update, with (``blend=True``) or without per-face order weights."""
    return _VELOCITY[bool(blend)]


def pressure_kernel(blend: bool):
    """The pressure update with fused energy sums, with or without per-cell order weights."""
    return _PRESSURE[bool(blend)]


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
