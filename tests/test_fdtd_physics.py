"""Time-domain physics: the source contract, the free field, the PML, long-run stability and motion."""

import numpy as np
import pytest
from fdtd_helpers import grid, incident, simulation, source
from helpers import layout
from scipy import integrate, special

import scatter
from control.scenarios import WORLD
from scatter.fdtd import GaussianSource, Grid, Simulation
from scatter.fdtd.incident import IncidentField
from scatter.fdtd.source import ramp_integral


def test_source_time_integral_closed_form():
    src = source()
    for t in (0.0007, 0.0031, 0.004, 0.0123):
        ref = integrate.quad(lambda s: float(src.ramp(s)), 0, t, weight="cos", wvar=src.omega, epsabs=1e-15)[0]
        assert ramp_integral(t, src.omega, src.ramp_time) == pytest.approx(ref, abs=1e-12)
    # a whole number of ramp periods leaves no static offset
    assert abs(float(src.time_integral(src.ramp_time))) < 1e-15


def test_free_field_matches_the_line_source():
    """After the ramp, the incident run is Re[S (i/4) H0(k r) e^{-iwt}] with S = A exp(-(k sigma)^2/2)."""
    inc = incident()
    g = grid()
    x = g.omega_centers
    xx, yy = np.meshgrid(x, x)
    r = np.hypot(xx - WORLD.source_position[0], yy - WORLD.source_position[1])
    ref = WORLD.line_strength * 0.25j * special.hankel1(0, WORLD.wavenumber * r)
    annulus = (r > 2.0) & (r < 12.0)
    err = np.linalg.norm((inc.amplitude - ref)[annulus]) / np.linalg.norm(ref[annulus])
    assert err < 5e-3
    # and the scenario's normalization: |P_inc(0, 0)| = 1
    assert abs(inc.amplitude[len(x) // 2, len(x) // 2]) == pytest.approx(1.0, abs=5e-3)


def test_dispersion_correction_makes_the_amplitude_independent_of_the_time_step():
    """Same cells, Courant 0.5 and 0.3: with the stiffness scaled by (w~/w)^2 and the source by
    w~/w the steady amplitude does not depend on dt (without the source scaling they differ by
    ~7e-4, without any correction by ~9e-3)."""
    amplitudes = []
    for courant in (0.5, 0.3):
        g = Grid.for_domain(6.0, WORLD.frequency, WORLD.medium.sound_speed, courant=courant)
        src = GaussianSource((-3.0, 0.0), WORLD.source_width, 1.0, WORLD.frequency)
        sim = Simulation(g, WORLD.medium, src)
        sim.run(g.steps(0.03) + g.steps_per_period - g.steps(0.03) % g.steps_per_period)
        sim.start_dft()
        sim.run(4 * g.steps_per_period)
        amplitudes.append(sim.dft_amplitude())
        x = g.omega_centers
    xx, yy = np.meshgrid(x, x)
    ring = (np.hypot(xx + 3.0, yy) > 1.5) & (np.hypot(xx + 3.0, yy) < 5.0)
    a, b = (amp[ring] for amp in amplitudes)
    assert np.linalg.norm(a - b) < 5e-5 * np.linalg.norm(b)


@pytest.mark.parametrize("kind", ["rigid", "soft"])
def test_closed_box_conserves_energy_with_cylinders(kind):
    """No PML, no source, random initial pressure: the blended 4th/2nd-order operator with cut
    cells or ghost-fluid faces is self-adjoint, so the field neither grows nor decays (a growing
    mode would show within 20,000 steps)."""
    g = Grid.for_domain(3.0, WORLD.frequency, WORLD.medium.sound_speed, points_per_wavelength=12)
    cyl = scatter.Cylinders([[0.35, -0.2], [-1.1, 0.9]], [0.6, 0.35], kind)
    sim = Simulation(g, WORLD.medium, None, cyl, pml_reflection=1 - 1e-12)
    rng = np.random.default_rng(0)
    sim.p[:] = np.where(sim.kp > 0, rng.normal(size=sim.p.shape), 0.0).astype(np.float32)
    sim.px[:] = 0.5 * sim.p
    sim.py[:] = 0.5 * sim.p
    levels = []
    for _ in range(40):
        sim.run(500)
        levels.append(float(np.sum(np.square(sim.p, dtype=np.float64))))
    early, late = np.mean(levels[4:12]), np.mean(levels[-8:])
    assert 0.5 * early < late < 1.5 * early


def test_incident_field_becomes_periodic_and_is_stored_once():
    inc = incident()
    g = grid()
    assert inc.n_transient < g.steps(0.05)  # the switch-on transient leaves Omega within 50 ms
    assert len(inc.frames) == inc.n_transient + g.steps_per_period
    np.testing.assert_array_equal(
        inc.frame(inc.n_transient + 5 * g.steps_per_period + 3), inc.frame(inc.n_transient + 3)
    )


def test_pml_reflection_against_a_larger_domain():
    """The same source on Omega = [-6, 6]^2 and [-12, 12]^2 (identical dx, dt): over Omega the small
    run differs from the reference only by what its PML reflects, < 1e-3 of the incident amplitude."""
    small = Grid.for_domain(6.0, WORLD.frequency, WORLD.medium.sound_speed)
    big = Grid(
        dx=small.dx,
        dt=small.dt,
        n_omega=2 * small.n_omega,
        n_pml=small.n_pml,
        half_width=12.0,
        frequency=small.frequency,
        steps_per_period=small.steps_per_period,
        c_max=small.c_max,
    )
    src = GaussianSource((-3.0, 0.0), WORLD.source_width, 1.0, WORLD.frequency)
    a, b = Simulation(small, WORLD.medium, src), Simulation(big, WORLD.medium, src)
    steps = small.steps(24.0 / WORLD.medium.sound_speed)  # 15.7 ms, 20 reflection lengths of the small PML
    q = small.n_omega // 2
    worst = peak = 0.0
    for _ in range(steps // 20):
        a.run(20)
        b.run(20)
        pa, pb = a.pressure(), b.pressure()[q : 3 * q, q : 3 * q]
        worst = max(worst, float(np.max(np.abs(pa - pb))))
        peak = max(peak, float(np.max(np.abs(pb[:, 3 * q // 2 :]))))  # incident amplitude away from the source
    assert worst < 1e-3 * peak


def test_energies_are_never_negative_before_and_after_the_wave_arrives():
    """``E_sc``, ``E_focus`` and the incident energy integrate squares over the fluid cells: never
    negative, also while the field is ~0 before the wave reaches the cylinders (where the cut-cell
    corrections once left -2e-40) and inside a penetrable cylinder in the focus quadrant."""
    g = Grid.for_domain(6.0, WORLD.frequency, WORLD.medium.sound_speed, points_per_wavelength=8)
    src = GaussianSource((-4.0, 0.0), 0.3, 1.0, WORLD.frequency)
    cyl = scatter.Cylinders(
        [[3.0, 2.0], [1.0, -3.0]], [1.0, 0.6], ["penetrable", "rigid"], sound_speed=1032.0, density=1000.0
    )
    sim = Simulation(g, WORLD.medium, src, cyl, incident=IncidentField.compute(g, WORLD.medium, src))
    e = sim.run(g.steps(8e-3), velocities=[[50.0, 0.0], [0.0, 50.0]])
    for signal in (e.scattered, e.focus, e.incident):
        assert (signal >= 0).all()
    assert e.scattered[-1] > 0 and e.focus[-1] > 0  # the wave has arrived by 8 ms


def test_long_run_with_a_cylinder_moving_back_and_forth_stays_bounded():
    """A small driven domain, a rigid cylinder oscillating at the robot's top speed: no NaN, and
    the field energy stays at the level of the driven steady state (the PML absorbs it)."""
    g = Grid.for_domain(3.0, WORLD.frequency, WORLD.medium.sound_speed, points_per_wavelength=12)
    src = GaussianSource((-1.8, 0.0), 0.18, 1.0, WORLD.frequency)
    cyl = scatter.Cylinders([[0.6, 0.1]], [0.4], "rigid")
    sim = Simulation(g, WORLD.medium, src, cyl)
    spa = g.steps(1e-3)
    levels = []
    for k in range(10_000 // spa):
        u = np.array([[250.0 if (k // 2) % 2 == 0 else -250.0, 0.0]])  # 0.25 m per action, back and forth
        sim.run(spa, velocities=u)
        levels.append(float(np.mean(np.square(sim.p, dtype=np.float64))))
    assert np.isfinite(levels).all()
    settled = np.array(levels[len(levels) // 4 :])
    assert settled.max() < 3.0 * settled.mean()


@pytest.mark.slow
def test_hundred_thousand_steps_with_a_moving_cylinder():
    g = Grid.for_domain(3.0, WORLD.frequency, WORLD.medium.sound_speed, points_per_wavelength=12)
    src = GaussianSource((-1.8, 0.0), 0.18, 1.0, WORLD.frequency)
    sim = Simulation(g, WORLD.medium, src, layout([[0.6, 0.1]], [0.4]))
    spa = g.steps(1e-3)
    levels = []
    for k in range(100_000 // spa + 1):
        u = np.array([[250.0 if (k // 2) % 2 == 0 else -250.0, 0.0]])
        sim.run(spa, velocities=u)
        levels.append(float(np.mean(np.square(sim.p, dtype=np.float64))))
    assert sim.step_index >= 100_000
    settled = np.array(levels[len(levels) // 10 :])
    assert np.isfinite(settled).all() and settled.max() < 3.0 * settled.mean()


@pytest.mark.parametrize("kind", ["penetrable", "rigid"])
def test_after_moving_the_steady_state_is_that_of_the_final_layout(kind):
    """Move a cylinder 0.5 m in 2 ms during the run, then hold it: the steady state must be the
    static layout's (the state follows the geometry; the path leaves only transients)."""
    g = grid(14.0, 6.0)
    src = source((-3.0, 0.0))
    start, end = np.array([[0.0, 0.5]]), np.array([[0.4, 0.2]])
    inc = incident(14.0, 6.0, (-3.0, 0.0))
    moving = Simulation(g, WORLD.medium, src, layout(start, [0.7], kind), incident=inc)
    moving.run(g.steps(0.01))
    n = g.steps(0.002)
    moving.run(n, velocities=(end - start) / (n * g.dt))
    np.testing.assert_allclose(moving.cylinders.centers, end, atol=1e-12)
    static = Simulation(g, WORLD.medium, src, layout(end, [0.7], kind), incident=inc)
    static.run(moving.step_index)
    period = g.steps_per_period
    amplitudes = []
    for sim in (moving, static):
        sim.run(g.steps(0.02) + period - (sim.step_index + g.steps(0.02)) % period)  # settle, align
        sim.start_dft()
        sim.run(4 * period)
        amplitudes.append(sim.dft_amplitude() - inc.amplitude)
    a, b = amplitudes
    assert np.linalg.norm(a - b) < 1e-4 * np.linalg.norm(b)


def test_sensor_image_is_the_pixel_average_of_the_field():
    sim = simulation(layout([[0.0, 0.0]], [1.0]))
    sim.run(grid().steps(0.012))
    p = sim.pressure().astype(np.float64)
    image = sim.sensor_image((64, 64))
    assert image.shape == (64, 64)
    assert image.mean() == pytest.approx(p.mean(), rel=1e-5, abs=1e-7)  # a box filter preserves the mean
    coarse = sim.sensor_image((28, 14))  # 392 = 28 * 14: the pixels are whole blocks of cells
    np.testing.assert_allclose(coarse, p.reshape(28, 14, 14, 28).mean(axis=(1, 3)), rtol=1e-5, atol=1e-6)
    assert sim.sensor_image((16, 16), field="scattered").shape == (16, 16)
    with pytest.raises(ValueError, match="valid fields"):
        sim.sensor_image(field="velocity")
