"""Shaped scatterers in the FDTD: cut-cell coefficients from the true boundary, cross-validated
against the boundary-integral T-matrix (:mod:`scatter.boundary_integral`, accurate to 1e-10).

The cross-validation runs on the scenario's domain (Omega = [-15, 15]^2 m, line source at (-10, 0),
20 points per wavelength) as the circles' does; convergence and the cheaper checks on a reduced
domain (Omega = [-6, 6]^2 m, source at (-4, 0)). The limits are
those of the circles' cross-validation (tests/test_fdtd_crossval.py: 1 % penetrable, 2 % soft, 3 %
rigid and several scatterers, at 20 points per wavelength), which the same cut-cell rules reach on
smooth convex shapes.
"""

import numpy as np
import pytest
from fdtd_helpers import fdtd_solve, grid, simulation

import scatter
from control.scenarios import WORLD
from scatter.curves import CircleCurve, CShape, Ellipse, Kite, Star
from scatter.fdtd import Simulation
from scatter.fdtd.materials import CylinderArrays
from scatter.fdtd.shape_cells import fill_shapes

PEN = dict(sound_speed=1032.0, density=1000.0)  # the scenario's cylinder material
SMALL = dict(half_width=6.0, position=(-4.0, 0.0))  # the reduced domain


def _line_source(position):
    return scatter.LineSource(np.array(position, dtype=float), amplitude=WORLD.line_strength)


def _errors(shapes, fd, position):
    """(whole-field, points) relative L2 errors of the FDTD scattered field against the T-matrix:
    over Omega's cells wholly in the fluid and outside every circumscribed circle (where the
    T-matrix expansions converge), and at 24 points on a ring 0.5 m outside the first shape's
    circumscribed circle plus 5 points across Omega (cubic interpolation of the FDTD grid)."""
    tm = scatter.solve(shapes, _line_source(position), WORLD.frequency, WORLD.medium)
    xx, yy = np.meshgrid(fd.x, fd.x)
    pts = np.stack([xx.ravel(), yy.ravel()], axis=1)
    dist = np.linalg.norm(pts[:, None, :] - shapes.centers[None], axis=-1)
    sel = (dist > shapes.radii).all(axis=1) & (fd.fluid_fraction.ravel() >= 1.0)
    ref = tm.scattered(pts[sel])
    whole = np.linalg.norm(fd.scattered_field.ravel()[sel] - ref) / np.linalg.norm(ref)
    th = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
    ring = shapes.centers[0] + (shapes.radii[0] + 0.5) * np.stack([np.cos(th), np.sin(th)], axis=1)
    h = fd.grid.half_width
    far = np.array([[0.55, 0.35], [-0.45, 0.53], [0.67, -0.57], [0.25, 0.75], [-0.5, -0.58]]) * h
    probe = np.concatenate([ring, far])
    ref = tm.scattered(probe)
    points = np.linalg.norm(fd.scattered(probe) - ref) / np.linalg.norm(ref)
    return whole, points


