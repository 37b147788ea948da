"""Broadband solves (:mod:`scatter.spectrum`) and the FDTD's pulse: agreement with single-frequency
solves, gradients by finite differences, the pulse's closed-form spectrum, Fourier synthesis
against exact signals and against the FDTD, a sonic crystal's Bragg gap, and bad input."""

import numpy as np
import pytest

import scatter
from control.scenarios import WORLD
from scatter.fdtd import GaussianPulse, Grid, Simulation
from scatter.spectrum import check_frequencies, fourier_synthesis, sweep, sweep_orders, tscs_spectrum
from scatter.truncation import default_orders

MEDIUM = WORLD.medium


def _layout():
    return scatter.Cylinders(
        [[0.0, 0.0], [1.1, 0.4], [-0.5, 1.3]],
        [0.3, 0.25, 0.2],
        kind=["rigid", "penetrable", "soft"],
        sound_speed=2000.0,
        density=1500.0,
    )


def _tscs(solution):
    return solution.tscs()


def test_sweep_matches_single_solves_and_workers_agree():
    """Each frequency of a sweep is the single solve at the sweep's truncation, in order, whatever
    the number of worker processes."""
    cyl, src = _layout(), scatter.LineSource(np.array([-3.0, 0.2]))
    f = np.array([400.0, 900.0, 1500.0])
    orders = sweep_orders(cyl, src, f, MEDIUM)
    ref = [scatter.solve(cyl, src, v, MEDIUM, order=orders).tscs() for v in f]
    np.testing.assert_allclose(sweep(cyl, src, f, MEDIUM, _tscs), ref, rtol=1e-13)
    np.testing.assert_allclose(sweep(cyl, src, f, MEDIUM, _tscs, n_jobs=2), ref, rtol=1e-13)
    sols = sweep(cyl, src, f, MEDIUM)
    assert [s.frequency for s in sols] == list(f) and all((s.orders == orders).all() for s in sols)


def test_sweep_orders_cover_every_frequency():
    cyl, src = _layout(), scatter.PlaneWave(0.3)
    f = np.linspace(100.0, 3000.0, 7)
    orders = sweep_orders(cyl, src, f, MEDIUM)
    for v in f:
        assert (orders >= default_orders(cyl, src, MEDIUM.wavenumber(v), medium=MEDIUM)).all()
    assert (sweep_orders(cyl, src, f, MEDIUM, order=5) == 5).all()


def test_band_gradient_against_finite_differences():
    """The band mean of the TSCS and its gradient, by central differences of the band mean (step
    1e-6 m: truncation error ~1e-12 relative, rounding ~1e-10)."""
    cyl, src = _layout(), scatter.PlaneWave(0.0)
    f = np.array([500.0, 800.0, 1200.0])
    w = np.array([0.2, 0.5, 0.3])
    spec = tscs_spectrum(cyl, src, f, MEDIUM, order=8, gradient=True)
    value, dc, dr = spec.band_mean(w)
    assert value == pytest.approx(w @ spec.tscs, rel=1e-14)
    h = 1e-6

    def band(c, r):
        moved = scatter.Cylinders(c, r, kind=cyl.kind, sound_speed=2000.0, density=1500.0)
        return w @ tscs_spectrum(moved, src, f, MEDIUM, order=8).tscs

    for j in range(3):
        for d in range(2):
            e = np.zeros((3, 2))
            e[j, d] = h
            fd = (band(cyl.centers + e, cyl.radii) - band(cyl.centers - e, cyl.radii)) / (2 * h)
            assert dc[j, d] == pytest.approx(fd, rel=1e-6, abs=1e-9)
        e = np.zeros(3)
        e[j] = h
        fd = (band(cyl.centers, cyl.radii + e) - band(cyl.centers, cyl.radii - e)) / (2 * h)
        assert dr[j] == pytest.approx(fd, rel=1e-6, abs=1e-9)


def test_pulse_spectrum_against_quadrature():
    """The closed-form spectrum of the pulse against the trapezoid rule of ``int q(t) e^{iWt} dt``
    on 20,000 samples of ``q = Q'`` (exact for a smooth, decayed signal to rounding)."""
    pulse = GaussianPulse((0.0, 0.0), 0.1, 1.0, 1000.0, cycles=1.5)
    tau, w = pulse.duration, pulse.omega
    t = np.linspace(0.0, 2 * pulse.delay, 20001)
    s = t - pulse.delay
    q = np.exp(-0.5 * (s / tau) ** 2) * (np.cos(w * s) - s * np.sin(w * s) / (w * tau**2))
    np.testing.assert_allclose(np.gradient(pulse.time_integral(t), t)[1:-1], q[1:-1], atol=1e-3 * q.max())
    big = 2 * np.pi * np.array([0.0, 800.0, 1000.0, 1150.0, 1700.0])
    numeric = np.trapezoid(q[None, :] * np.exp(1j * np.outer(big, t)), t, axis=1)
    np.testing.assert_allclose(pulse.spectrum(big), numeric, rtol=1e-9, atol=1e-8 * abs(numeric).max())
    assert pulse.spectrum([0.0])[0] == 0.0  # no net source: no static pressure left behind
    lo, hi = pulse.band(4.0)  # where |q^| falls to exp(-8) of its peak, on either side
    peak = np.abs(pulse.spectrum(2 * np.pi * np.linspace(lo, hi, 4001))).max()
    edges = np.abs(pulse.spectrum(2 * np.pi * np.array([lo, hi]))) / peak
    np.testing.assert_allclose(edges, np.exp(-8.0), rtol=0.01)


