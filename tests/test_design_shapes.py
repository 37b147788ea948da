"""The design optimizer over shaped scatterers (:class:`scatter.Shapes` in :class:`scatter.design.FreeDesign`):
gradients in centres and rotation angles against finite differences, the rows on the circumscribed
circles, an optimum known by symmetry, an active gap row, and bad input."""

import numpy as np
import pytest
from helpers import design_fd_check

import scatter
from control.scenarios import WORLD
from scatter.curves import CShape, Ellipse, Star
from scatter.design import TSCS, Custom, FreeDesign, Objective, PointIntensity, RegionEnergy, optimize_design
from scatter.region import Rectangle

MEDIUM = WORLD.medium
CENTERS = np.array([[0.0, 0.0], [2.4, 0.6], [-0.6, 2.3]])
ANGLES = np.array([0.3, -0.7, 1.1])


def _shapes(kind="rigid"):
    curves = [Ellipse(0.8, 0.35), CShape(0.6, 0.2, 0.85 * np.pi), Star(0.5, 0.2, 3)]
    material = dict(sound_speed=2000.0, density=1500.0) if kind == "penetrable" else {}
    return scatter.Shapes(curves, CENTERS, ANGLES, kind, **material)


@pytest.mark.parametrize("kind", ["rigid", "penetrable"])
def test_design_gradient_in_centres_and_angles_matches_finite_differences(kind):
    """TSCS, a point intensity of the total field and a Custom term in the angles, over two
    frequencies and a line source, through a design with two moving centres and three free angles."""
    shapes = _shapes(kind)
    design = FreeDesign(shapes, move=np.array([True, False, True]), rotate=True)
    assert design.size == 2 * 2 + 3 and np.array_equal(design.x0, [0.0, 0.0, -0.6, 2.3, *ANGLES])

    def cosines(solution):  # sum_j cos(alpha_j): the angle column of the pull-back alone
        a = solution.cylinders.angles
        return float(np.sum(np.cos(a))), np.zeros((3, 2)), -np.sin(a)

    obj = Objective(
        [TSCS(), PointIntensity([[4.5, -1.0], [3.5, 3.0]], [1.0, 0.5]), Custom(cosines)],
        scatter.LineSource([-5.0, 0.4]),
        MEDIUM,
        [600.0, 1000.0],
        weights=[1.0, 3.0, 0.2],
        frequency_weights=[0.3, 0.7],
        order=[14, 16, 12],  # fixed: both sides of the differences see one truncation
    )
    assert design_fd_check(design, obj, design.x0) > 0


def test_scattered_intensity_gradient_in_angles_alone():
    """``|P_sc|^2`` at one point under a plane wave, with the angles the only parameters (a design
    with no rows: centres fixed)."""
    design = FreeDesign(_shapes(), move=False, rotate=True)
    assert len(design.constraints(design.x0)[0]) == 0
    obj = Objective(PointIntensity([[4.0, 2.0]], field="scattered"), scatter.PlaneWave(0.3), MEDIUM, 800.0)
    design_fd_check(design, obj, design.x0)


def test_rows_are_the_gaps_of_the_circumscribed_circles_and_constant_in_the_angles():
    """``|c_i - c_j| - R_i - R_j - min_gap`` with ``R`` the circumradii (the curves' reach), the
    keep-out clearance ``|c_j - p| - R_j - clearance``; turning a shape changes neither."""
    shapes = _shapes()
    design = FreeDesign(shapes, rotate=True, min_gap=0.05, keep_out=[[-3.0, 0.0]], clearance=0.2)
    r = shapes.radii
    g, jac = design.constraints(design.x0)
    expected = [np.linalg.norm(CENTERS[i] - CENTERS[j]) - r[i] - r[j] - 0.05 for i, j in ((0, 1), (0, 2), (1, 2))]
    np.testing.assert_allclose(g[:3], expected, rtol=1e-14)
    assert g[3] == pytest.approx(3.0 - r[0] - 0.2, rel=1e-14)
    assert np.array_equal(jac[:, 6:], np.zeros((len(g), 3)))  # the angle columns
    turned = design.x0.copy()
    turned[6:] += [0.4, -1.3, 2.0]
    assert np.array_equal(design.constraints(turned)[0], g)
    # the layout of x: centres and angles where x puts them, curves and kind kept
    layout = design.cylinders(turned)
    assert np.array_equal(layout.angles, turned[6:]) and layout.curves == shapes.curves