# name: (shapes, whole-field limit, points limit); the measured errors are in docs/scatter.md
CASES = {
    "rigid ellipse": (lambda: scatter.Shapes(Ellipse(1.0, 0.5), [[0.2, 0.1]], 0.4, "rigid"), 0.03, 0.03),
    "soft ellipse": (lambda: scatter.Shapes(Ellipse(1.0, 0.5), [[0.2, 0.1]], 0.4, "soft"), 0.02, 0.02),
    "penetrable star": (lambda: scatter.Shapes(Star(0.9, 0.25, 5), [[0.2, 0.1]], 0.3, **PEN), 0.01, 0.01),
    # the C-shape's ring is 0.3 m = 4 cells thick around a resonant cavity, so twice as many cut
    # cells per area as a disc: 2 %, between the 1 % of one penetrable circle and the 3 % of layouts
    "penetrable C-shape": (lambda: scatter.Shapes(CShape(0.9, 0.3), [[0.2, 0.1]], 0.0, **PEN), 0.02, 0.02),
    "rigid ellipse and soft kite": (
        lambda: scatter.Shapes(
            [Ellipse(1.0, 0.5), Kite(0.6)], [[0.2, 1.2], [1.0, -1.6]], [0.4, 1.0], ["rigid", "soft"]
        ),
        0.03,
        0.03,
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_steady_scattered_field_of_shapes_matches_the_tmatrix(name):
    """The scenario's Omega = [-15, 15]^2 m, source at (-10, 0), 20 points per wavelength."""
    make, whole_limit, points_limit = CASES[name]
    shapes = make()
    fd = fdtd_solve(shapes)
    whole, points = _errors(shapes, fd, WORLD.source_position)
    assert whole < whole_limit
    assert points < points_limit


def test_error_of_a_rigid_c_shape_falls_with_resolution():
    """The rigid slit resonator, the hardest case (cut cells on both sides of a 4-cell ring whose
    rounded ends have a 2-cell radius of curvature, around a resonant cavity), on the reduced
    domain at 14, 20 and 28 points per wavelength: 7.8 %, 2.9 %, 1.9 % (3.3 % at 20 in the
    scenario's domain). The error decays at least like h^1.5, as the circles' (interfaces limit the
    4th-order scheme to about second order), and is within the 3 % of rigid layouts at 28."""
    shapes = scatter.Shapes(CShape(0.9, 0.3), [[0.2, 0.1]], 0.0, "rigid")
    ppws = [14.0, 20.0, 28.0]
    errors = [_errors(shapes, fdtd_solve(shapes, ppw, **SMALL), SMALL["position"])[0] for ppw in ppws]
    slope = -np.polyfit(np.log(ppws), np.log(errors), 1)[0]
    assert errors[-1] < 0.03
    assert slope > 1.5


# ---------------------------------------------------------------------------------------- circles


@pytest.mark.parametrize("kind", ["penetrable", "rigid", "soft"])
def test_polygon_coefficients_of_a_circle_match_the_disc_formulas(kind):
    """The shape path (polygon clipping of the 2048-gon) against the exact disc fractions: the
    inscribed polygon lies within the sagitta ``r (pi / 2048)^2 / 2 = 1.2e-6 m = 1.6e-5 dx`` of the
    circle, so area and blend fractions agree to 5e-5. Apertures and coefficients amplify it: a face
    nearly tangent to the circle cuts a chord that varies fast with the offset, ``K / nu_eff`` in
    sliver cells divides by nu_eff down to 0.02 here, ``b / theta`` by the crossing fraction, whose
    offset along a grazing face grows as 1 / sin. They agree to 1e-3 (the coefficients of their own
    value, or of the background's where smaller), and the same ones are switched off."""
    material = dict(sound_speed=1032.0, density=1200.0) if kind == "penetrable" else {}
    centre, radius = [[0.31, -0.17]], 1.03
    disc = Simulation(grid(20.0, 6.0), WORLD.medium, None, scatter.Cylinders(centre, [radius], kind, **material))
    shapes = scatter.Shapes(CircleCurve(radius), centre, 0.0, kind, **material)
    poly = Simulation(grid(20.0, 6.0), WORLD.medium, None, None)
    fill_shapes(shapes, CylinderArrays(shapes, WORLD.medium), poly._mats, poly._consts)
    names = "kp bx by phi wx wy openx openy".split()
    for name, a, b in zip(names, disc._mats, poly._mats):
        a, b = a.astype(float), b.astype(float)
        if name in ("kp", "bx", "by"):
            assert np.array_equal(a == 0, b == 0), name
            assert (np.abs(a - b) / np.maximum(np.abs(a), np.median(a[a > 0]))).max() < 1e-3, name
        else:
            assert np.abs(a - b).max() < (1e-3 if name.startswith("open") else 5e-5), name


def test_polygon_circle_gives_the_disc_field():
    """Stepping a rigid circle with the polygon's coefficients in place of the disc's: the field
    after 6 ms differs by far less than the discretization error (1 %): < 1e-3."""
    disc = simulation(scatter.Cylinders([[0.31, -0.17]], [1.03], "rigid"), **SMALL)
    poly = simulation(scatter.Cylinders([[0.31, -0.17]], [1.03], "rigid"), **SMALL)
    shapes = scatter.Shapes(CircleCurve(1.03), [[0.31, -0.17]], 0.0, "rigid")
    fill_shapes(shapes, CylinderArrays(shapes, WORLD.medium), poly._mats, poly._consts)
    steps = grid(20.0, 6.0).steps(6e-3)  # the wave reaches the circle (2.2 ms), then 3.8 periods
    disc.run(steps)
    poly.run(steps)
    a, b = disc.scattered_pressure(), poly.scattered_pressure()
    assert np.linalg.norm(a - b) < 1e-3 * np.linalg.norm(a)


def test_shapes_of_circles_run_as_cylinders_bit_for_bit():
    cyl = scatter.Cylinders([[0.5, 1.2], [2.8, -1.9]], [1.0, 0.7], ["rigid", "soft"])
    shapes = scatter.Shapes([CircleCurve(1.0), CircleCurve(0.7)], cyl.centers, [0.3, 2.0], ["rigid", "soft"])
    a, b = simulation(cyl, **SMALL), simulation(shapes, **SMALL)
    assert isinstance(b.cylinders, scatter.Cylinders)  # routed to the disc formulas: they can move
    for x, y in zip(a._mats, b._mats):
        assert np.array_equal(x, y)


# ---------------------------------------------------------------------------------------- physics


def test_overlapping_circumscribed_circles_are_fine_and_the_field_is_mirror_symmetric():
    """Two flat rigid ellipses 0.4 m apart whose circumscribed circles overlap (the T-matrix refuses
    them; the FDTD needs no re-expansion), placed symmetrically about y = 0 with the source on it:
    the grid, source and polygons are mirror symmetric, so the steady field is, to float32 rounding
    (1e-5 of the field)."""
    shapes = scatter.Shapes(Ellipse(1.0, 0.3), [[0.0, 0.5], [0.0, -0.5]], 0.0, "rigid")
    with pytest.raises(ValueError, match="circumscribed circles of these shapes overlap"):
        scatter.solve(shapes, _line_source(SMALL["position"]), WORLD.frequency, WORLD.medium)
    fd = fdtd_solve(shapes, 20.0, **SMALL)
    p = fd.scattered_field
    assert np.linalg.norm(p - p[::-1]) < 1e-5 * np.linalg.norm(p)
    between = np.array([[0.0, 0.0], [0.5, 0.02]])  # inside both circumscribed circles, in the fluid
    assert np.isfinite(fd.scattered(between)).all()


# ---------------------------------------------------------------------------------------- bad input


def test_a_shape_thinner_than_two_cells_is_refused():
    thin = scatter.Shapes(Ellipse(1.0, 0.05), [[0.0, 0.0]], 0.0, "soft")  # 0.1 m thick, dx = 0.0765 m
    with pytest.raises(
        ValueError, match=r"shape 0 \(Ellipse.*thinner than 2 cells \(0\.15\d* m at the grid's dx = 0\.07\d* m\)"
    ):
        simulation(thin, **SMALL)
    ring = scatter.Shapes(CShape(0.9, 0.12), [[0.0, 0.0]], 0.0, "rigid")
    with pytest.raises(ValueError, match="shape 0 \\(CShape.*thinner than 2 cells"):
        simulation(ring, **SMALL)


def _jump():
    """A rigid ellipse and a soft kite, and the same shifted by 0.15-0.18 m (2 cells) and turned."""
    before = scatter.Shapes([Ellipse(1.0, 0.5), Kite(0.6)], [[0.2, 1.2], [1.0, -1.6]], [0.4, 1.0], ["rigid", "soft"])
    return before, before.moved([[0.35, 1.1], [1.0, -1.75]], [0.5, 1.2])


def test_a_jump_rebuilds_the_coefficients_of_a_layout_built_there():
    """move_to restores the old boxes to the background and clips the new polygons: bit for bit
    the coefficients of a Simulation built at the new place; the moved soft kite's nodes hold p = 0."""
    before, after = _jump()
    moved, fresh = simulation(before, **SMALL), simulation(after, **SMALL)
    moved.run(grid(20.0, 6.0).steps(4e-3))  # the wave has reached both shapes
    moved.move_to(after.centers, angles=after.angles)
    assert moved.cylinders is not before and np.array_equal(moved.cylinders.angles, after.angles)
    for x, y in zip(moved._mats, fresh._mats):
        assert np.array_equal(x, y)
    inside = after.containing(np.stack(np.meshgrid(*(2 * [grid(20.0, 6.0).omega_centers])), -1).reshape(-1, 2))
    assert np.all(moved.pressure().ravel()[inside == 1] == 0.0)
    with pytest.raises(ValueError, match="shaped scatterers keep their size"):
        moved.move_to(after.centers, [1.0, 0.6])


def test_a_jumped_layout_reaches_the_steady_state_of_the_static_one():
    """After the jump the state follows the geometry and the transient leaves through the PML: the
    steady scattered amplitude (4 periods from 20 ms) equals the static layout's to 1e-4 (measured
    3.4e-5: what is left of the jump's transient, and float32 rounding of two different histories)."""
    before, after = _jump()
    g = grid(20.0, 6.0)
    moved, static = simulation(before, **SMALL), simulation(after, **SMALL)
    moved.run(g.steps(4e-3))
    moved.move_to(after.centers, angles=after.angles)
    static.run(g.steps(4e-3))
    amplitudes = []
    for sim in (moved, static):
        sim.run(g.steps(20e-3) - sim.step_index)
        sim.start_dft()
        sim.run(4 * g.steps_per_period)
        amplitudes.append(sim.dft_amplitude() - sim.incident.amplitude)
    assert np.linalg.norm(amplitudes[0] - amplitudes[1]) < 1e-4 * np.linalg.norm(amplitudes[1])


def _fluid_pressure(sim):
    """Omega's pressure at the cells wholly in the fluid (a rigid body's nodes hold what they had when
    it covered them, which no rule reads)."""
    o = sim.grid.omega
    return np.where(sim._mats[3][o, o] >= 1.0, sim.pressure(), 0.0)


def _moving_circle(layout, velocity, jump=None, places=None, bounds=None):
    """A circle of radius 0.8 m at (0.5, 0.3) on the reduced domain: 8 ms still, 10 ms at
    ``velocity`` m/s (``run(velocities=)``, or ``move_to`` at ``places`` for the sub-runs between
    step ``bounds``), 2 ms still; (E_sc of the last 12 ms, the fluid's pressure at the end)."""
    import scatter.fdtd.simulation as simulation_module

    g = grid(20.0, 6.0)
    sim = simulation(layout, **SMALL)
    sim.run(g.steps(8e-3))
    steps, u = g.steps(10e-3), np.array([velocity], dtype=float)
    if places is None:
        saved = simulation_module.SHAPE_JUMP
        simulation_module.SHAPE_JUMP = saved if jump is None else jump
        try:
            parts = [sim.run(steps, velocities=u)]
        finally:
            simulation_module.SHAPE_JUMP = saved
    else:
        parts = []
        for k, c in enumerate(places):
            sim.move_to(c)
            parts.append(sim.run(int(bounds[k + 1] - bounds[k])))
        sim.move_to(layout.centers + u * steps * g.dt)
    parts.append(sim.run(g.steps(2e-3)))
    assert np.allclose(sim.cylinders.centers, layout.centers + u * steps * g.dt, rtol=0, atol=1e-12)
    return np.concatenate([e.scattered for e in parts]), _fluid_pressure(sim)


def _relative(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_a_moving_penetrable_shape_converges_to_its_circle_moving_every_step():
    """A circle given as a curve (Ellipse(0.8, 0.8), penetrable) moves by jumps of at most
    SHAPE_JUMP cells; the same disc as a Cylinder moves every step. The penetrable rules carry no
    state, so the jumps converge to the continuous motion, at least at first order in the jump: the
    fluid's pressure 2 ms after a 10 ms move at 60 m/s within 1 % at the default 0.25 cells
    (sub-runs of 0.23 cells; measured 0.33 %), and at least 1.6x larger at 0.5 cells (sub-runs of
    0.48 cells, 2.1x longer; measured 0.95 %, 2.9x)."""
    c0 = [[0.5, 0.3]]
    disc = scatter.Cylinders(c0, [0.8], "penetrable", **PEN)
    curve = scatter.Shapes(Ellipse(0.8, 0.8), c0, 0.0, **PEN)
    _, reference = _moving_circle(disc, (60.0, 0.0))
    errors = [_relative(_moving_circle(curve, (60.0, 0.0), jump)[1], reference) for jump in (0.5, None)]
    assert errors[1] < 0.01
    assert errors[0] / errors[1] > 1.6


@pytest.mark.parametrize("kind", ["rigid", "soft"])
def test_moving_rigid_and_soft_shapes_jump_as_their_circles_do(kind):
    """The rigid and soft rules follow the state at every rebuild, so how often they are applied
    matters (a rigid disc jumping every 0.125-0.5 cells differs from the same disc moving every step
    by a few percent in the fluid's pressure at 60 m/s: the circles' own rules, docs/scatter.md). A moving
    shape takes the circles' jumps: a circle as a curve moving at 60 m/s by sub-stepped jumps (35 of
    them) equals the disc jumping (move_to) to the same places within 1e-3 in the fluid's pressure
    and E_sc (measured rigid 3.6e-4 and 2.8e-4, soft 1.4e-5 and 1.4e-6). The static layouts differ
    by 1.2e-6 (the 2048-gon's areas, 1.6e-6 below the disc's); a cut fraction near a threshold
    (a node uncovered or not) makes the rest. Seeding an uncovered node from a neighbour's stale
    pressure, which this sweep order avoids, had made 5.3e-3 (at 38 jumps)."""
    c0, u = np.array([[0.5, 0.3]]), np.array([60.0, 0.0])
    curve = scatter.Shapes(Ellipse(0.8, 0.8), c0, 0.0, kind)
    from scatter.fdtd.simulation import SHAPE_JUMP, sub_runs

    g = grid(20.0, 6.0)
    steps = g.steps(10e-3)
    bounds = sub_runs(steps, np.hypot(*u) * steps * g.dt / g.dx, SHAPE_JUMP)  # the run's own schedule
    assert len(bounds) - 1 == 35
    places = [c0 + u * 0.5 * (bounds[k] + bounds[k + 1]) * g.dt for k in range(len(bounds) - 1)]
    e_shape, p_shape = _moving_circle(curve, u)
    e_disc, p_disc = _moving_circle(scatter.Cylinders(c0, [0.8], kind), u, places=places, bounds=bounds)
    assert _relative(p_shape, p_disc) < 1e-3
    assert np.max(np.abs(e_shape - e_disc)) < 1e-3 * np.max(e_disc)


def test_a_turning_shape_ends_as_a_layout_built_there():
    """run(angular_velocities=) turns a rigid ellipse by 0.3 rad in 10 ms while it moves: it ends at
    the path's end with the coefficients of a Simulation built there, bit for bit, and the run
    returns every step's energies."""
    shapes = scatter.Shapes(Ellipse(1.0, 0.5), [[0.2, 0.1]], 0.4, "rigid")
    g = grid(20.0, 6.0)
    sim = simulation(shapes, **SMALL)
    sim.run(g.steps(4e-3))
    steps = g.steps(10e-3)
    e = sim.run(steps, velocities=[[10.0, 5.0]], angular_velocities=[30.0], record_frames=True)
    assert len(e) == steps and e.frames.shape[0] == steps and np.all(np.diff(e.times) > 0)
    end = shapes.moved(shapes.centers + np.array([[10.0, 5.0]]) * steps * g.dt, shapes.angles + 30.0 * steps * g.dt)
    assert np.allclose(sim.cylinders.angles, end.angles, rtol=0, atol=1e-14)
    fresh = simulation(end, **SMALL)
    for x, y in zip(sim._mats, fresh._mats):
        assert np.array_equal(x, y)


def test_a_short_or_still_shape_run_takes_every_step_and_ends_at_the_path_end():
    """No jump for no steps or no speed; few steps for a long path: one jump per step at most, the
    shapes at the path's end, every step's energies returned."""
    shapes = scatter.Shapes(Ellipse(1.0, 0.5), [[0.2, 0.1]], 0.4, "penetrable", **PEN)
    sim = simulation(shapes, **SMALL)
    e = sim.run(0, velocities=[[30.0, 0.0]])
    assert len(e) == 0 and sim.cylinders is shapes
    e = sim.run(7, velocities=[[0.0, 0.0]], angular_velocities=[0.0])
    assert len(e) == 7 and sim.cylinders is shapes and sim.step_index == 7
    dt = sim.grid.dt
    e = sim.run(5, velocities=[[3000.0, 0.0]])  # 2.5 cells per step: a jump every step
    assert len(e) == 5 and sim.step_index == 12 and np.all(np.diff(e.times) > 0)
    assert np.allclose(sim.cylinders.centers, [[0.2 + 3000.0 * 5 * dt, 0.1]], rtol=0, atol=1e-12)


def test_a_shape_motion_is_checked_before_it_is_taken():
    shapes = scatter.Shapes(Ellipse(1.0, 0.5), [[0.2, 0.1]], 0.4, "rigid")
    sim = simulation(shapes, **SMALL)
    steps = grid(20.0, 6.0).steps(10e-3)
    with pytest.raises(ValueError, match=r"the commanded motion breaks the layout .* s into it: .*PML"):
        sim.run(steps, velocities=[[500.0, 0.0]])  # 5 m in 10 ms: into the absorbing layer
    assert sim.step_index == 0 and sim.cylinders is shapes
    with pytest.raises(ValueError, match="shaped scatterers keep their size"):
        sim.run(10, velocities=[[1.0, 0.0]], radius_rates=[0.1])
    with pytest.raises(ValueError, match=r"angular_velocities finite \(1,\) rad/s"):
        sim.run(10, angular_velocities=[np.nan])
    discs = simulation(scatter.Cylinders([[0.2, 0.1]], [0.5], "rigid"), **SMALL)
    with pytest.raises(ValueError, match="angular_velocities turns shaped scatterers"):
        discs.run(10, angular_velocities=[1.0])


def test_points_inside_a_shape_and_shapes_near_the_pml_are_refused():
    shapes = scatter.Shapes(Ellipse(1.0, 0.5), [[0.2, 0.1]], 0.4, "soft")
    fd = fdtd_solve(shapes, 20.0, **SMALL)
    with pytest.raises(ValueError, match=r"inside shape 0 \(Ellipse"):
        fd.scattered(np.array([[0.2, 0.1]]))
    near = np.array([[0.2, 1.0]])  # outside the ellipse, inside its circumscribed circle: the FDTD knows it
    assert np.isfinite(fd.scattered(near)).all()
    edge = scatter.Shapes(Ellipse(1.0, 0.5), [[5.0, 0.0]], 0.0, "soft")
    with pytest.raises(ValueError, match="shape 0 .*circumscribed radius 1 m.* of the PML"):
        simulation(edge, **SMALL)
