"""Truncation: the default order is converged, and raising the order never degrades the answer."""

import numpy as np
import pytest
from helpers import layout, rel

import scatter
from control.scenarios import WORLD, get_configuration


def _grid(cyl, n=41):
    x = np.linspace(-14.5, 14.5, n)
    pts = np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)
    return pts[cyl.containing(pts) < 0]


@pytest.mark.parametrize("name,seed", [("P4", 0), ("P4", 3), ("F2", 1), ("R", 2), ("P2", 5)])
def test_raising_the_order_beyond_the_default_changes_little(name, seed, water, frequency):
    """The default orders (order_tol = 1e-10) leave relative errors within 10x of the tolerance in the
    quantities the rule is built for: the TSCS, the world's energies and their gradients, the field in
    the fluid; on the surfaces, where mode n decays slowest (scatter.truncation), within 1e-6."""
    cfg = get_configuration(name)
    cyl = cfg.cylinders(cfg.initial_state(seed))
    src = WORLD.line_source()
    base = scatter.solve(cyl, src, frequency, water)
    more = scatter.solve(cyl, src, frequency, water, order=base.orders + 10)
    pts = _grid(cyl)
    # points right on each surface, where convergence is slowest
    th = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    surf = (cyl.centers[:, None, :] + cyl.radii[:, None, None] * np.stack([np.cos(th), np.sin(th)], -1)[None]).reshape(
        -1, 2
    )
    # the grid reaches within a few cm of some surfaces, where mode n decays slowest
    assert rel(base.scattered(pts), more.scattered(pts)) < 5e-8
    assert rel(base.scattered(surf), more.scattered(surf)) < 1e-6
    assert abs(base.tscs() - more.tscs()) < 1e-9 * more.tscs()
    for region in (WORLD.omega_region, WORLD.focus_region):
        e0, *g0 = scatter.region_energy(base, region, gradient=True, refine=2)
        e1, *g1 = scatter.region_energy(more, region, gradient=True, refine=2)
        assert abs(e0 - e1) < 1e-9 * e1
        assert rel(np.concatenate([g.ravel() for g in g0]), np.concatenate([g.ravel() for g in g1])) < 1e-9


def test_default_orders_are_not_spent_where_the_tolerance_does_not_ask():
    """On a lattice of small rigid cylinders (r = 0.3 m, pitch 1 m, 1 kHz, a plane wave) the rule's
    orders at 1e-10 reach the tolerance within 10x and one order fewer misses 1e-10 (issue 29: the
    former rule took order 21 where 11-12 suffice); the estimate grows with the tolerance."""
    from scatter.truncation import default_orders

    x = np.arange(4.0)
    cyl = scatter.Cylinders(np.stack(np.meshgrid(x, x), -1).reshape(-1, 2), 0.3, "rigid")
    src, f = scatter.PlaneWave(0.3), 1000.0
    k = water_k = scatter.Medium(1531.0, 1000.0)
    k = water_k.wavenumber(f)
    orders = default_orders(cyl, src, k, 1e-10, medium=water_k)
    ref = scatter.tscs_and_gradient(cyl, src, f, water_k, order=30)
    errors = []
    for n in (orders, orders - 1):
        t, dc, dr = scatter.tscs_and_gradient(cyl, src, f, water_k, order=n)
        errors.append(max(abs(t - ref[0]) / ref[0], rel(np.r_[dc.ravel(), dr], np.r_[ref[1].ravel(), ref[2]])))
    assert errors[0] <= 1e-9 < errors[1] * 10 and errors[1] > 1e-10
    assert orders.max() <= 13
    loose = default_orders(cyl, src, k, 1e-6, medium=water_k)
    assert (loose < orders).all()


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
    n_far = default_orders(far, scatter.PlaneWave(), k, medium=water)
    n_near = default_orders(near, scatter.PlaneWave(), k, medium=water)
    assert np.all(n_far >= size_order(k * 1.0)) and np.all(n_near > n_far)