def test_the_angle_gradient_of_a_mirror_symmetric_lattice_is_antisymmetric():
    """C-shapes on a 3 x 3 lattice, every slit facing the plane wave along +x, focus on the axis:
    the problem is mirror symmetric about y = 0 (the mirror maps a shape at angle alpha at (x, y) to
    -alpha at (x, -y)), so dJ/dalpha is odd under the mirror: zero on the axis, opposite across it
    (to round-off, 1e-9 of the largest component); the centres' y-derivative likewise."""
    xs = np.array([-0.5, 0.0, 0.5])
    centers = np.array([(x, y) for x in xs for y in xs])
    rings = scatter.Shapes(CShape(0.2, 0.05, 0.9 * np.pi), centers, 0.0, "rigid")
    design = FreeDesign(rings, move=False, rotate=True)
    obj = Objective(PointIntensity([[2.0, 0.0]]), scatter.PlaneWave(0.0), MEDIUM, 550.0)
    _, dc, da = obj(design.cylinders(design.x0))
    mirror = [np.flatnonzero((centers == [x, -y]).all(axis=1))[0] for x, y in centers]
    assert np.abs(da + da[mirror]).max() < 1e-9 * np.abs(da).max()
    assert np.abs(dc[:, 1] + dc[mirror, 1]).max() < 1e-9 * np.abs(dc).max()
    assert np.abs(da).max() > 0  # off the axis the shapes do feel their rotation


def test_a_sweep_of_shapes_takes_their_own_automatic_orders():
    """The objective's one truncation for a band (``sweep_orders``) is, for shapes, the largest of
    the a-priori automatic orders over the band (each shape's own T-matrix profile; without the
    solve's a-posteriori check), not the circle rule on the circumscribed circles, and never above
    the checked orders of :func:`scatter.solve`."""
    from scatter.solvers import resolve_orders
    from scatter.spectrum import sweep_orders

    shapes, src = _shapes(), scatter.PlaneWave(0.0)
    band = (600.0, 900.0)
    a_priori = [resolve_orders(shapes, src, MEDIUM.wavenumber(f), None, medium=MEDIUM, checked=False) for f in band]
    orders = sweep_orders(shapes, src, list(band), MEDIUM)
    assert np.array_equal(orders, np.max(a_priori, axis=0))
    checked = np.max([scatter.solve(shapes, src, f, MEDIUM).orders for f in band], axis=0)
    assert (orders <= checked).all()
    circles = np.max(
        [resolve_orders(shapes.bounding(), src, MEDIUM.wavenumber(f), None, medium=MEDIUM) for f in band], 0
    )
    assert not np.array_equal(orders, circles)


def _single_ellipse():
    """One rigid ellipse (semi-axes 1 and 0.4 m) under a plane wave along +x at k a = 2 (487 Hz)."""
    one = scatter.Shapes(Ellipse(1.0, 0.4), [[0.0, 0.0]], 0.4, "rigid")
    f = 2.0 * MEDIUM.sound_speed / (2 * np.pi * 1.0)
    obj = Objective(TSCS(), scatter.PlaneWave(0.0), MEDIUM, f)
    design = FreeDesign(one, move=False, rotate=True, angle_bounds=(-1.0, 2.5))
    return design, obj


@pytest.mark.parametrize(("sense", "optimum"), [("minimize", 0.0), ("maximize", np.pi / 2)])
def test_a_single_ellipse_turns_end_on_to_hide_and_broadside_to_scatter(sense, optimum):
    """The TSCS of an ellipse under a plane wave along x is pi-periodic in its angle and even about 0
    and pi/2 (the mirror y -> -y maps the ellipse at alpha to -alpha, and the cross-section is mirror
    invariant), so those are its stationary points: end-on (long axis along the wave, the smallest
    shadow) and broadside. A scan over [0, pi/2] confirms that end-on is the minimum and broadside the
    maximum at k a = 2; L-BFGS-B from 0.4 rad, both inside the bounds, must land on the right one to
    1e-4 rad (the exact gradient stops it at |dJ/dalpha| / J0 < 1e-5, i.e. ~1e-5 rad of a curvature
    of order one)."""
    design, obj = _single_ellipse()
    scan = np.linspace(0.0, np.pi / 2, 7)
    sigma = np.array([obj(design.cylinders([a]))[0] for a in scan])
    assert np.all(np.diff(sigma) > 0)  # end-on smallest, broadside largest, monotone between
    res = optimize_design(design, obj, sense, method="L-BFGS-B", ftol=1e-14)
    assert res.x[0] == pytest.approx(optimum, abs=1e-4)
    better = res.value < res.initial_value if sense == "minimize" else res.value > res.initial_value
    assert better and res.cylinders.angles[0] == res.x[0]
    assert res.value == pytest.approx(sigma[0] if sense == "minimize" else sigma[-1], rel=1e-7)


