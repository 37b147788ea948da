"""control: tasks, robot geometry, the feasibility projection, the environment and GBO."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import control
from control.robot import Robot
from control.scenarios import CONFIGURATIONS, WORLD

COARSE = dict(points_per_wavelength=8, incident_cache=False)


@pytest.fixture(scope="module")
def env():
    return control.make_env("P2", "suppress", episode_actions=3, **COARSE)


# -- tasks ----------------------------------------------------------------------------------------
def test_task_registry_lists_valid_names():
    with pytest.raises(ValueError, match=r"valid tasks are \['focus', 'suppress'\]"):
        control.get_task("amplify")
    assert control.get_task("focus").region(WORLD) == WORLD.focus_region


def test_metric_is_the_steady_window_mean():
    t = np.linspace(0, 0.2, 2001)
    signal = np.where(t >= 0.1, 3.0 + np.sin(2 * np.pi * 1000 * t), 100.0)
    assert control.get_task("suppress").metric(t, signal, WORLD.steady_window) == pytest.approx(3.0, abs=1e-3)
    with pytest.raises(ValueError, match="steady window"):
        control.get_task("suppress").metric(t[:10], signal[:10], WORLD.steady_window)


def test_mpc_cost_signs():
    pred, actions = np.ones((2, 5)), np.zeros((2, 3, 4))
    sup, foc = control.get_task("suppress"), control.get_task("focus")
    assert sup.mpc_cost(2 * pred, actions, 1.0, 0.1, 1e-3)[0] > sup.mpc_cost(pred, actions, 1.0, 0.1, 1e-3)[0]
    assert foc.mpc_cost(2 * pred, actions, 1.0, 0.1, 1e-3)[0] < foc.mpc_cost(pred, actions, 1.0, 0.1, 1e-3)[0]


# -- robot ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(CONFIGURATIONS))
def test_constraint_jacobian_matches_finite_differences(name):
    robot = Robot(name)
    d = robot.config.initial_state(4)
    g, jac = robot.constraints(d)
    h = 1e-6
    fd = np.stack(
        [(robot.constraints(d + h * e)[0] - robot.constraints(d - h * e)[0]) / (2 * h) for e in np.eye(robot.size)],
        axis=1,
    )
    assert np.allclose(jac, fd, atol=1e-7)
    assert (g >= 0).all() and robot.is_feasible(d)


def test_layout_is_affine_in_the_state():
    robot = Robot("F2")
    d = robot.config.initial_state(2)
    c, r = robot.centers_radii(d)
    cyl = robot.cylinders(d)
    assert np.allclose(c, cyl.centers) and np.allclose(r, cyl.radii)
    v, rate = robot.rates(np.arange(6.0))
    assert np.allclose(v, [[0, 1], [2, 3]]) and np.allclose(rate, [4, 5])


# -- feasibility ----------------------------------------------------------------------------------
@settings(max_examples=30, deadline=None)
@given(
    name=st.sampled_from(["P2", "P4", "F2", "R"]),
    seed=st.integers(0, 50),
    direction=st.lists(st.floats(-1, 1), min_size=18, max_size=18),
    gain=st.floats(0.5, 20.0),
)
def test_projection_keeps_the_whole_path_feasible(name, seed, direction, gain):
    """Commanded actions far outside the box, towards neighbours and the source: the executed
    action keeps every point of the straight path feasible and moves at most max_step."""
    proj = control.ActionProjector(name)
    robot = proj.robot
    d = robot.config.initial_state(seed)
    a = gain * robot.max_rate * np.array(direction[: robot.size])
    out, projected = proj.project(d, a)
    assert np.all(np.abs(out) <= robot.max_rate * (1 + 1e-12))
    for s in np.linspace(0, 1, 11):
        assert robot.is_feasible(d + s * out * robot.interval)
    assert projected == (not np.allclose(out, a))
    again, projected_again = proj.project(d, out)  # the projection is idempotent
    assert not projected_again and np.allclose(again, out)


def test_projection_is_the_closest_point_when_only_the_box_binds():
    proj = control.ActionProjector("P1")
    d = np.array([0.0, 5.0])
    out, projected = proj.project(d, np.array([1000.0, -30.0]))
    assert projected and out == pytest.approx([proj.robot.max_rate, -30.0], rel=1e-6)


def test_projection_stops_at_a_neighbour():
    """Two cylinders 0.5 m apart driven into each other end exactly at the minimum gap."""
    proj = control.ActionProjector("P2")
    d = np.array([0.0, 0.0, 2.5, 0.0])  # gap 0.5 m
    out, projected = proj.project(d, np.array([250.0, 0.0, -250.0, 0.0]))
    end = d + out * proj.robot.interval
    gap = abs(end[2] - end[0]) - 2.0
    assert projected and gap == pytest.approx(WORLD.min_gap, abs=1e-6)


# -- environment ----------------------------------------------------------------------------------
def test_env_passes_gymnasium_checker(env):
    check_env(env, skip_render_check=True)


def test_env_step_contract(env):
    obs, info = env.reset(seed=3)
    assert np.allclose(obs["state"], env.config.initial_state(3))
    assert obs["image"].shape == (3, 64, 64) and obs["image"].dtype == np.float32
    obs, reward, terminated, truncated, info = env.step(np.zeros(4))
    assert len(info["times"]) == env.steps_per_action
    assert info["times"][-1] == pytest.approx(WORLD.action_interval)
    assert reward == pytest.approx(-np.mean(info["E_sc"]))
    assert not terminated and not truncated and not info["projected"]
    # the last frame is the sensor image of the current field
    assert np.allclose(obs["image"][-1], env.sim.sensor_image((64, 64)))


def test_env_reproducible_with_seeds(env):
    runs = []
    for _ in range(2):
        policy = control.RandomPolicy(env.action_space, seed=7)
        policy.reset(1)
        obs, _ = env.reset(seed=1)
        out = [env.step(policy.act(obs))[4]["E_sc"] for _ in range(2)]
        runs.append(np.concatenate(out))
    assert np.array_equal(runs[0], runs[1])


def test_env_bad_input(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="infeasible"):
        env.reset(options={"state": [0.0, 0.0, 1.0, 0.0]})
    for _ in range(env.episode_actions):
        env.step(np.zeros(4))
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match="valid configurations"):
        control.make_env("P3", "focus", **COARSE)
    with pytest.raises(ValueError, match="valid tasks"):
        control.make_env("P2", "hide", **COARSE)


def test_projected_actions_reported(env):
    env.reset(options={"state": [0.0, 0.0, 2.3, 0.0]})
    *_, info = env.step(np.array([250.0, 0.0, -250.0, 0.0]))
    assert info["projected"] and env.robot.is_feasible(info["state"])


def test_evaluation_runner_returns_tidy_row():
    env = control.make_env("P1", "focus", episode_actions=110, **COARSE)
    ro = control.evaluate(env, control.RandomPolicy(env.action_space), run=2)
    assert {"config", "task", "method", "seed", "metric"} <= set(ro.row)
    assert ro.row["method"] == "random" and ro.row["metric"] > 0
    assert ro.states.shape == (111, 2) and len(ro.series) == 110 * env.steps_per_action
    assert all(env.robot.is_feasible(s) for s in ro.states)


# -- GBO ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("task", ["suppress", "focus"])
def test_gbo_reaches_a_feasible_local_optimum(task):
    res = control.optimize_layout("P2", task, seed=1)
    robot = Robot("P2")
    t = control.get_task(task)
    assert robot.is_feasible(res.state)
    assert t.objective(res.metric) < t.objective(res.initial_metric)
    # no small feasible perturbation improves it (first-order optimality up to tolerance)
    from control.gbo import LayoutObjective

    obj = LayoutObjective(robot, task)
    rng = np.random.default_rng(0)
    for _ in range(10):
        trial = res.state + 1e-3 * rng.standard_normal(robot.size)
        if robot.is_feasible(trial):
            assert t.objective(obj.value(trial)) > t.objective(res.metric) - 1e-4 * abs(res.metric)


def test_gbo_beats_random_layouts_for_p1_focus():
    res = control.optimize_layouts("P1", "focus", seeds=range(3))
    from control.gbo import LayoutObjective

    obj = LayoutObjective(Robot("P1"), "focus")
    random_best = max(obj.value(Robot("P1").config.initial_state(100 + s)) for s in range(20))
    assert max(r.metric for r in res) > random_best


def test_gbo_rejects_infeasible_start():
    with pytest.raises(ValueError, match="infeasible"):
        control.optimize_layout("P2", "suppress", initial=[0.0, 0.0, 0.5, 0.0])


@pytest.mark.slow
def test_another_world_is_one_constructor_argument():
    """A 750 Hz source in 1480 m/s water: the configuration carries its world, and the environment and
    GBO run in it (its wavelength sets the grid; GBO's objective is that world's T-matrix energy)."""
    import dataclasses

    from control.scenarios import World, get_configuration
    from scatter import Medium

    world = World(medium=Medium(1480.0, 1000.0), frequency=750.0)
    cfg = dataclasses.replace(get_configuration("P1"), world=world)
    env = control.make_env(cfg, "suppress", points_per_wavelength=8, image_size=16, episode_actions=2)
    assert env.world is world and env.grid.dx <= 1480.0 / 750.0 / 8 + 1e-12
    obs, _ = env.reset(options={"state": cfg.initial_state(0, "test")})
    _, _, _, _, info = env.step(np.zeros(cfg.state_size))
    assert np.isfinite(info["E_sc"]).all()
    result = control.optimize_layout(cfg, "suppress", seed=0, max_iter=5)
    default = control.optimize_layout("P1", "suppress", seed=0, max_iter=5)
    assert result.metric <= result.initial_metric + 1e-12
    assert abs(result.initial_metric - default.initial_metric) > 1e-3 * default.initial_metric  # another physics


def test_robot_constraints_are_the_configurations_margins():
    """One owner of the feasibility rule: the robot's constraint values are the configuration's
    margins (gaps of pairs with an actuated cylinder, then the actuated cylinders' source
    clearances), and their sign is the configuration's feasibility test, in every configuration."""
    from control.scenarios import CONFIGURATIONS, FEASIBILITY_TOL, get_configuration

    rng = np.random.default_rng(5)
    for name in CONFIGURATIONS:
        cfg, robot = get_configuration(name), Robot(name)
        for _ in range(50):
            d = rng.uniform(robot.lower, robot.upper)
            g, _ = robot.constraints(d)
            m = cfg.margins(d)
            movers = set(range(len(cfg.static_radii), len(cfg.static_radii) + cfg.n_actuated))
            rows = [k for k, (a, b) in enumerate(m["pairs"]) if a in movers or b in movers]
            assert np.array_equal(g, np.concatenate([m["gap"][rows], m["source"][sorted(movers)]]))
            assert (g.min() >= -FEASIBILITY_TOL) == cfg.is_feasible(d)


