"""Task families (control.families), the family environments and the registered gymnasium ids."""

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import scatter
from control.env import WaveEnv
from control.families import FAMILIES, TaskFamily, TaskSpec, fixed_task, get_family
from control.scenarios import CONFIGURATIONS, STREAMS, WORLD, get_configuration
from control.tasks import get_task

COARSE = dict(points_per_wavelength=8, image_size=16, incident_cache=False)


# -- the task sets ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_task_sets_are_fixed_and_held_out(name):
    """Each stream holds its count of tasks, the same every call; a validation task lies at least the
    separation from every training task, a test task from every training and validation task."""
    fam = FAMILIES[name]
    sets = {s: fam.tasks(s) for s in STREAMS}
    assert [len(sets[s]) for s in STREAMS] == list(fam.counts)
    for s in STREAMS:
        for t in sets[s]:
            fam.check_held_out(t, s)  # in the family's bounds and away from what it is held out from
    pairs = [("validation", "train"), ("test", "train"), ("test", "validation")]
    for a, b in pairs:
        d = min(x.distance(y) for x in sets[a] for y in sets[b])
        assert d >= fam.separation
    assert len({t for s in STREAMS for t in sets[s]}) == sum(fam.counts)


def test_task_distance_and_vector():
    a = TaskSpec("focus", (-11.0, 1.0), (1.0, 8.5, 0.0, 7.5))
    b = TaskSpec("focus", (-11.0, 4.0), (5.0, 12.5, 0.0, 7.5))
    assert a.distance(b) == pytest.approx(5.0)  # sqrt(3^2 + 4^2)
    assert a.vector().tolist() == [-11.0, 1.0, 1.0, 8.5, 0.0, 7.5]
    assert fixed_task("focus").vector().tolist() == [-10.0, 0.0, 0.0, 15.0, 0.0, 15.0]
    assert fixed_task("suppress").vector().tolist() == [-10.0, 0.0, -15.0, 15.0, -15.0, 15.0]


def test_task_world_keeps_the_unit_incident_amplitude_at_the_origin():
    """A task's world moves the source and re-normalizes it: ``|P_inc(0, 0)| = 1`` (docs/scenarios.md)."""
    spec = FAMILIES["focus"].tasks("test")[0]
    world = spec.world()
    assert world.source_position == spec.source and world.focus_region == scatter.Rectangle(*spec.region)
    p0 = world.line_source().field(np.zeros((1, 2)), world.wavenumber)
    assert abs(p0[0]) == pytest.approx(1.0, rel=1e-12)
    assert fixed_task("focus").world() == WORLD


def test_the_near_suppression_family_serves_the_smaller_layouts_only():
    """suppress_near's sources lie 2-3.5 m outside [-5, 5]^2: P2s (centres in [-5, 5]^2, r = 1, the
    world's 1 m clearance) keeps exactly the clearance at the frame's inner edge, P2's [-8, 8]^2 could
    put a cylinder on them."""
    fam, p2s, p2 = FAMILIES["suppress_near"], get_configuration("P2s"), get_configuration("P2")
    assert fam.serves(p2s) and not fam.serves(p2)
    assert min(p2s.source_reach(b) for b in fam.source_boxes) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="P2's cylinders"):
        fam.check_configuration(p2)


def test_source_reach_closed_form():
    """P2's centres fill [-8, 8]^2 with r = 1 and the clearance is 1 m: a point source at x = -10 on the
    axis is exactly at the limit (margin 0), at x = -12 two metres clear; R's nearest ring cylinder
    (centre (-1, 0), r <= 1) leaves a source at (-10, 0) 7 m clear."""
    p2, ring = get_configuration("P2"), get_configuration("R")
    assert p2.source_reach((-10, -10, 0, 0)) == pytest.approx(0.0, abs=1e-12)
    assert p2.source_reach((-12, -12, 0, 0)) == pytest.approx(2.0)
    assert p2.source_reach((-12, -12, 11, 11)) == pytest.approx(np.hypot(4, 3) - 2.0)
    assert ring.source_reach((-10, -10, 0, 0)) == pytest.approx(7.0)
    for fam in (FAMILIES["suppress"], FAMILIES["focus"]):  # the presets' families serve the presets' layouts
        for name in ("P1", "P2", "P4", "F2"):
            fam.check_configuration(get_configuration(name))
    assert FAMILIES["focus"].serves(ring) and not FAMILIES["suppress"].serves(ring)  # the ring reaches x = 12


