"""Material coefficients of the grid with cylinders, built from continuous sub-cell fractions.

With ``K = rho c^2`` and ``b = 1 / rho``, the scheme updates ``p_t = -K div v`` at cell centres and
``v_t = -b grad p`` on faces. Near a cylinder every coefficient comes from exact area and length
fractions (:mod:`scatter.fdtd.geometry`), so moving cylinders change them continuously.

- penetrable: the cell stiffness is the harmonic mean of ``K`` weighted by volume fraction (the cell's
  compressibility is the mean compressibility), the face density the arithmetic mean of ``rho``
  over the face's dual cell (Farjadpour et al., Opt. Lett. 31, 2006: sub-pixel smoothing).
- rigid: a finite-volume cut cell. Faces carry the flux velocity ``alpha v`` with ``alpha`` the open
  fraction (aperture) of the face, so ``b = alpha / rho``; a cell with non-rigid volume fraction
  ``nu`` has ``K / nu``. The second-order operator ``(c^2/dx^2) nu_i^-1 sum_f alpha_f (p_f - p_i)`` has
  row sums ``2 sum_f alpha_f / nu_i``, so leapfrog stays stable (``C^2 lambda_max < 4`` at Courant
  number C) if ``nu`` is raised to ``C^2 sum_f alpha_f / 1.9`` in the rare sliver cells below it
  (cf. Dey & Mittra, IEEE MGWL 7, 1997, who shrink the time step instead).
- soft: pressure nodes inside are held at zero; a face from a fluid node to a node inside sees the
  boundary at the fraction ``theta`` of the way (ghost fluid), so ``b / max(theta, theta_min)`` with
  the stability bound of :func:`soft_theta_min`.

Next to rigid and soft cylinders the 4th-order stencil blends into 2nd order with a weight
``w = clip((d - 1.5 dx) / dx, 0, 1)`` of the distance ``d`` to the surface, also continuous.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba import prange

from .geometry import crossing_fraction, rect_fraction, segment_fraction
from .records import CylinderArgs

__all__ = [
    "KIND_CODES",
    "PENETRABLE",
    "RIGID",
    "SOFT",
    "CylinderArrays",
    "fill_box",
    "fill_band",
    "energy_correction",
    "soft_theta_min",
]

PENETRABLE, RIGID, SOFT = 0, 1, 2  # kind codes in the compiled kernels (Numba reads them as constants)
KIND_CODES = {"penetrable": PENETRABLE, "rigid": RIGID, "soft": SOFT}
BOX_MARGIN_CELLS = 4  # beyond the radius: the order-blending ramp reaches 2.5 cells
TINY = 1e-12


def soft_theta_min(courant: float) -> float:
    """Smallest ghost-fluid distance fraction of a soft surface that keeps leapfrog stable.

    A fluid node with ``s`` of its four faces cut by the soft surface at fraction ``theta`` has the
    row sum ``2 (4 - s) + s / theta`` in the operator (units ``c^2 / dx^2``); Gershgorin and
    ``C^2 lambda_max < 4`` with a 5 % margin, at the worst realistic ``s = 3``, give
    ``theta >= 3 C^2 / (3.8 - 2 C^2)`` (0.215 at the default Courant number 0.488).
    """
    c2 = courant * courant
    return 3.0 * c2 / (3.8 - 2.0 * c2)


class CylinderArrays:
    """Flat float64/int arrays of a :class:`scatter.Cylinders` for the kernels."""

    def __init__(self, cylinders, medium):
        # writable copies: the compiled time loop moves them in place
        self.cx = np.array(cylinders.centers[:, 0], dtype=np.float64)
        self.cy = np.array(cylinders.centers[:, 1], dtype=np.float64)
        self.r = np.array(cylinders.radii, dtype=np.float64)
        self.kind = np.array([KIND_CODES[k] for k in cylinders.kind], dtype=np.int64)
        pen = self.kind == PENETRABLE
        rho = np.where(pen, np.nan_to_num(cylinders.density, nan=medium.density), medium.density)
        c = np.where(pen, np.nan_to_num(cylinders.sound_speed, nan=medium.sound_speed), medium.sound_speed)
        self.rho = rho.astype(np.float64)
        self.stiffness = (rho * c**2).astype(np.float64)

    def as_record(self) -> CylinderArgs:
        return CylinderArgs(self.cx, self.cy, self.r, self.kind, self.stiffness, self.rho)

    def moved(self, centers, radii):
        out = object.__new__(CylinderArrays)
        out.__dict__.update(self.__dict__)
        out.cx = np.array(centers[:, 0], dtype=np.float64)
        out.cy = np.array(centers[:, 1], dtype=np.float64)
        out.r = np.array(radii, dtype=np.float64)
        return out


@nb.njit(cache=True, inline="always")
def _out_of_reach(x, y, cx, cy, r, dx):
    """Whether the point lies beyond a cylinder's box (where it changes no coefficient)."""
    reach = r + (BOX_MARGIN_CELLS + 1) * dx
    return abs(x - cx) > reach or abs(y - cy) > reach


