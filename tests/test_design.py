"""The design optimizer (:mod:`scatter.design`): gradients of every objective term through the design's
parameters by finite differences, the constraint rows and their Jacobian, optima with known answers
for each method, GBO as its client, and bad input."""

import numpy as np
import pytest
from helpers import design_fd_check

import scatter
from control.scenarios import WORLD
from scatter.design import (
    METHODS,
    TSCS,
    Custom,
    FreeDesign,
    Objective,
    PointIntensity,
    RegionEnergy,
    optimize_design,
)
from scatter.region import Rectangle

MEDIUM = WORLD.medium


def _layout():
    return scatter.Cylinders(
        [[0.0, 0.0], [1.2, 0.5], [-0.4, 1.4]],
        [0.3, 0.25, 0.2],
        kind=["rigid", "penetrable", "rigid"],
        sound_speed=2000.0,
        density=1500.0,
    )


@pytest.mark.parametrize("field", ["total", "scattered"])
def test_point_intensity_gradient(field):
    """``sum w |P|^2`` at two points, under a line source, over centres and radii."""
    design = FreeDesign(_layout(), move=True, resize=True)
    pts = np.array([[2.5, -0.3], [2.0, 1.5]])
    obj = Objective(PointIntensity(pts, [1.0, 0.5], field=field), scatter.LineSource([-3.0, 0.1]), MEDIUM, 900.0)
    assert design_fd_check(design, obj, design.x0) > 0


def test_weighted_band_of_terms_gradient():
    """A weighted sum of TSCS, region energy and a point intensity over two frequencies."""
    design = FreeDesign(_layout(), move=np.array([True, False, True]), resize=np.array([False, True, False]))
    region = Rectangle(-2.0, 3.0, -2.0, 3.0)
    obj = Objective(
        [TSCS(), RegionEnergy(region), PointIntensity([[2.5, -1.0]])],
        scatter.PlaneWave(0.4),
        MEDIUM,
        [700.0, 1100.0],
        weights=[1.0, 0.3, 2.0],
        frequency_weights=[0.6, 0.4],
    )
    assert design.size == 5
    design_fd_check(design, obj, design.x0)


def test_constraint_rows_and_jacobian():
    """Gap and keep-out rows are the surface distances less the asked margins, and their Jacobian
    is the derivative of those distances (central differences, step 1e-7 m)."""
    cyl = _layout()
    design = FreeDesign(cyl, move=True, resize=True, min_gap=0.05, keep_out=[[-3.0, 0.0]], clearance=0.5)
    g, jac = design.constraints(design.x0)
    assert g[0] == pytest.approx(np.hypot(1.2, 0.5) - 0.55 - 0.05, rel=1e-14)
    assert g[-1] == pytest.approx(np.hypot(-0.4 + 3.0, 1.4) - 0.2 - 0.5, rel=1e-14)
    for k in range(design.size):
        e = np.zeros(design.size)
        e[k] = 1e-7
        fd = (design.constraints(design.x0 + e)[0] - design.constraints(design.x0 - e)[0]) / 2e-7
        np.testing.assert_allclose(jac[:, k], fd, atol=1e-7)


def test_pairs_that_cannot_meet_carry_no_row():
    """Each centre confined to a small box about a lattice site: only neighbours get a gap row."""
    xs = np.arange(4) * 1.0
    centers = np.array([(x, y) for x in xs for y in xs])
    cyl = scatter.Cylinders(centers, np.full(16, 0.4), kind="rigid")
    bounds = np.stack([centers - 0.15, centers + 0.15], axis=-1)  # (M, 2, 2)
    design = FreeDesign(cyl, center_bounds=bounds)
    i, j = design._pairs
    # edge neighbours' boxes come within 0.7 m < 0.8 m; diagonal ones stay hypot(0.7, 0.7) = 0.99 m apart
    assert len(i) == 24 and (np.linalg.norm(centers[i] - centers[j], axis=1) == 1.0).all()
    # a keep-out point 0.5 m right of the site (3, 1): within reach of that cylinder only (0.35 m from
    # its box, radius 0.4 m); the next ones' boxes are hypot(0.35, 0.85) = 0.92 m away
    near = design.with_keep_out([[3.5, 1.0]])
    assert centers[near._keep[0]].tolist() == [[3.0, 1.0]] and len(near.constraints(near.x0)[0]) == 24 + 1


def _radius_objective():
    one = scatter.Cylinders([[0.0, 0.0]], [0.2], kind="rigid")
    design = FreeDesign(one, move=False, resize=True, radius_bounds=(0.1, 0.3))
    # ka = 0.08-0.25: Rayleigh scattering, sigma ~ (ka)^3 grows with the radius
    obj = Objective(TSCS(), scatter.PlaneWave(0.0), MEDIUM, 200.0)
    return design, obj


