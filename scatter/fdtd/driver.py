"""The compiled time loop: many leapfrog steps per call, with the robot's linear motion.

One call advances ``n`` steps: per step it moves the cylinders along ``c(t) = c0 + u (t - t0)``,
``r(t) = r0 + rdot (t - t0)`` and rebuilds the material band around each moving outline, updates the
velocities, injects the source, updates the pressure with its fused energy sums, subtracts the
energies of cylinder-covered cell parts, and records ``(t, E_sc, E_focus, E_inc)``; optionally it
accumulates the steady-state DFT and stores Omega's pressure frames. Python is left once per call
(once per robot action), not once per step.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .kernels import _pressure, _velocity, accumulate_dft, add_source
from .materials import BOX_MARGIN_CELLS, energy_correction, fill_band
from .source import pulse_integral, ramp_integral

__all__ = ["advance", "cylinder_boxes"]


@nb.njit(cache=True)
def cylinder_boxes(cx, cy, r, origin, dx):
    """Rows and columns ``(j0, j1, i0, i1)`` (M, 4) of the cells each cylinder can influence: its
    radius plus the order-blending reach, and a cell of slack on each side."""
    m = r.size
    out = np.empty((m, 4), dtype=np.int64)
    for k in range(m):
        reach = r[k] + BOX_MARGIN_CELLS * dx
        out[k, 0] = int(math.floor((cy[k] - reach - origin) / dx)) - 1
        out[k, 1] = int(math.floor((cy[k] + reach - origin) / dx)) + 2
        out[k, 2] = int(math.floor((cx[k] - reach - origin) / dx)) - 1
        out[k, 3] = int(math.floor((cx[k] + reach - origin) / dx)) + 2
    return out


@nb.njit(cache=True)
def advance(
    n,
    step0,
    dt,
    state,
    split,
    mats,
    pml,
    npml,
    source,
    incident,
    motion,
    cyl,
    consts,
    blend,
    rows,
    out,
    dft,
    frames,
    focus,
):
    """Advance ``n`` steps from step ``step0`` (see the module docstring).

    Args (records of :mod:`scatter.fdtd.records`, read by field name):
        state: ``(p, vx, vy)``; split: ``(px, py)``; mats: the coefficient arrays of
            :func:`materials.fill_box`; pml: a ``PmlArgs``.
        source: a ``SourceArgs``; incident: an ``IncidentArgs``; motion: a ``MotionArgs``.
        cyl: a ``CylinderArgs``, its arrays updated in place by the motion.
        consts: as :func:`materials.fill_box`; rows: three (n,) float64 scratch arrays.
        out: (n, 4) float64 receiving ``(t, E_sc, E_focus, E_inc)`` after each step.
        dft: a ``DftArgs``; frames: a ``FrameArgs`` receiving Omega's pressure after each step.
        focus: a ``FocusArgs``, the cells' weights in the focus rectangle of ``E_focus``.
    """
    p, vx, vy = state
    px, py = split
    kp, bx, by, phi, wx, wy = mats[0], mats[1], mats[2], mats[3], mats[4], mats[5]
    apc, fpc, apf, fpf = pml.a_centres, pml.f_centres, pml.a_faces, pml.f_faces
    s_on, j0, i0, patch = source.active, source.j0, source.i0, source.patch
    gain, omega, tr = source.gain, source.omega, source.ramp_time
    pulse, t_delay, t_width = source.pulse, source.delay, source.duration
    inc_frames, n_tr, period, inc_on = incident.frames, incident.n_transient, incident.period, incident.active
    c0, r0, u, rdot, t0 = motion.c0, motion.r0, motion.u, motion.rdot, motion.t0
    reach, faces, parallel, moving = motion.reach, motion.faces, motion.parallel, motion.moving
    cx, cy, r = cyl.cx, cyl.cy, cyl.r
    origin, dx = consts[0], consts[1]
    area = dx * dx
    no = inc_frames.shape[1]
    zero = np.zeros((no, no), dtype=np.float32)
    e_sc, e_fo, e_in = rows
    circle = np.empty(3)
    for s in range(n + 1):
        step = step0 + s
        if moving:
            # the cylinders sit at mid-step during a step, at the run's end after the last one
            t = (step + 0.5) * dt if s < n else step * dt
            for m in range(r.size):
                nx = c0[m, 0] + u[m, 0] * (t - t0)
                ny = c0[m, 1] + u[m, 1] * (t - t0)
                nr = r0[m] + rdot[m] * (t - t0)
                jump = math.hypot(nx - cx[m], ny - cy[m]) + abs(nr - r[m])  # bounds any outline shift
                if jump == 0.0:
                    continue
                cx[m], cy[m], r[m] = nx, ny, nr
                circle[0], circle[1], circle[2] = nx, ny, nr
                fill_band(circle, reach[m] + jump, faces[m], parallel, cyl, mats, state, consts)
        if s == n:
            break
        _velocity(p, vx, vy, bx, by, wx, wy, apf, fpf, apf, fpf, blend)
        if s_on:
            if pulse:
                q = pulse_integral((step + 0.5) * dt, omega, t_delay, t_width)
            else:
                q = ramp_integral((step + 0.5) * dt, omega, tr)
            if q != 0.0:
                add_source(p, j0, i0, patch, gain * q)
        nxt = step + 1
        if inc_on:
            frame = inc_frames[nxt if nxt < n_tr else n_tr + (nxt - n_tr) % period]
        else:
            frame = zero
        _pressure(p, px, py, vx, vy, kp, wx, wy, apc, fpc, apc, fpc, npml, frame, e_sc, e_fo, e_in, focus, blend)
        sc, fo, inc = e_sc.sum(), e_fo.sum(), e_in.sum()
        if r.size:
            dsc, dfo, dinc = energy_correction(cylinder_boxes(cx, cy, r, origin, dx), npml, no, phi, p, frame, focus)
            # integrals of squares: a negative difference (float32 sums less float64 corrections
            # while the field is ~0, before the wave arrives) is rounding, not energy
            sc, fo, inc = max(sc - dsc, 0.0), max(fo - dfo, 0.0), max(inc - dinc, 0.0)
        out[s, 0] = nxt * dt
        out[s, 1] = sc * area
        out[s, 2] = fo * area
        out[s, 3] = inc * area
        if dft.active:
            wt = omega * nxt * dt
            accumulate_dft(p, dft.re, dft.im, math.cos(wt), math.sin(wt))
        if frames.active:
            frames.array[s] = p[npml : npml + no, npml : npml + no]