@nb.njit(cache=True, inline="always")
def _blend(d, dx):
    return min(max((d - 1.5 * dx) / dx, 0.0), 1.0)


@nb.njit(cache=True, inline="always")
def _cell(x, y, dx, cx, cy, r, kind, kint, k0, sliver):
    """(stiffness before scaling, fluid fraction, inside a soft cylinder, within a cell of a soft
    surface) of one cell."""
    h = 0.5 * dx
    nu_f = 1.0
    comp = 0.0
    nonrigid = 0.0
    soft_in = False
    soft_near = False
    has_rigid = False
    for m in range(r.size):
        if _out_of_reach(x, y, cx[m], cy[m], r[m], dx):
            continue
        f = rect_fraction(x - h, x + h, y - h, y + h, cx[m], cy[m], r[m])
        dist = math.hypot(x - cx[m], y - cy[m])
        nu_f -= f
        if kind[m] == PENETRABLE:
            comp += f / kint[m]
            nonrigid += f
        elif kind[m] == SOFT:
            comp += f / k0
            nonrigid += f
            soft_in = soft_in or dist < r[m]
            soft_near = soft_near or dist < r[m] + dx
        else:
            has_rigid = True
    nu_f = max(nu_f, 0.0)
    comp += nu_f / k0
    nonrigid += nu_f
    if soft_in or nonrigid <= TINY:
        return 0.0, nu_f, soft_in, soft_near
    nu_eff = nonrigid
    if has_rigid:
        open_sum = 0.0
        for face in range(4):
            if face < 2:
                u, v, along_x = x + (face - 0.5) * dx, y, True
            else:
                u, v, along_x = x, y + (face - 2.5) * dx, False
            open_ = 1.0
            for m in range(r.size):
                if kind[m] != RIGID:
                    continue
                if along_x:
                    open_ -= segment_fraction(u, v - h, v + h, cx[m], cy[m], r[m])
                else:
                    open_ -= segment_fraction(v, u - h, u + h, cy[m], cx[m], r[m])
            open_sum += max(open_, 0.0)
        nu_eff = max(nonrigid, sliver * open_sum)
    return (nonrigid / comp) / nu_eff, nu_f, soft_in, soft_near


