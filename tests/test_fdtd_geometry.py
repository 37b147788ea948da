"""Sub-cell geometry of discs: exact areas and lengths, continuous in the disc's position."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import integrate

from scatter.fdtd.geometry import crossing_fraction, quadrant_area, rect_fraction, segment_fraction


@given(x=st.floats(-1.6, 1.6), y=st.floats(-1.6, 1.6), r=st.floats(0.2, 1.5))
def test_quadrant_area_against_numerical_integration(x, y, r):
    def chord(t):  # length of the vertical chord at abscissa t below y
        s = math.sqrt(max(r * r - t * t, 0.0))
        return max(0.0, min(y, s) + s)

    xe = min(x, r)
    ts = math.sqrt(max(r * r - y * y, 0.0))  # where the chord's top switches from s(t) to y
    kinks = [v for v in (-ts, ts) if -r < v < xe]
    ref = integrate.quad(chord, -r, xe, limit=200, points=kinks or None, epsabs=1e-13)[0] if xe > -r else 0.0
    assert quadrant_area(x, y, r) == pytest.approx(ref, abs=1e-10)


def test_cell_fractions_partition_the_disc():
    """Summing the covered fraction of every cell of a grid gives the disc's area exactly."""
    dx, cx, cy, r = 0.0765, 0.3127, -0.2219, 1.0
    edges = np.arange(-1.5, 1.6, dx)
    total = sum(rect_fraction(x0, x0 + dx, y0, y0 + dx, cx, cy, r) for x0 in edges for y0 in edges) * dx * dx
    assert total == pytest.approx(math.pi * r * r, rel=1e-12)


def test_segment_and_crossing_fractions():
    assert segment_fraction(0.6, -1.0, 1.0, 0.0, 0.0, 1.0) == pytest.approx(0.8)  # chord 2 * 0.8 of a length-2 segment
    assert segment_fraction(1.2, -1.0, 1.0, 0.0, 0.0, 1.0) == 0.0
    # from (2, 0) outside to (0, 0) inside the unit circle: crossing at x = 1, halfway
    assert crossing_fraction(2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0) == pytest.approx(0.5)


def test_fractions_are_lipschitz_in_the_disc_position():
    """Moving the disc by delta changes any cell's fraction by at most ~ perimeter-in-cell * delta /
    cell area <= 2 sqrt(2) delta / dx: no cell flips."""
    dx, r, delta = 0.0765, 1.0, 1e-4
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(400):
        x0, y0 = rng.uniform(-1.2, 1.2, 2)
        d = rng.normal(size=2)
        d *= delta / np.linalg.norm(d)
        a = rect_fraction(x0, x0 + dx, y0, y0 + dx, 0.0, 0.0, r)
        b = rect_fraction(x0, x0 + dx, y0, y0 + dx, d[0], d[1], r)
        worst = max(worst, abs(a - b))
    assert worst <= 2 * math.sqrt(2) * delta / dx