def test_mirrored_task_has_the_mirrored_optimum_value():
    """Mirror symmetry about y = 0 through the task plumbing: the source, the focus region and the
    layout reflected together leave the T-matrix focus energy unchanged (to solver round-off)."""
    cfg = get_configuration("P2")
    spec = TaskSpec("focus", (-11.5, 2.0), (3.0, 10.5, 1.0, 8.5))
    mirror = TaskSpec("focus", (-11.5, -2.0), (3.0, 10.5, -8.5, -1.0))
    d = np.array([-2.0, 1.5, 3.0, -1.0])
    dm = d * np.array([1, -1, 1, -1])
    values = []
    for s, state in ((spec, d), (mirror, dm)):
        c = s.configuration(cfg)
        w = c.world
        sol = scatter.solve(c.cylinders(state), w.line_source(), w.frequency, w.medium)
        values.append(scatter.region_energy(sol, get_task("focus").region(w)))
    assert values[0] == pytest.approx(values[1], rel=1e-10)
    assert values[0] > 0


# -- bad input ---------------------------------------------------------------------------------------
def test_task_outside_the_family_is_refused():
    fam = FAMILIES["focus"]
    with pytest.raises(ValueError, match="outside family focus's source boxes"):
        fam.check(TaskSpec("focus", (-14.5, 0.0), (1.0, 8.5, 0.0, 7.5)))
    with pytest.raises(ValueError, match="is not in family focus"):
        fam.check(TaskSpec("focus", (-11.0, 0.0), (0.0, 15.0, 0.0, 15.0)))  # the paper's quadrant
    with pytest.raises(ValueError, match="holds focus tasks"):
        fam.check(TaskSpec("suppress", (-11.0, 0.0)))
    with pytest.raises(ValueError, match="valid families are"):
        get_family("amplify")


def test_test_task_overlapping_a_training_task_is_refused():
    fam = FAMILIES["suppress"]
    near = fam.tasks("train")[5]
    spec = TaskSpec("suppress", (near.source[0], near.source[1] + 0.3))
    with pytest.raises(ValueError, match="overlaps train task 5"):
        fam.check_held_out(spec, "test")
    fam.check_held_out(spec, "train")  # a training task is held out from nothing


def test_source_within_a_cylinders_reach_is_refused():
    with pytest.raises(ValueError, match="within reach of configuration P2"):
        TaskSpec("suppress", (-9.0, 0.0)).configuration(get_configuration("P2"))
    bad = TaskFamily("near", "suppress", (-10.0, -8.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="within reach of configuration P4"):
        bad.check_configuration(get_configuration("P4"))
    with pytest.raises(ValueError, match="within reach"):
        WaveEnv("P4", "suppress", family=bad, **COARSE)
    with pytest.raises(ValueError, match="inside Omega"):
        TaskFamily("edge", "suppress", (-14.0, -10.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="outside Omega"):
        TaskFamily("big", "focus", (-13.0, -10.0, -1.0, 1.0), region_size=8.0, region_centers=(4.0, 12.0, 0.0, 0.0))


# -- the family environment --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def family_env():
    return WaveEnv("P2", "focus", family="focus", episode_actions=2, **COARSE)


def test_family_env_observes_its_task(family_env):
    fam = FAMILIES["focus"]
    obs, info = family_env.reset(seed=0, options={"task": 2, "task_stream": "validation"})
    spec = fam.tasks("validation")[2]
    assert info["task"] == spec and np.array_equal(obs["task"], spec.vector())
    assert family_env.world.source_position == spec.source
    assert family_env.world.focus_region == scatter.Rectangle(*spec.region)
    assert obs in family_env.observation_space
    # the layouts are the configuration's: a task moves the source, not the starts
    assert np.array_equal(obs["state"], get_configuration("P2").initial_state(0, "test"))


def test_family_env_passes_gymnasium_checker(family_env):
    check_env(family_env, skip_render_check=True)


def test_family_env_refuses_bad_tasks(family_env):
    train = FAMILIES["focus"].tasks("train")[0]
    with pytest.raises(ValueError, match="overlaps train task 0"):
        family_env.reset(seed=0, options={"task": train, "task_stream": "test"})
    with pytest.raises(ValueError, match="has 8 test tasks"):
        family_env.reset(seed=0, options={"task": 8})
    with pytest.raises(ValueError, match="must be a TaskSpec"):
        family_env.reset(seed=0, options={"task": "first"})
    with pytest.raises(ValueError, match="holds focus tasks"):
        WaveEnv("P2", "suppress", family="focus", **COARSE)


def test_fixed_env_has_no_task_in_its_observation():
    env = WaveEnv("P1", "suppress", episode_actions=2, **COARSE)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"image", "state"} and info["task"] == fixed_task("suppress")
    with pytest.raises(ValueError, match="needs a family environment"):
        env.reset(seed=0, options={"task": 0})


# -- the registry ------------------------------------------------------------------------------------
def test_registered_ids_build_and_pass_the_checker():
    from control import registration

    for config in CONFIGURATIONS:
        for task in ("suppress", "focus"):
            assert registration.env_id(config, task) in registration.ENV_IDS
        for name, fam in FAMILIES.items():
            served = fam.serves(get_configuration(config))
            assert (registration.env_id(config, name, family=True) in registration.ENV_IDS) == served
    assert "wavecontrol/R-suppress-family-v0" not in registration.ENV_IDS
    near = [i for i in registration.ENV_IDS if "suppress_near" in i]
    assert near == ["wavecontrol/P2s-suppress_near-family-v0"]  # P2's [-8, 8]^2 reaches its sources
    env = gymnasium.make("wavecontrol/P1-suppress-family-v0", episode_actions=2, **COARSE)
    assert env.spec.max_episode_steps == WORLD.episode_actions
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0, options={"task": 1})
    assert np.array_equal(obs["task"], FAMILIES["suppress"].tasks("test")[1].vector())