@nb.njit(cache=True, inline="always")
def _face(xa, ya, xb, yb, dx, along_x, cx, cy, r, kind, rho, rho0, theta_min):
    """(buoyancy before scaling, open aperture, order weight, both-ends-soft) of the face between
    pressure nodes A and B (a distance dx apart along x or y)."""
    h = 0.5 * dx
    xf, yf = 0.5 * (xa + xb), 0.5 * (ya + yb)
    beta_f = 1.0
    mass = 0.0
    vol = 1.0
    open_ = 1.0
    w = 1.0
    theta = 1.0
    both_soft = False
    for m in range(r.size):
        if _out_of_reach(xf, yf, cx[m], cy[m], r[m], dx):
            continue
        beta = rect_fraction(xf - h, xf + h, yf - h, yf + h, cx[m], cy[m], r[m])
        beta_f -= beta
        if kind[m] == PENETRABLE:
            mass += beta * rho[m]
            continue
        w = min(w, _blend(math.hypot(xf - cx[m], yf - cy[m]) - r[m], dx))
        if kind[m] == RIGID:
            if along_x:
                open_ -= segment_fraction(xf, yf - h, yf + h, cx[m], cy[m], r[m])
            else:
                open_ -= segment_fraction(yf, xf - h, xf + h, cy[m], cx[m], r[m])
            vol -= beta
        else:
            mass += beta * rho0
            ina = math.hypot(xa - cx[m], ya - cy[m]) < r[m]
            inb = math.hypot(xb - cx[m], yb - cy[m]) < r[m]
            if ina and inb:
                both_soft = True
            elif inb:
                theta = min(theta, crossing_fraction(xa, ya, xb, yb, cx[m], cy[m], r[m]))
            elif ina:
                theta = min(theta, crossing_fraction(xb, yb, xa, ya, cx[m], cy[m], r[m]))
    mass += max(beta_f, 0.0) * rho0
    open_ = max(open_, 0.0)
    if both_soft or vol <= TINY or open_ <= TINY:
        return 0.0, open_, w, both_soft
    return open_ / (mass / vol) / max(theta, theta_min), open_, w, both_soft


@nb.njit(cache=True, inline="always")
def _update_cell(j, i, cyl, mats, state, consts, adjust):
    origin, dx, n, k0, rho0, scale_k, scale_b, sliver, theta_min = consts
    cx, cy, r, kind, kint, rho = cyl
    kp, bx, by, phi, wx, wy, openx, openy = mats
    p = state[0]
    x, y = origin + (i + 0.5) * dx, origin + (j + 0.5) * dx
    k, f, soft_in, soft_near = _cell(x, y, dx, cx, cy, r, kind, kint, k0, sliver)
    new = scale_k * k
    if adjust:
        if soft_in or (soft_near and kp[j, i] == 0.0):  # inside, or just released at, a p = 0 surface
            p[j, i] = 0.0
        elif kp[j, i] == 0.0 and new > 0.0:  # uncovered by a rigid cylinder: seed from open neighbours
            acc, cnt = 0.0, 0
            for dj, di in ((0, 1), (0, -1), (1, 0), (-1, 0)):
                jj, ii = j + dj, i + di
                if 0 <= jj < n and 0 <= ii < n and kp[jj, ii] > 0.0:
                    acc += p[jj, ii]
                    cnt += 1
            p[j, i] = acc / cnt if cnt else 0.0
    kp[j, i] = new
    phi[j, i] = f


@nb.njit(cache=True, inline="always")
def _update_face(j, i, along_x, cyl, mats, state, consts, adjust):
    """x face (along_x: between cells (j, i-1) and (j, i)) or y face (between (j-1, i) and (j, i))."""
    origin, dx, n, k0, rho0, scale_k, scale_b, sliver, theta_min = consts
    cx, cy, r, kind, kint, rho = cyl
    kp, bx, by, phi, wx, wy, openx, openy = mats
    b_arr, w_arr, o_arr, v = (bx, wx, openx, state[1]) if along_x else (by, wy, openy, state[2])
    if (i if along_x else j) in (0, n):
        b_arr[j, i] = 0.0  # the outer wall
        return
    if along_x:
        xa, ya, xb, yb = (
            origin + (i - 0.5) * dx,
            origin + (j + 0.5) * dx,
            origin + (i + 0.5) * dx,
            origin + (j + 0.5) * dx,
        )
    else:
        xa, ya, xb, yb = (
            origin + (i + 0.5) * dx,
            origin + (j - 0.5) * dx,
            origin + (i + 0.5) * dx,
            origin + (j + 0.5) * dx,
        )
    b, op, w, both = _face(xa, ya, xb, yb, dx, along_x, cx, cy, r, kind, rho, rho0, theta_min)
    if adjust:
        old = o_arr[j, i]
        if both or op <= TINY:
            v[j, i] = 0.0
        elif old > TINY and op != old:
            v[j, i] *= op / old  # the flux velocity follows its aperture
    b_arr[j, i] = scale_b * b
    w_arr[j, i] = w
    o_arr[j, i] = op