def test_travel_hold_policy_walks_travels_and_holds_reproducibly():
    """The data policy reaches feasible layouts at full speed and holds them still for 20-40 actions
    (what the goal search asks the models about), the same actions for the same run, others for
    another run, and never a RandomPolicy's draws."""
    import gymnasium as gym

    robot = Robot("P2")
    policy = control.TravelHoldPolicy("P2", seed=0, stream="train")
    d = robot.config.initial_state(0, "train")

    def episode(run, n=200):
        policy.reset(run)
        state, acts = d.copy(), []
        for _ in range(n):
            a = policy.act({"state": state})
            assert np.all(np.abs(a) <= robot.max_rate + 1e-9)
            acts.append(a)
            state = np.clip(state + a * robot.interval, robot.lower, robot.upper)
        return np.array(acts)

    a0, again, a1 = episode(0), episode(0), episode(1)
    assert np.array_equal(a0, again) and not np.array_equal(a0, a1)
    still = np.all(a0 == 0.0, axis=1)
    longest, count = 0, 0
    for s in still:
        count = count + 1 if s else 0
        longest = max(longest, count)
    assert 20 <= longest <= 40 + 3  # one hold (a stalled trip may add up to 3 still actions)
    assert still.mean() > 0.2  # a good share of the episode holds still (27 % in this one)
    random = control.RandomPolicy(
        gym.spaces.Box(-robot.max_rate, robot.max_rate, (robot.size,)), seed=0, stream="train"
    )
    random.reset(0)
    assert not np.allclose(random.act(), a0[0])