@pytest.mark.parametrize("method", sorted(METHODS))
def test_rayleigh_cross_section_is_smallest_at_the_smallest_radius(method):
    """A rigid cylinder's low-frequency cross-section grows with its radius (Rayleigh, ~ (ka)^3), so
    the minimum over [0.1, 0.3] m lies at the lower bound and the maximum at the upper one."""
    design, obj = _radius_objective()
    low = optimize_design(design, obj, "minimize", method=method)
    high = optimize_design(design, obj, "maximize", method=method)
    assert low.x[0] == pytest.approx(0.1, abs=1e-6) and high.x[0] == pytest.approx(0.3, abs=1e-6)
    assert low.value < low.initial_value < high.value


def _attraction(solution):
    """``-|c_0 - c_1|^2``: maximized when the two cylinders touch at min_gap (a Custom term)."""
    c = solution.cylinders.centers
    d = c[0] - c[1]
    dc = np.zeros((2, 2))
    dc[0], dc[1] = -2 * d, 2 * d
    return -float(d @ d), dc, np.zeros(2)


@pytest.mark.parametrize("method", ["SLSQP", "trust-constr"])
def test_active_gap_constraint(method):
    """Two cylinders pulled together stop at the asked surface gap (the row active, to 1e-5 m)."""
    cyl = scatter.Cylinders([[0.0, 0.0], [2.0, 0.3]], [0.3, 0.2], kind="rigid")
    design = FreeDesign(cyl, move=np.array([False, True]), center_bounds=((-3.0, 3.0), (-3.0, 3.0)), min_gap=0.1)
    obj = Objective(Custom(_attraction), scatter.PlaneWave(0.0), MEDIUM, 500.0)
    res = optimize_design(design, obj, "maximize", method=method)
    gap = np.linalg.norm(res.cylinders.centers[1]) - 0.5
    assert gap == pytest.approx(0.1, abs=1e-5) and gap >= 0.1
    assert design.is_feasible(res.x)


def test_nearly_touching_cylinders_are_infeasible_and_every_feasible_layout_is_solvable():
    """A surface gap of 1e-5 m between two 0.3 m cylinders is below the floor GAP_FLOOR (a 1.2e-3 m
    gap here) even with min_gap = 0, so the start is refused in words; at the floor the layout is
    feasible and solvable, and a ready-made objective of the other sense is refused."""
    from scatter.design import GAP_FLOOR, DesignObjective

    cyl = scatter.Cylinders([[0.0, 0.0], [0.60001, 0.0]], [0.3, 0.3], kind="rigid")
    design = FreeDesign(cyl, center_bounds=((-2.0, 2.0), (-2.0, 2.0)))
    obj = Objective(TSCS(), *obj_args())
    with pytest.raises(ValueError, match=r"surface gap 1e-05 m < 0.0012 m \(0.002 of their radii"):
        optimize_design(design, obj)
    x = design.x0.copy()
    x[2] = 0.6 + GAP_FLOOR * 0.6 + 1e-9
    assert design.is_feasible(x) and design.solvable(x)
    with pytest.raises(ValueError, match="contradicts the objective's own sense"):
        optimize_design(design, DesignObjective(design, obj, 1), "minimize", x0=x)
    with pytest.raises(ValueError, match="returned complex numbers"):
        optimize_design(design, Objective(Custom(lambda s: (1j, np.zeros((2, 2)), np.zeros(2))), *obj_args()), x0=x)
    with pytest.raises(ValueError, match=r"keep-out point \[0.0, 0.0\] .* inside cylinder 0"):
        fixed = FreeDesign(cyl, move=np.array([False, True]), center_bounds=((-2.0, 2.0), (-2.0, 2.0)))
        optimize_design(fixed, Objective(PointIntensity([[0.0, 0.0]]), *obj_args()), x0=x[2:])


def obj_args():
    # 1 kHz: k a = 1.2, where the automatic truncation of nearly touching cylinders still fits in
    # doubles (at 200 Hz its order-80 Hankel functions of k a = 0.25 overflow)
    return scatter.PlaneWave(0.0), MEDIUM, 1000.0


