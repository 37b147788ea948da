"""Truncation: the default order is converged, and raising the order never degrades the answer."""

import numpy as np
import pytest
from helpers import layout, rel

import scatter
from scatter.scenarios import WORLD, get_configuration


def _grid(cyl, n=41):
    x = np.linspace(-14.5, 14.5, n)
    pts = np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)
    return pts[cyl.containing(pts) < 0]


@pytest.mark.parametrize("name,seed", [("P4", 0), ("P4", 3), ("F2", 1), ("R", 2), ("P2", 5)])
def test_raising_the_order_beyond_the_default_changes_little(name, seed, water, frequency):
    cfg = get_configuration(name)
    cyl = cfg.cylinders(cfg.initial_state(seed))
    src = WORLD.line_source()
    base = scatter.solve(cyl, src, frequency, water)
    more = scatter.solve(cyl, src, frequency, water, order=base.orders + 10)
    pts = _grid(cyl)
    # include points right on each surface, where convergence is slowest
    th = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    surf = (cyl.centers[:, None, :] + cyl.radii[:, None, None] * np.stack([np.cos(th), np.sin(th)], -1)[None]).reshape(
        -1, 2
    )
    for p in (pts, surf):
        assert rel(base.scattered(p), more.scattered(p)) < 1e-8
    assert abs(base.tscs() - more.tscs()) < 1e-8 * more.tscs()


@pytest.mark.parametrize("kind", ["penetrable", "rigid", "soft"])
def test_nearly_touching_cylinders_are_stable_up_to_order_40(kind, water, frequency):
    """Gap of 1e-3 radius: convergence is slow (geometric with ratio near 1), but the balanced system
    gives a monotonically improving answer up to order 40, never a blow-up."""
    a = 0.5
    cyl = layout([[0.0, 0.0], [2 * a * 1.001, 0.0], [0.3, 2.5]], [a, a, 0.7], kind)
    src = scatter.PlaneWave(0.3)
    pts = np.array([[0.5, -1.0], [-3.0, 2.0], [4.0, 4.0], [a * 1.0005, 0.6]])
    ref = scatter.solve(cyl, src, frequency, water, order=60).scattered(pts)
    errors = [rel(scatter.solve(cyl, src, frequency, water, order=n).scattered(pts), ref) for n in range(10, 41, 5)]
    assert np.all(np.isfinite(errors))
    # each step improves the answer until round-off (1e-13) is reached
    assert all(later <= 1.05 * earlier or later < 1e-13 for earlier, later in zip(errors, errors[1:]))
    assert errors[-1] < 0.1 * errors[0]


def test_default_order_grows_as_cylinders_approach(water):
    from scatter.truncation import default_orders, size_order

    k = water.wavenumber(WORLD.frequency)
    far = layout([[0.0, 0.0], [6.0, 0.0]], [1.0, 1.0])
    near = layout([[0.0, 0.0], [2.1, 0.0]], [1.0, 1.0])
    n_far = default_orders(far, scatter.PlaneWave(), k)
    n_near = default_orders(near, scatter.PlaneWave(), k)
    assert np.all(n_far >= size_order(k * 1.0)) and np.all(n_near > n_far)