def test_an_explicit_order_below_the_asked_tolerance_is_warned_with_its_estimate(water, frequency):
    """order= with order_tol= warns where the estimate misses the tolerance (naming it), not where it
    meets it; order= alone (no tolerance asked) stays silent; a tolerance outside (0, 1) is refused."""
    import warnings

    from scatter.truncation import estimated_error

    cyl = layout([[0.0, 0.0], [2.3, 0.0]], [1.0, 1.0], "rigid")
    src = scatter.PlaneWave(0.3)
    k = water.wavenumber(frequency)
    est = estimated_error(cyl, src, k, [4, 4], medium=water)
    assert (est > 1e-6).all() and (estimated_error(cyl, src, k, [30, 30], medium=water) < 1e-10).all()
    with pytest.warns(
        RuntimeWarning,
        match=r"order 4 of cylinder \d is estimated to leave a relative error .* above order_tol = 1e-08",
    ):
        scatter.solve(cyl, src, frequency, water, order=4, order_tol=1e-8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scatter.solve(cyl, src, frequency, water, order=4)
        scatter.solve(cyl, src, frequency, water, order=30, order_tol=1e-8)
    # a cylinder that scatters nothing (matched to the medium) has nothing to truncate, and does not
    # hide its neighbour's miss
    matched = scatter.Cylinders(
        [[0.0, 0.0], [3.0, 0.0]],
        [1.0, 1.0],
        ["penetrable", "soft"],
        sound_speed=water.sound_speed,
        density=water.density,
    )
    est = estimated_error(matched, src, k, [5, 5], medium=water)
    assert est[0] == 0.0 and est[1] > 1e-6
    with pytest.warns(RuntimeWarning, match="order 5 of cylinder 1 is estimated"):
        scatter.solve(matched, src, frequency, water, order=[5, 5], order_tol=1e-10)
    for bad in ([4, 4, 4], -1, 2.5):
        with pytest.raises(ValueError, match=r"orders must be a non-negative integer or 2 of them .* got"):
            estimated_error(cyl, src, k, bad, medium=water)
    with pytest.raises(ValueError, match=r"order_tol must be a number in \(0, 1\); got 1.5"):
        scatter.solve(cyl, src, frequency, water, order_tol=1.5)


@pytest.mark.parametrize("case", ["close line source", "lattice"])
@pytest.mark.parametrize("tol", [1e-6, 1e-8])
def test_the_a_posteriori_error_bounds_the_truncation_error_within_100x(case, tol, water, frequency):
    """One order past the automatic ones, from the solved field: at least the coefficients' true
    error against a solve 12 orders higher, and at most 100x it (measured 2.5-40x on these cases,
    which also hold the a-priori estimate within 5x of it)."""
    from scatter.truncation import a_posteriori_error, default_orders, estimated_error

    if case == "lattice":
        c = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0)), -1).reshape(-1, 2)
        cyl, src = layout(c, np.full(25, 0.3), "rigid"), scatter.PlaneWave()
    else:  # a line source 0.1 m from the surface of a cylinder of radius 0.3 m
        cyl = layout([[0.0, 0.0], [1.5, 0.3], [-0.2, 1.4]], [0.3, 0.3, 0.3], "rigid")
        src = scatter.LineSource([0.4, 0.0])
    k = water.wavenumber(frequency)
    high = default_orders(cyl, src, k, 1e-10, medium=water) + 12
    ref = scatter.solve(cyl, src, frequency, water, order=high, method="tmatrix").system.scattered
    sol = scatter.solve(cyl, src, frequency, water, order_tol=tol, method="tmatrix")
    b = sol.system.scattered
    nr, n = (ref.shape[1] - 1) // 2, (b.shape[1] - 1) // 2
    true = np.abs(b - ref[:, nr - n : nr + n + 1]).max() / np.abs(ref).max()
    measured = a_posteriori_error(sol).max()
    assert true <= measured <= 100 * true, (true, measured)
    prior = estimated_error(cyl, src, k, sol.system.orders, medium=water).max()
    assert 0.2 * measured <= prior <= 5 * measured, (prior, measured)


def test_the_a_posteriori_check_warns_where_the_order_cap_binds(water, frequency, monkeypatch):
    """A nearly touching pair with the cap lowered to 10 orders: the automatic orders stop there, the
    check measures the error one order past them and warns with it; a layout the estimate can be
    trusted on is not checked; bad indices are refused."""
    import warnings

    import scatter.truncation as truncation
    from scatter.truncation import a_posteriori_error

    monkeypatch.setattr(truncation, "MAX_ORDER", 10)
    pair = layout([[0.0, 0.0], [0.62, 0.0]], [0.3, 0.3], "rigid")
    with pytest.warns(RuntimeWarning, match=r"a-posteriori truncation check: cylinder \d \(order 10\) leaves"):
        sol = scatter.solve(pair, scatter.PlaneWave(), frequency, water, order_tol=1e-8)
    assert (sol.system.orders == 10).all() and a_posteriori_error(sol).max() > 1e-7

    def unchecked(*args, **kwargs):
        raise AssertionError("a layout the estimate is trusted on was checked")

    with warnings.catch_warnings(), monkeypatch.context() as m:
        warnings.simplefilter("error")
        m.setattr("scatter.solvers.a_posteriori_error", unchecked)
        scatter.solve(layout([[0.0, 0.0], [3.0, 0.0]], [0.3, 0.3], "rigid"), scatter.PlaneWave(), frequency, water)
    with pytest.raises(ValueError, match=r"cylinders must be indices in 0..1"):
        a_posteriori_error(sol, [2])