@nb.njit(cache=True)
def fill_box(j0, j1, i0, i1, cyl, mats, state, consts, adjust):
    """Rebuild the coefficients of cells rows j0..j1-1, cols i0..i1-1 and of their faces.

    ``cyl = (cx, cy, r, kind, stiffness, density)`` of every cylinder; ``mats = (kp, bx, by, phi, wx,
    wy, openx, openy)``; ``state = (p, vx, vy)``; ``consts = (origin, dx, n, K0, rho0, scale_k,
    scale_b, sliver, theta_min)`` where ``scale_k`` and ``scale_b`` fold ``dt/dx`` (and the dispersion
    correction) into the stored coefficients, ``sliver = C^2 / 1.9`` sets the smallest cut-cell volume
    and ``theta_min`` the closest a soft surface may sit to a pressure node (stability). With
    ``adjust`` the state follows the geometry: flux velocities are rescaled by the change of their
    aperture, pressure is zeroed at nodes swallowed or released by a soft cylinder and re-seeded
    from open neighbours at nodes uncovered by a rigid one.
    """
    n = consts[2]
    j0, i0 = max(j0, 0), max(i0, 0)
    j1, i1 = min(j1, n), min(i1, n)
    for j in range(j0, j1):
        for i in range(i0, i1):
            _update_cell(j, i, cyl, mats, state, consts, adjust)
        for i in range(i0, i1 + 1):
            _update_face(j, i, True, cyl, mats, state, consts, adjust)
    for j in range(j0, min(j1 + 1, n + 1)):
        for i in range(i0, i1):
            _update_face(j, i, False, cyl, mats, state, consts, adjust)


@nb.njit(cache=True, inline="always")
def _span(u, cu, r, delta):
    """The two intervals of a line at offset u from a circle's centre (cu along the line) within
    ``delta`` of the circle: returns (a0, a1, b0, b1), the second empty (b1 < b0) if they merge."""
    outer2 = (r + delta) ** 2 - u * u
    if outer2 <= 0.0:
        return 1.0, 0.0, 1.0, 0.0
    outer = math.sqrt(outer2)
    inner2 = (r - delta) ** 2 - u * u if r > delta else -1.0
    if inner2 <= 0.0:
        return cu - outer, cu + outer, 1.0, 0.0
    inner = math.sqrt(inner2)
    return cu - outer, cu - inner, cu + inner, cu + outer


@nb.njit(cache=True)
def _band_row(kind_, j, ccx, ccy, cr, delta, cyl, mats, state, consts):
    """Rebuild the elements of one row (cells: kind 0, x faces: 1, y faces: 2) within ``delta`` of
    the circle."""
    origin, dx, n = consts[0], consts[1], consts[2]
    shift_x = 0.0 if kind_ == 1 else 0.5  # element x = origin + (i + shift_x) dx
    shift_y = 0.0 if kind_ == 2 else 0.5
    y = origin + (j + shift_y) * dx
    a0, a1, b0, b1 = _span(y - ccy, ccx, cr, delta)
    top = n + 1 if kind_ == 1 else n
    for part in range(2):
        lo_, hi_ = (a0, a1) if part == 0 else (b0, b1)
        if hi_ < lo_:
            continue
        i0 = max(int(math.floor((lo_ - origin) / dx - shift_x)), 0)
        i1 = min(int(math.ceil((hi_ - origin) / dx - shift_x)) + 1, top)
        for i in range(i0, i1):
            if kind_ == 0:
                _update_cell(j, i, cyl, mats, state, consts, True)
            else:
                _update_face(j, i, kind_ == 1, cyl, mats, state, consts, True)