def test_moving_shapes_stop_at_the_gap_of_their_circumscribed_circles():
    """Two C-shapes pulled together (a Custom term) while free to turn: SLSQP stops where their
    circumscribed circles are ``min_gap`` apart (the row active, to 1e-5 m), whatever the angles."""

    def attraction(solution):
        d = solution.cylinders.centers[0] - solution.cylinders.centers[1]
        return -float(d @ d), np.array([-2 * d, 2 * d]), np.zeros(2)

    shapes = scatter.Shapes(CShape(0.5, 0.15), [[0.0, 0.0], [2.5, 0.4]], [0.0, 2.0], "rigid")
    design = FreeDesign(
        shapes, move=np.array([False, True]), rotate=True, center_bounds=((-3, 3), (-3, 3)), min_gap=0.1
    )
    obj = Objective(Custom(attraction), scatter.PlaneWave(0.0), MEDIUM, 500.0)
    res = optimize_design(design, obj, "maximize", method="SLSQP")
    gap = np.linalg.norm(res.cylinders.centers[1]) - 2 * shapes.radii[0]
    assert gap == pytest.approx(0.1, abs=1e-5) and gap >= 0.1 and design.is_feasible(res.x)


def test_bad_input_for_shapes():
    shapes = _shapes()
    with pytest.raises(ValueError, match="resize and radius_bounds are for cylinders.*rotate="):
        FreeDesign(shapes, resize=True)
    with pytest.raises(ValueError, match="resize and radius_bounds are for cylinders"):
        FreeDesign(shapes, radius_bounds=(0.1, 0.2))
    cyl = scatter.Cylinders([[0.0, 0.0], [2.0, 0.0]], 0.3, "rigid")
    with pytest.raises(ValueError, match="a circle has no orientation"):
        FreeDesign(cyl, rotate=True)
    with pytest.raises(ValueError, match="nothing to design"):
        FreeDesign(shapes, move=False)
    with pytest.raises(ValueError, match="angle_bounds must be"):
        FreeDesign(shapes, move=False, rotate=True, angle_bounds=(1.0, -1.0))
    with pytest.raises(ValueError, match="circumscribed circles of these shapes overlap"):
        FreeDesign(scatter.Shapes(Ellipse(1.0, 0.2), [[0, 0], [1.5, 0.0]], [0.0, np.pi / 2], "rigid"), rotate=True)
    design = FreeDesign(shapes, move=False, rotate=True)
    src = scatter.PlaneWave(0.0)
    # a region whose side a circumscribed circle crosses (region energies of shapes need them wholly out or in)
    with pytest.raises(ValueError, match="wholly outside or wholly inside the region"):
        optimize_design(design, Objective(RegionEnergy(Rectangle(-0.5, 5.0, -1.0, 1.0)), src, MEDIUM, 500.0))
    # outside the ellipse but inside its circumscribed circle: the expansions do not converge there
    with pytest.raises(ValueError, match=r"keep-out point \[0.0, 0.6\] .* inside the circumscribed circle of shape 0"):
        optimize_design(design, Objective(PointIntensity([[0.0, 0.6]]), src, MEDIUM, 500.0), "maximize")
    with pytest.raises(ValueError, match=r"expected d_centers \(3, 2\) and d_angles \(3,\)"):
        optimize_design(design, Objective(Custom(lambda s: (1.0, np.zeros((3, 2)), np.zeros(2))), src, MEDIUM, 500.0))
    moving = FreeDesign(shapes, move=True, center_bounds=((-4, 4), (-4, 4)), min_gap=0.05)
    bad = moving.x0.copy()
    bad[2:4] = [1.0, 0.2]  # shape 1's circumscribed circle over shape 0's
    with pytest.raises(ValueError, match=r"infeasible: shapes 0 and 1: gap of their circumscribed circles -[0-9.]+ m"):
        optimize_design(moving, Objective(TSCS(), src, MEDIUM, 500.0), x0=bad)