def test_fourier_synthesis_of_a_delay_is_the_delayed_pulse():
    """A response ``P_W = e^{i W d}`` (a pure delay d) synthesizes ``q(t - d)`` exactly (up to the
    spectrum's truncation at exp(-18) and the trapezoid rule on a periodic, decayed signal)."""
    pulse = GaussianPulse((0.0, 0.0), 0.1, 1.0, 1000.0)
    lo, hi = pulse.band(6.0)
    f = np.arange(0.0, hi + 2.0, 2.0)[1:]
    d = 3e-3
    t = np.linspace(0.0, 0.025, 500)
    p = fourier_synthesis(f, np.exp(1j * 2 * np.pi * f * d), pulse.spectrum(2 * np.pi * f), t)
    s = t - d - pulse.delay
    tau, w = pulse.duration, pulse.omega
    q = np.exp(-0.5 * (s / tau) ** 2) * (np.cos(w * s) - s * np.sin(w * s) / (w * tau**2))
    np.testing.assert_allclose(p, q, atol=1e-6)


def test_pulse_fdtd_agrees_with_fourier_synthesis():
    """The FDTD's pressure at a probe under a broadband pulse, among a rigid and a penetrable
    cylinder, against the Fourier synthesis of 383 T-matrix solutions: measured 1.4e-3 relative L2
    at 20 points per wavelength (2.5e-3 at 28, 8.7e-4 at 40: the cylinders' staircase, not the
    dispersion, dominates); a wrong sign, factor or delay would be of order 1."""
    from studies.broadband import fdtd_probe, pulse_problem, synthesized_probe

    cyl, pulse, probe = pulse_problem(3.0)
    grid = Grid.for_domain(3.0, 1000.0, MEDIUM.sound_speed, points_per_wavelength=20.0, c_max=2000.0)
    t, fd, cell = fdtd_probe(grid, cyl, pulse, probe, 0.02)
    syn, _ = synthesized_probe(cyl, pulse, cell, t, df=5.0)
    assert np.linalg.norm(fd - syn) / np.linalg.norm(syn) < 1e-2
    assert abs(syn).max() > 0.01  # the pulse reached the probe


def test_sonic_crystal_bragg_gap():
    """A 4 x 8 square lattice of rigid cylinders (a = 0.75 m, r = 0.25 m) transmits less than a tenth
    of the incident intensity at the Bragg frequency c0 / 2a of its Gamma-X planes, and most of it
    well below (at 0.3 c0 / 2a the wavelength is 6.7 lattice constants: an effective medium)."""
    from studies.broadband import crystal, probes

    cyl = crystal(4, 8, 0.75, 0.25)
    pts = probes(4, 8, 0.75)
    fb = MEDIUM.sound_speed / (2 * 0.75)
    sols = sweep(cyl, scatter.PlaneWave(0.0), [0.3 * fb, fb], MEDIUM, order_tol=1e-6)
    low, gap = (float(np.mean(np.abs(s.total(pts)) ** 2)) for s in sols)
    assert gap < 0.1 < 0.5 < low


@pytest.mark.parametrize(
    "bad, match",
    [
        ([], "non-empty"),
        ([[1.0, 2.0]], "1D"),
        ([500.0, 0.0], r"positive.*\[0.0\] at indices \[1\]"),
        ([500.0, np.nan], "finite"),
        ([-1.0], "positive"),
    ],
)
def test_bad_frequencies(bad, match):
    with pytest.raises(ValueError, match=match):
        check_frequencies(bad)
    with pytest.raises(ValueError, match=match):
        sweep(_layout(), scatter.PlaneWave(0.0), bad, MEDIUM, _tscs)


def test_bad_sweep_options():
    cyl, src = _layout(), scatter.PlaneWave(0.0)
    with pytest.raises(ValueError, match="frequency-domain method.*'auto', 'iterative', 'tmatrix'"):
        sweep(cyl, src, [500.0], MEDIUM, method="fdtd")
    with pytest.raises(ValueError, match="n_jobs"):
        sweep(cyl, src, [500.0], MEDIUM, n_jobs=0)
    with pytest.raises(ValueError, match="measure must be a function"):
        sweep(cyl, src, [500.0], MEDIUM, measure=3)
    with pytest.raises(ValueError, match="one per frequency"):
        tscs_spectrum(cyl, src, [500.0, 600.0], MEDIUM).band_mean([1.0])
    with pytest.raises(ValueError, match="increasing"):
        fourier_synthesis([600.0, 500.0], [1.0, 1.0], [1.0, 1.0], [0.0])


def test_pulse_needs_no_dispersion_correction_and_valid_envelope():
    grid = Grid.for_domain(2.0, 1000.0, MEDIUM.sound_speed, points_per_wavelength=10.0)
    pulse = GaussianPulse((0.0, 0.0), 0.1, 1.0, 1000.0)
    with pytest.raises(ValueError, match="dispersion_correction=False"):
        Simulation(grid, MEDIUM, pulse)
    with pytest.raises(ValueError, match="cycles must be positive"):
        GaussianPulse((0.0, 0.0), 0.1, 1.0, 1000.0, cycles=0.0)
    with pytest.raises(ValueError, match="no ramp"):
        pulse.ramp(0.0)
    with pytest.raises(ValueError, match="no single frequency-domain twin"):
        GaussianPulse.from_line_source(scatter.LineSource([0.0, 0.0]), 0.1, 4.0, 1000.0)
    with pytest.raises(ValueError, match=r"\(F,\) or \(F, P\)"):
        fourier_synthesis([500.0, 600.0], np.ones((2, 1, 1)), [1.0, 1.0], [0.0])
