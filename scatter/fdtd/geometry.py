"""Exact, continuous sub-cell geometry of discs on a Cartesian grid (Numba).

Every material coefficient near a cylinder is built from these fractions, and each is a
continuous function of the disc's centre and radius, so a moving cylinder changes the grid's
coefficients smoothly (no cell flips, no spurious radiation).

``quadrant_area(x, y, r)`` is the area of ``{X <= x, Y <= y} cap {X^2 + Y^2 <= r^2}``; the area of a
disc inside a rectangle follows by inclusion-exclusion over its four corners. With
``s(t) = sqrt(r^2 - t^2)`` and ``G(t) = (t s(t) + r^2 asin(t / r)) / 2 = int s dt``, the vertical chord
of the disc below ``y`` at abscissa ``t`` has length ``max(0, min(y, s) + s)``, which integrates in
closed form piecewise between ``t = +-sqrt(r^2 - y^2)``.
"""

from __future__ import annotations

import math

import numba as nb

__all__ = ["quadrant_area", "rect_fraction", "segment_fraction", "crossing_fraction"]


@nb.njit(cache=True, inline="always")
def _g(t, r):
    """G(t) = int_0^t sqrt(r^2 - u^2) du for |t| <= r (odd in t; G(r) = pi r^2 / 4)."""
    return 0.5 * (t * math.sqrt(max(r * r - t * t, 0.0)) + r * r * math.asin(max(min(t / r, 1.0), -1.0)))


@nb.njit(cache=True)
def quadrant_area(x, y, r):
    """Area of the disc of radius r at the origin with X <= x and Y <= y (two asin at most)."""
    if x <= -r or y <= -r:
        return 0.0
    q = 0.25 * math.pi * r * r
    xe = min(x, r)
    gx = _g(xe, r)
    if y >= r:
        return 2.0 * (gx + q)
    ts = math.sqrt(r * r - y * y)  # the line Y = y cuts the circle at X = +-ts
    gts = 0.5 * (ts * abs(y) + r * r * math.asin(ts / r))
    if y >= 0.0:  # chord 2 s(t) for |t| > ts, y + s(t) for |t| <= ts
        if xe <= -ts:
            return 2.0 * (gx + q)
        left = 2.0 * (q - gts)
        if xe <= ts:
            return left + y * (xe + ts) + gx + gts
        return left + 2.0 * y * ts + 2.0 * gx
    if xe <= -ts:  # y < 0: chord y + s(t) for |t| < ts only
        return 0.0
    hi, ghi = (xe, gx) if xe < ts else (ts, gts)
    return y * (hi + ts) + ghi + gts


@nb.njit(cache=True)
def rect_fraction(x0, x1, y0, y1, cx, cy, r):
    """Fraction of the rectangle [x0, x1] x [y0, y1] covered by the disc (cx, cy, r)."""
    if x1 <= cx - r or x0 >= cx + r or y1 <= cy - r or y0 >= cy + r:
        return 0.0
    fx = max(abs(x0 - cx), abs(x1 - cx))
    fy = max(abs(y0 - cy), abs(y1 - cy))
    if fx * fx + fy * fy <= r * r:  # farthest corner inside: covered
        return 1.0
    nx = min(max(cx, x0), x1) - cx
    ny = min(max(cy, y0), y1) - cy
    if nx * nx + ny * ny >= r * r:  # nearest point outside: untouched
        return 0.0
    a = (
        quadrant_area(x1 - cx, y1 - cy, r)
        - quadrant_area(x0 - cx, y1 - cy, r)
        - quadrant_area(x1 - cx, y0 - cy, r)
        + quadrant_area(x0 - cx, y0 - cy, r)
    )
    return min(max(a / ((x1 - x0) * (y1 - y0)), 0.0), 1.0)


@nb.njit(cache=True)
def segment_fraction(u, v0, v1, cu, cv, r):
    """Fraction of the segment {u} x [v0, v1] inside the disc centred at (cu, cv) (either axis)."""
    du = u - cu
    if abs(du) >= r:
        return 0.0
    h = math.sqrt(r * r - du * du)
    lo, hi = max(v0, cv - h), min(v1, cv + h)
    return max(hi - lo, 0.0) / (v1 - v0)


@nb.njit(cache=True)
def crossing_fraction(ax, ay, bx, by, cx, cy, r):
    """For A outside and B inside the disc, the fraction t in (0, 1] of AB where it crosses the circle."""
    dx, dy = bx - ax, by - ay
    fx, fy = ax - cx, ay - cy
    a = dx * dx + dy * dy
    b = 2.0 * (fx * dx + fy * dy)
    c = fx * fx + fy * fy - r * r
    disc = max(b * b - 4.0 * a * c, 0.0)
    t = (-b - math.sqrt(disc)) / (2.0 * a)
    return min(max(t, 0.0), 1.0)