def test_exploration_noise_has_the_asked_spread_and_respects_the_speed_limit():
    """``ExploringPolicy`` around standing still: the actions' std is ``std`` x the speed limit
    (3 % over 4000 draws), none beyond the limit; with std 0 it is the inner policy."""
    import gymnasium

    from control import ExploringPolicy, Robot, StaticPolicy

    rb = Robot("P2")
    space = gymnasium.spaces.Box(-rb.max_rate, rb.max_rate, (rb.size,))
    obs = {"state": np.zeros(rb.size)}
    pol = ExploringPolicy(StaticPolicy(space), rb, std=0.2, seed=0, stream="train")
    acts = np.array([pol.act(obs) for _ in range(1000)])
    assert acts.std() / rb.max_rate == pytest.approx(0.2, rel=0.03) and np.abs(acts).max() <= rb.max_rate
    big = ExploringPolicy(StaticPolicy(space), rb, std=5.0, seed=0, stream="train")
    assert np.abs(np.array([big.act(obs) for _ in range(50)])).max() == pytest.approx(rb.max_rate)
    assert not ExploringPolicy(StaticPolicy(space), rb, std=0.0).act(obs).any()
    with pytest.raises(ValueError, match="exploration std .* got -1"):
        ExploringPolicy(StaticPolicy(space), rb, std=-1)