@nb.njit(cache=True, parallel=True)
def fill_band(circle, delta, faces, parallel, cyl, mats, state, consts):
    """Rebuild (with state adjustment) only the cells and faces within ``delta`` of the circle
    ``(cx, cy, r)``: after a small move of a cylinder, pass its new outline and ``delta`` enlarged by
    the move, so that the band covers the old outline too. Elements farther away lie wholly inside
    or outside both discs and keep their coefficients. ``faces=False`` skips the faces, which a
    penetrable cylinder of the background's density leaves unchanged (b = 1/rho0 throughout).
    With ``parallel`` rows run in parallel (each element belongs to one row); pass False when a
    rigid cylinder may uncover nodes, whose re-seeding reads the neighbouring rows."""
    origin, dx, n = consts[0], consts[1], consts[2]
    ccx, ccy, cr = circle[0], circle[1], circle[2]
    jlo = max(int(math.floor((ccy - cr - delta - origin) / dx)) - 1, 0)
    jhi = min(int(math.ceil((ccy + cr + delta - origin) / dx)) + 1, n)
    rows = jhi - jlo
    count = (3 if faces else 1) * (rows + 1)
    if parallel:
        for t in prange(count):
            _band_item(t, rows, jlo, jhi, n, ccx, ccy, cr, delta, cyl, mats, state, consts)
    else:
        for t in range(count):
            _band_item(t, rows, jlo, jhi, n, ccx, ccy, cr, delta, cyl, mats, state, consts)


@nb.njit(cache=True, inline="always")
def _band_item(t, rows, jlo, jhi, n, ccx, ccy, cr, delta, cyl, mats, state, consts):
    kind_ = t // (rows + 1)
    j = jlo + t % (rows + 1)  # the extra row is the y faces' last one
    if j < jhi or (kind_ == 2 and j <= n):
        _band_row(kind_, j, ccx, ccy, cr, delta, cyl, mats, state, consts)


@nb.njit(cache=True)
def energy_correction(boxes, npml, n_omega, phi, p, pinc, focus):
    """Corrections (sc, focus, inc) to full-cell sums over Omega: ``-sum (1 - phi) (...)^2`` over
    the cells of the cylinders' boxes (rows j0, j1, cols i0, i1 per box; a cell counts once), the
    focus one weighted ``fy[j] fx[i]`` over the rows ``j0 <= j < j1`` and columns ``i0 <= i < i1``
    of Omega of ``focus`` (a :class:`~scatter.fdtd.records.FocusArgs`)."""
    fx, fy, fi0, fi1, fj0, fj1 = focus.fx, focus.fy, focus.i0, focus.i1, focus.j0, focus.j1
    sc = 0.0
    fo = 0.0
    inc = 0.0
    for b in range(boxes.shape[0]):
        j0, j1 = max(boxes[b, 0], npml), min(boxes[b, 1], npml + n_omega)
        i0, i1 = max(boxes[b, 2], npml), min(boxes[b, 3], npml + n_omega)
        for j in range(j0, j1):
            for i in range(i0, i1):
                seen = False
                for e in range(b):
                    if boxes[e, 0] <= j < boxes[e, 1] and boxes[e, 2] <= i < boxes[e, 3]:
                        seen = True
                        break
                if seen:
                    continue
                miss = 1.0 - phi[j, i]
                if miss <= 0.0:
                    continue
                q = pinc[j - npml, i - npml]
                d = p[j, i] - q
                sc += miss * d * d
                inc += miss * q * q
                jo, io = j - npml, i - npml
                if fj0 <= jo < fj1 and fi0 <= io < fi1:
                    fo += fy[jo] * fx[io] * miss * d * d
    return sc, fo, inc