def test_unknown_env_id_lists_the_registered_ones():
    from control import registration

    with pytest.raises(ValueError, match=r"registered wavecontrol environments are \[.*'wavecontrol/P2-suppress-v0'"):
        registration.make("wavecontrol/P9-suppress-v0")


def test_vector_env_steps_its_copies_together():
    """Two copies stepped as one (gymnasium's sync vector form): each starts from its own test layout
    and matches a single environment run from the same layout."""
    from control import registration

    envs = registration.make_vec("wavecontrol/P1-focus-v0", 2, vectorization_mode="sync", episode_actions=2, **COARSE)
    obs, _ = envs.reset(seed=[0, 1])
    cfg = get_configuration("P1")
    assert np.array_equal(obs["state"], np.stack([cfg.initial_state(0), cfg.initial_state(1)]))
    action = np.array([[50.0, 0.0], [0.0, -50.0]])
    _, rewards, _, _, _ = envs.step(action)
    single = WaveEnv("P1", "focus", episode_actions=2, **COARSE)
    single.reset(seed=1)
    assert rewards[1] == pytest.approx(single.step(action[1])[1], rel=1e-6)


def test_one_string_makes_an_env_in_a_fresh_process():
    """``gymnasium.make("control.registration:<id>")`` needs no import first."""
    code = (
        "import gymnasium\n"
        "env = gymnasium.make('control.registration:wavecontrol/P1-suppress-v0', points_per_wavelength=8, "
        "image_size=16, incident_cache=False)\n"
        "print(type(env.unwrapped).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "WaveEnv"


def test_family_env_measures_the_tasks_region_and_the_mirror_task_alike():
    """The FDTD's E_focus of a family env integrates over the task's region: a task and its mirror image
    about y = 0 (source, region and layout reflected; the grid is symmetric, y = 0 a cell face) give the
    same E_focus and E_sc to float32 round-off, and E_focus stays below E_sc (a sub-region of Omega)."""
    spec = TaskSpec("focus", (-11.5, 2.0), (3.0, 10.5, 1.0, 8.5))
    mirror = TaskSpec("focus", (-11.5, -2.0), (3.0, 10.5, -8.5, -1.0))
    env = WaveEnv(
        "P2",
        "focus",
        family=TaskFamily("pair", "focus", (-12.0, -11.0, -3.0, 3.0), 7.5, (6.0, 8.0, -6.0, 6.0)),
        episode_actions=30,
        **COARSE,
    )
    d = np.array([-2.0, 1.5, 3.0, -1.0])
    signals = []
    for s, state in ((spec, d), (mirror, d * np.array([1, -1, 1, -1]))):
        env.reset(options={"state": state, "task": s, "task_stream": "train"})
        e = [env.step(np.zeros(4))[4] for _ in range(15)]
        signals.append((np.concatenate([i["E_focus"] for i in e]), np.concatenate([i["E_sc"] for i in e])))
    (fa, sa), (fb, sb) = signals
    assert fa[-1] > 0 and (fa <= sa + 1e-12).all()
    np.testing.assert_allclose(fa, fb, rtol=2e-4, atol=1e-6 * fa.max())
    np.testing.assert_allclose(sa, sb, rtol=2e-4, atol=1e-6 * sa.max())
