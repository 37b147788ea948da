"""The shared world of docs/scenarios.md."""

import numpy as np
import pytest
from scipy import integrate, special

from control.scenarios import CONFIGURATIONS, STREAMS, WORLD, get_configuration, stream_rng


def test_incident_amplitude_at_the_origin_is_one():
    p = WORLD.line_source().field(np.zeros((1, 2)), WORLD.wavenumber)
    assert abs(abs(p[0]) - 1.0) < 1e-14


def test_world_numbers():
    assert WORLD.wavenumber == pytest.approx(4.104, abs=1e-3)
    assert WORLD.wavelength == pytest.approx(1.531)


def test_gaussian_fourier_factor():
    """The unit-mass Gaussian's 2D Fourier transform at k0 is exp(-(k0 sigma)^2 / 2)."""
    s, k = WORLD.source_width, WORLD.wavenumber
    g = lambda r: np.exp(-(r**2) / (2 * s**2)) / (2 * np.pi * s**2)  # noqa: E731
    val, _ = integrate.quad(lambda r: g(r) * special.j0(k * r) * 2 * np.pi * r, 0, 10 * s)
    assert val == pytest.approx(WORLD.gaussian_factor, rel=1e-10)


@pytest.mark.parametrize("name", sorted(CONFIGURATIONS))
def test_seeded_initial_layouts_are_feasible_and_reproducible(name):
    cfg = get_configuration(name)
    for stream in STREAMS:
        for seed in range(12):
            d = cfg.initial_state(seed, stream)
            assert cfg.is_feasible(d)
            np.testing.assert_array_equal(d, cfg.initial_state(seed, stream))
            cfg.cylinders(d)  # no overlap
    np.testing.assert_array_equal(cfg.initial_state(3), cfg.initial_state(3, "test"))  # evaluations: the test stream


TRAINING_LAYOUTS = 10_000


@pytest.fixture(scope="module")
def training_layouts():
    """The first 10,000 layouts of the training stream (dataset seed 0, episodes 0..9999) and the
    first of families 1 and 2 (the other training seeds), per configuration."""
    out = {}
    for name, cfg in CONFIGURATIONS.items():
        first = [cfg.initial_state(e, "train", seed=0) for e in range(TRAINING_LAYOUTS)]
        others = [cfg.initial_state(e, "train", seed=s) for s in (1, 2) for e in range(100)]
        out[name] = np.array(first + others)
    return out


@pytest.mark.parametrize("name", sorted(CONFIGURATIONS))
def test_test_layouts_are_held_out_from_the_training_stream(name, training_layouts):
    """No test or validation layout equals, or lies within 1e-9 m of, any of the first 10,000
    training layouts (identical cylinders relabelled counting as the same layout)."""
    cfg = get_configuration(name)
    train = training_layouts[name]
    test = np.array([cfg.initial_state(i, "test") for i in range(100)])
    validation = np.array([cfg.initial_state(i, "validation") for i in range(100)])
    assert cfg.closest_distance(test, train).min() > 1e-9
    assert cfg.closest_distance(validation, train).min() > 1e-9
    assert cfg.closest_distance(test, validation).min() > 1e-9
    # the check itself: a training layout, or the same layout with its cylinders relabelled, is found
    assert cfg.closest_distance(train[[17]], train)[0] == 0.0
    if cfg.actuates != "radii" and cfg.n_actuated > 1:
        swapped = cfg.relabelings(train[[17]])[-1]
        assert not np.array_equal(swapped, train[17]) and cfg.closest_distance(swapped[None], train)[0] == 0.0


def test_evaluation_action_streams_differ_from_every_dataset_episode():
    """A random policy of an evaluation (test stream) never replays the actions of a dataset
    episode (training stream): the first actions of runs 0..99 against those of the first 10,000
    episodes of the dataset seeds 0-2."""
    from gymnasium import spaces

    from control import RandomPolicy

    space = spaces.Box(-250.0, 250.0, shape=(4,))
    test = RandomPolicy(space, seed=0, stream="test")
    first = []
    for run in range(100):
        test.reset(run)
        first.append(test.act())
    train = []
    for s in range(3):
        policy = RandomPolicy(space, seed=s, stream="train")
        for e in range(TRAINING_LAYOUTS if s == 0 else 200):
            policy.reset(e)
            train.append(policy.act())
    from scipy.spatial import cKDTree

    assert cKDTree(np.array(train)).query(np.array(first), p=np.inf)[0].min() > 1e-9
    # planners (MPC candidates) draw from their own purpose, apart from the policies
    a = stream_rng("planner", "test", 0, 5).uniform(size=8)
    b = stream_rng("policy", "test", 0, 5).uniform(size=8)
    assert not np.allclose(a, b)


def test_unknown_streams_and_purposes_are_refused():
    cfg = get_configuration("P2")
    with pytest.raises(ValueError, match=r"valid streams are \['train', 'validation', 'test'\]"):
        cfg.initial_state(0, "holdout")
    with pytest.raises(ValueError, match="valid purposes are"):
        stream_rng("noise", "test", 0)
    with pytest.raises(ValueError, match="non-negative"):
        stream_rng("layout", "test", -1)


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


def test_the_fdtd_defaults_are_the_worlds():
    """The FDTD core depends on no scenario; its domain defaults are the world's, written twice and
    checked here."""
    from control.scenarios import WORLD
    from scatter.fdtd.steady import DOMAIN_HALF_WIDTH, SOURCE_WIDTH

    assert DOMAIN_HALF_WIDTH == WORLD.half_width and SOURCE_WIDTH == WORLD.source_width
