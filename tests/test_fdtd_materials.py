"""Material coefficients near cylinders: conservation of what the sub-cell averages average,
and moving cylinders (band rebuilds) agreeing with building the layout afresh."""

import math

import numpy as np
import pytest
from fdtd_helpers import grid, simulation, source
from helpers import layout

import scatter
from control.scenarios import WORLD
from scatter.fdtd import Simulation


def test_harmonic_stiffness_average_conserves_compliance():
    """sum (1/K_cell - 1/K0) dA = pi r^2 (1/K1 - 1/K0): the cell compressibility is the area mean."""
    cyl = layout([[0.31, -0.27]], [1.0])
    sim = simulation(cyl, with_incident=False)
    g = grid()
    k = sim.kp / sim._scale_k
    k0, k1 = sim.k0, 1000.0 * 1032.0**2
    total = np.sum(1.0 / k - 1.0 / k0) * g.dx**2
    assert total == pytest.approx(math.pi * (1 / k1 - 1 / k0), rel=1e-6)
    assert (1 - sim.phi).sum() * g.dx**2 == pytest.approx(math.pi, rel=1e-6)


def test_rigid_apertures_block_the_disc():
    """The closed parts of a row's x faces integrate (midpoint rule in x) to the area of the disc
    within the row's strip; the cells' covered fractions sum to it exactly."""
    from scatter.fdtd.geometry import rect_fraction

    cyl = scatter.Cylinders([[0.31, -0.27]], [1.0], "rigid")
    sim = simulation(cyl, with_incident=False)
    g = grid()
    j = g.index_of(0.0)
    y0, y1 = g.centers[j] - g.dx / 2, g.centers[j] + g.dx / 2
    strip = rect_fraction(-2.0, 2.0, y0, y1, 0.31, -0.27, 1.0) * 4.0 * g.dx
    # the chord ends are square-root kinks: the midpoint rule converges like dx^1.5 there
    assert np.sum(1 - sim.openx[j]) * g.dx**2 == pytest.approx(strip, rel=1e-2)
    assert np.sum(1 - sim.phi[j]) * g.dx**2 == pytest.approx(strip, rel=1e-6)


@pytest.mark.parametrize("kind", ["penetrable", "rigid", "soft"])
def test_band_rebuild_after_a_move_equals_a_fresh_build(kind):
    """Small moves rebuild only a band around the outlines; the coefficients must equal those of
    a simulation built at the final position (every array, every element)."""
    c0 = np.array([[0.31, -0.27], [3.2, 2.1]])
    radii = np.array([1.0, 0.6])
    cyl = layout(c0, radii, kind, rho1=1300.0)
    g = grid()
    moving = Simulation(g, WORLD.medium, source(), cyl)
    steps = 12
    velocity = np.array([[0.2, -0.15], [-0.1, 0.25]]) / 1e-3  # m/s, about a robot's speed
    rates = np.array([0.05, -0.04]) / 1e-3
    moving.run(steps, velocities=velocity, radius_rates=rates)
    t = steps * g.dt
    fresh = Simulation(g, WORLD.medium, source(), layout(c0 + velocity * t, radii + rates * t, kind, rho1=1300.0))
    for name in ("kp", "bx", "by", "phi", "wx", "wy", "openx", "openy"):
        np.testing.assert_allclose(getattr(moving, name), getattr(fresh, name), rtol=2e-6, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("kind", ["penetrable", "rigid", "soft"])
def test_move_to_with_centre_and_radius_together_equals_a_fresh_build(kind):
    """A jump of half a cell in the centre and in the radius at once (the band must cover the sum)."""
    rng = np.random.default_rng(3)
    g = grid()
    for _ in range(6):
        c0 = rng.uniform(-3, 3, (2, 2)) + np.array([[0.0, 0.0], [4.0, 0.0]])
        radii = rng.uniform(0.5, 1.0, 2)
        sim = Simulation(g, WORLD.medium, source(), layout(c0, radii, kind, rho1=1300.0))
        shift = rng.normal(size=(2, 2))
        shift *= 0.5 * g.dx / np.linalg.norm(shift, axis=1, keepdims=True)
        new_c, new_r = c0 + shift, radii + 0.5 * g.dx * np.array([1.0, -1.0])
        sim.move_to(new_c, new_r)
        fresh = Simulation(g, WORLD.medium, source(), layout(new_c, new_r, kind, rho1=1300.0))
        for name in ("kp", "bx", "by", "phi", "wx", "wy", "openx", "openy"):
            np.testing.assert_allclose(getattr(sim, name), getattr(fresh, name), rtol=2e-6, atol=1e-12, err_msg=name)


def test_static_materials_of_matched_cylinder_are_the_background():
    cyl = layout([[0.0, 0.0]], [1.0], c1=WORLD.medium.sound_speed, rho1=WORLD.medium.density)
    sim = simulation(cyl, with_incident=False)
    assert np.allclose(sim.kp, sim._scale_k * sim.k0, rtol=1e-6)