def test_travel_hold_policy_goes_through_given_goals_then_about_the_last():
    """An active round's data policy: the trips reach the given layouts in order and hold them, the
    later trips end within a few spreads of the last one; an infeasible goal is refused."""
    robot = Robot("P2")
    d = robot.config.initial_state(0, "train")
    goals = [robot.config.initial_state(k, "train", seed=7) for k in (1, 2)]
    policy = control.TravelHoldPolicy("P2", seed=0, stream="train", goals=goals, spread=0.02)
    policy.reset(0)
    state, held = d.copy(), []
    for _ in range(400):
        a = policy.act({"state": state})
        state = np.clip(state + a * robot.interval, robot.lower, robot.upper)
        if np.all(a == 0.0) and not any(np.allclose(state, h) for h in held):
            held.append(state.copy())
    np.testing.assert_allclose(held[0], goals[0], atol=1e-9)
    np.testing.assert_allclose(held[1], goals[1], atol=1e-9)
    width = robot.upper - robot.lower
    assert len(held) >= 3 and all(np.all(np.abs(h - goals[1]) <= 5 * 0.02 * width + 1e-9) for h in held[2:])
    bad = goals[0].copy()
    bad[2:] = bad[:2]  # both cylinders on one spot
    with pytest.raises(ValueError, match=r"goals \[0\] break"):
        control.TravelHoldPolicy("P2", goals=[bad])
    with pytest.raises(ValueError, match="shape"):
        control.TravelHoldPolicy("P2", goals=np.zeros((1, 3)))
    with pytest.raises(ValueError, match="pass goals="):
        control.TravelHoldPolicy("P2", spread=0.1)


def test_travel_hold_policy_without_goals_draws_as_it_always_did():
    """The datasets of the shipped models were drawn by this policy before it took goals: the same
    actions to the bit (SHA-256 of one episode's actions, from the code of commit bf61f40)."""
    import hashlib

    robot = Robot("P2")
    policy = control.TravelHoldPolicy("P2", seed=0, stream="train")
    policy.reset(3)
    state, acts = robot.config.initial_state(3, "train"), []
    for _ in range(200):
        a = policy.act({"state": state})
        acts.append(a)
        state = np.clip(state + a * robot.interval, robot.lower, robot.upper)
    digest = hashlib.sha256(np.asarray(acts, dtype=np.float64).tobytes()).hexdigest()
    assert digest == "008471117b033b0d603051360a02a16459260f10a748396cca14305441962992"
