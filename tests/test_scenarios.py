"""The shared world of SCENARIOS.md."""

import numpy as np
import pytest
from scipy import integrate, special

from scatter.scenarios import CONFIGURATIONS, WORLD, get_configuration


def test_incident_amplitude_at_the_origin_is_one():
    p = WORLD.line_source().field(np.zeros((1, 2)), WORLD.wavenumber)
    assert abs(abs(p[0]) - 1.0) < 1e-14


def test_world_numbers():
    assert WORLD.wavenumber == pytest.approx(4.104, abs=1e-3)
    assert WORLD.wavelength == pytest.approx(1.531)


def test_gaussian_fourier_factor():
    """The unit-mass Gaussian's 2D Fourier transform at k0 is exp(-(k0 sigma)^2 / 2)."""
    s, k = WORLD.source_width, WORLD.wavenumber
    g = lambda r: np.exp(-r**2 / (2 * s**2)) / (2 * np.pi * s**2)  # noqa: E731
    val, _ = integrate.quad(lambda r: g(r) * special.j0(k * r) * 2 * np.pi * r, 0, 10 * s)
    assert val == pytest.approx(WORLD.gaussian_factor, rel=1e-10)


@pytest.mark.parametrize("name", sorted(CONFIGURATIONS))
def test_seeded_initial_layouts_are_feasible_and_reproducible(name):
    cfg = get_configuration(name)
    for seed in range(12):
        d = cfg.initial_state(seed)
        assert cfg.is_feasible(d)
        np.testing.assert_array_equal(d, cfg.initial_state(seed))
        cfg.cylinders(d)  # no overlap


def test_ring_geometry():
    cfg = get_configuration("R")
    lo, hi = cfg.state_bounds()
    for radii in (lo, hi):
        cyl = cfg.cylinders(radii)
        assert len(cyl) == 19
        assert cfg.is_feasible(radii)


def test_violations_are_reported():
    cfg = get_configuration("P2")
    bad = np.array([0.0, 0.0, 2.05, 0.0])
    assert any("gap" in v for v in cfg.violations(bad))
    out = cfg.violations(np.array([-8.8, 0.0, 5.0, 5.0]))
    assert any("from the source" in v for v in out) and any("outside [-8, 8]" in v for v in out)
    with pytest.raises(ValueError, match="valid configurations are"):
        get_configuration("P3")