def test_lbfgsb_refuses_gap_rows():
    cyl = scatter.Cylinders([[0.0, 0.0], [2.0, 0.3]], [0.3, 0.2], kind="rigid")
    design = FreeDesign(cyl, move=np.array([False, True]), center_bounds=((-3.0, 3.0), (-3.0, 3.0)))
    obj = Objective(Custom(_attraction), scatter.PlaneWave(0.0), MEDIUM, 500.0)
    with pytest.raises(ValueError, match="L-BFGS-B handles bounds only and this design has 1 gap"):
        optimize_design(design, obj, "maximize", method="L-BFGS-B")


def test_focusing_beats_the_start_and_keeps_clear_of_the_focus():
    """Maximizing the intensity at a point behind three movable cylinders raises it several-fold; the
    focal point becomes a keep-out point, so no cylinder covers it."""
    cyl = scatter.Cylinders([[0.0, -1.0], [0.0, 0.0], [0.0, 1.0]], [0.25, 0.25, 0.25], kind="rigid")
    focus = np.array([[2.0, 0.0]])
    design = FreeDesign(cyl, center_bounds=((-1.0, 1.5), (-2.0, 2.0)), min_gap=0.05)
    obj = Objective(PointIntensity(focus), scatter.PlaneWave(0.0), MEDIUM, 1000.0)
    res = optimize_design(design, obj, "maximize", max_iter=60)
    assert res.value > 1.5 * res.initial_value
    assert np.linalg.norm(res.cylinders.centers - focus, axis=1).min() > 0.25
    assert res.record.value.iloc[0] == res.initial_value and len(res.record) > 1


def test_gbo_is_a_client():
    """control's GBO runs through optimize_design: the same optimum as the design optimizer given the
    robot as the design."""
    import control
    from control.gbo import LayoutObjective
    from control.robot import Robot

    robot = Robot("P1")
    d0 = robot.config.initial_state(0, "test")
    direct = optimize_design(robot, LayoutObjective(robot, "suppress"), -1, x0=d0, max_iter=10)
    gbo = control.optimize_layout("P1", "suppress", seed=0, max_iter=10)
    np.testing.assert_array_equal(direct.x, gbo.state)
    assert direct.value == gbo.metric


def test_bad_input():
    cyl = _layout()
    with pytest.raises(ValueError, match="nothing to design"):
        FreeDesign(cyl, move=False, resize=False)
    with pytest.raises(ValueError, match="move must be"):
        FreeDesign(cyl, move=[1, 0, 1])
    with pytest.raises(
        ValueError, match=r"center_bounds must be \(\(x_min, x_max\), \(y_min, y_max\)\) m or \(3, 2, 2\)"
    ):
        FreeDesign(cyl, center_bounds=[0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="keep radii positive"):
        FreeDesign(cyl, move=False, resize=True, radius_bounds=(0.0, 1.0))
    design = FreeDesign(cyl, min_gap=0.05)
    obj = Objective(TSCS(), scatter.PlaneWave(0.0), MEDIUM, 500.0)
    with pytest.raises(ValueError, match=r"unknown method 'Newton'; valid methods are \['L-BFGS-B', 'SLSQP'"):
        optimize_design(design, obj, method="Newton")
    with pytest.raises(ValueError, match="sense must be"):
        optimize_design(design, obj, sense="largest")
    bad = design.x0.copy()
    bad[2:4] = [0.5, 0.2]  # cylinder 1 onto cylinder 0
    with pytest.raises(ValueError, match=r"infeasible: cylinders 0 and 1: surface gap -?[0-9.]+ m < min_gap 0.05"):
        optimize_design(design, obj, x0=bad)
    with pytest.raises(ValueError, match="frequencies must be positive"):
        Objective(TSCS(), scatter.PlaneWave(0.0), MEDIUM, [500.0, -1.0])
    with pytest.raises(ValueError, match="one per term"):
        Objective([TSCS(), TSCS()], scatter.PlaneWave(0.0), MEDIUM, 500.0, weights=[1.0])

    def nan_value(solution):
        return float("nan"), np.zeros((3, 2)), np.zeros(3)

    def wrong_shape(solution):
        return 1.0, np.zeros((2, 2)), np.zeros(3)

    with pytest.raises(ValueError, match="returned the value nan: expected one finite real number"):
        optimize_design(design, Objective(Custom(nan_value), scatter.PlaneWave(0.0), MEDIUM, 500.0))
    with pytest.raises(ValueError, match=r"shapes \(2, 2\) and \(3,\): expected d_centers \(3, 2\)"):
        optimize_design(design, Objective(Custom(wrong_shape), scatter.PlaneWave(0.0), MEDIUM, 500.0))
    with pytest.raises(ValueError, match="must return"):
        optimize_design(design, Objective(Custom(lambda s: 1.0), scatter.PlaneWave(0.0), MEDIUM, 500.0))
