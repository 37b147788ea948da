"""The MPC's goal search on a model with a known two-valley landscape (the protocol, not the learned models)."""

import numpy as np
import pytest
import torch

import control
from control.robot import Robot

NEAR = np.array([-4.0, 0.0])  # a shallow valley next to the start
FAR = np.array([6.0, 6.0])  # the deep one, 10 m away: beyond any horizon of a few 0.25 m actions


def landscape(d):
    """(..., 2) -> steady E_sc: two quadratic valleys, 1 at NEAR and 0.1 at FAR, capped at 3."""
    near = 1.0 + ((d - NEAR) ** 2).sum(-1)
    far = 0.1 + 0.2 * ((d - FAR) ** 2).sum(-1)
    return np.minimum(np.minimum(near, far), 3.0)


class ValleyModel:
    """Predicts E_sc = E_focus = landscape(d(t)) along each sequence; batched robot states allowed.
    A cold start begins with a transient that ranks the layouts the other way round for
    ``transient`` actions, and before the switch-on (t0 < 0.1 s) the whole prediction is that
    transient: a goal search that scored the transient, or asked too early, would pick the worst."""

    reference_energy = 1.0
    K = 2
    transient = 2  # actions; the tests' goal searches score from action 2 (score_from=2)

    def __init__(self):
        self.cold_calls, self.cold_times = 0, []

    def predict_torch(self, observation, robot_state, actions, t0=0.0, cold=False):
        d0 = torch.as_tensor(np.asarray(robot_state, float))
        d = d0 + torch.cumsum(actions.double(), 1) * 1e-3
        near = 1.0 + ((d - torch.as_tensor(NEAR)) ** 2).sum(-1)
        far = 0.1 + 0.2 * ((d - torch.as_tensor(FAR)) ** 2).sum(-1)
        sig = torch.clamp(torch.minimum(near, far), max=3.0).repeat_interleave(self.K, dim=1)
        return torch.stack([sig, sig], 1)

    def predict(self, observation, robot_state, actions, t0=0.0, cold=False):
        a = np.asarray(actions, float)
        a = a if a.ndim == 3 else a[None]
        d0 = np.asarray(robot_state, float)
        d0 = d0[:, None] if d0.ndim == 2 else d0[None, None]
        sig = np.repeat(landscape(d0 + np.cumsum(a, 1) * 1e-3), self.K, axis=1)
        if cold:
            self.cold_calls += 1
            self.cold_times.append(t0)
            early = slice(None) if t0 < 0.1 else slice(0, self.transient * self.K)
            sig[:, early] = 4.0 - sig[:, early]
        return np.stack([sig, sig], 1)


def _drive(mpc, d, actions=80):
    robot = mpc.robot
    mpc.reset(0)
    for i in range(actions):
        a = mpc.act({"state": d, "image": None}, {"time": 1e-3 * i})
        assert np.all(np.abs(a) <= robot.max_rate + 1e-9)
        d = np.clip(d + a * robot.interval, robot.lower, robot.upper)
    return d


def test_the_goal_search_leaves_the_nearest_valley():
    robot = Robot("P1")
    start = NEAR + np.array([0.5, 0.5])
    local = control.RandomShootingMPC(ValleyModel(), "suppress", robot, horizon=3, candidates=128, beta=1e-4)
    assert np.linalg.norm(_drive(local, start) - NEAR) < 0.5  # myopic: the shallow valley
    model = ValleyModel()
    mpc = control.RandomShootingMPC(
        model,
        "suppress",
        robot,
        horizon=3,
        candidates=128,
        beta=1e-4,
        goals=dict(samples=512, every=10, settle=4, score_from=2),
    )
    end = _drive(mpc, start)
    assert np.linalg.norm(end - FAR) < 0.5  # 10 m off: ~40 actions of transit, then refinement
    assert mpc.goals.goals_taken >= 1 and model.cold_calls == mpc.goals.searches
    assert min(model.cold_times) >= 0.1  # asked past the switch-on, although the run starts at t = 0


@pytest.mark.parametrize("planner", ["shooting", "gradient"])
def test_focus_goals_maximize_and_a_good_start_takes_no_goal(planner):
    robot = Robot("P1")
    goals = control.GoalSearch(samples=256, settle=4, score_from=2)
    make = control.RandomShootingMPC if planner == "shooting" else control.GradientMPC
    mpc = make(ValleyModel(), "focus", robot, horizon=2, goals=goals)
    mpc.reset(0)
    a = mpc.act({"state": FAR.copy(), "image": None}, {"time": 0.0})  # focus: the valleys are the worst places
    assert mpc.goals.goal is not None and landscape(mpc.goals.goal) > landscape(FAR) + 1.0
    assert a @ (mpc.goals.goal - FAR) > 0
    suppress = make(
        ValleyModel(), "suppress", robot, horizon=2, goals=control.GoalSearch(samples=256, settle=4, score_from=2)
    )
    suppress.reset(0)
    suppress.act({"state": FAR.copy(), "image": None}, {"time": 0.0})  # already at the best layout
    assert suppress.goals.goal is None and suppress.goals.searches == 1


def test_goals_are_relabelled_to_the_nearest_cylinders_and_sampled_feasible():
    robot = Robot("F2")  # centres x0, y0, x1, y1, then radii r0, r1
    gs = control.GoalSearch()
    d0 = np.array([-5.0, 0.0, 5.0, 0.0, 0.3, 0.9])
    goal = np.array([4.0, 1.0, -4.0, 1.0, 0.8, 0.4])  # cylinder 0 of the goal is near cylinder 1 now
    np.testing.assert_allclose(gs.relabel(robot, d0, goal), [-4.0, 1.0, 4.0, 1.0, 0.4, 0.8])
    layouts = gs.layouts(robot, np.random.default_rng(0), 64)
    assert layouts.shape == (64, 6) and all(robot.is_feasible(d) for d in layouts)
    near = gs.layouts(robot, np.random.default_rng(0), 64, near=d0)  # refinement: about the current layout
    assert all(robot.is_feasible(d) for d in near)
    assert np.abs(near - d0).mean() < 0.5 * np.abs(layouts - d0).mean()
    p2 = Robot("P2")
    np.testing.assert_allclose(
        gs.relabel(p2, np.array([-5.0, 0.0, 5.0, 0.0]), np.array([4.0, 1.0, -4.0, 1.0])), [-4.0, 1.0, 4.0, 1.0]
    )
    p4 = Robot("P4")  # a 4-cycle (its own inverse it is not): each goal cylinder lies next to another one
    d0 = np.array([-6.0, -6.0, 6.0, -6.0, 6.0, 6.0, -6.0, 6.0])
    goal = np.array([6.2, -6.0, 6.2, 6.0, -6.2, 6.0, -6.2, -6.0])
    np.testing.assert_allclose(gs.relabel(p4, d0, goal), [-6.2, -6.0, 6.2, -6.0, 6.2, 6.0, -6.2, 6.0])
    ring = Robot("R")  # fixed centres: nothing to relabel
    d = ring.config.initial_state(0)
    np.testing.assert_array_equal(gs.relabel(ring, d, d[::-1]), d[::-1])


def test_a_blocked_transit_hands_the_robot_back():
    robot = Robot("P1")
    mpc = control.RandomShootingMPC(
        ValleyModel(),
        "suppress",
        robot,
        horizon=2,
        candidates=16,
        goals=dict(samples=256, settle=4, score_from=2, stall=2, every=1000),
    )
    mpc.reset(0)
    d = NEAR.copy()
    mpc.act({"state": d, "image": None}, {"time": 0.0})
    assert mpc.goals.goal is not None
    for i in range(3):  # the robot does not move (an obstacle the environment projects against)
        mpc.act({"state": d, "image": None}, {"time": 1e-3 * (i + 1)})
    assert mpc.goals.goal is None


def test_a_non_finite_prediction_is_never_a_goal():
    class NaNModel(ValleyModel):
        def predict(self, observation, robot_state, actions, t0=0.0, cold=False):
            out = super().predict(observation, robot_state, actions, t0, cold)
            if cold:
                out[1:] = np.nan  # every sampled layout but the current one
            return out

    mpc = control.RandomShootingMPC(
        NaNModel(), "suppress", Robot("P1"), horizon=2, candidates=8, goals=dict(samples=16, settle=4, score_from=2)
    )
    mpc.reset(0)
    mpc.act({"state": NEAR + 1.0, "image": None}, {"time": 0.0})
    assert mpc.goals.searches == 1 and mpc.goals.goal is None
    with pytest.raises(ValueError, match="goals must be None"):
        control.RandomShootingMPC(ValleyModel(), "suppress", Robot("P1"), goals=True)


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(samples=0), "at least 1 sampled"),
        (dict(every=0), "every >= 1"),
        (dict(settle=5, score_from=5), "score_from < settle"),
        (dict(tolerance=0.0), "tolerance > 0"),
    ],
)
def test_goal_search_options_are_checked(bad, match):
    with pytest.raises(ValueError, match=match):
        control.GoalSearch(**bad)


def test_transit_actions_reach_each_goal_within_the_speed_limit_then_rest():
    robot = Robot("P2")
    gs = control.GoalSearch(settle=5, score_from=2)
    d0 = robot.config.initial_state(0, "validation")
    goals = gs.layouts(robot, np.random.default_rng(1), 6)
    a = gs.transit_actions(robot, d0, goals)
    np.testing.assert_allclose(d0 + a.sum(axis=1) * robot.interval, goals, atol=1e-12)
    assert np.abs(a).max() <= robot.max_rate * (1 + 1e-12)
    trips = np.ceil(np.max(np.abs(goals - d0), axis=1) / robot.max_step - 1e-9).astype(int)
    assert a.shape[1] == trips.max() + 5 and (a[:, -5:] == 0).all()


@pytest.mark.parametrize("settle, far", [(4, False), (400, True)])
def test_rollout_scores_make_a_far_goal_pay_for_its_trip(settle, far):
    """From beside the shallow valley the deep one is 40 actions away through the worst signal: by
    the steady score it is the goal whatever the hold; scored by the rollout of transit plus hold it
    is worth the trip only for a long hold (400 actions), not for 4."""
    robot = Robot("P1")
    start = NEAR + np.array([0.5, 0.5])
    steady = control.GoalSearch(samples=256, settle=settle, score_from=2)
    steady.action(ValleyModel(), control.get_task("suppress"), robot, np.random.default_rng(0), 1.0, None, start, 0.2)
    assert steady.goal is not None and np.linalg.norm(steady.goal - FAR) < 2.0
    rolled = control.GoalSearch(samples=256, settle=settle, score_from=2, score="rollout", rollout_top=16)
    rolled.action(ValleyModel(), control.get_task("suppress"), robot, np.random.default_rng(0), 1.0, None, start, 0.2)
    goes_far = rolled.goal is not None and np.linalg.norm(rolled.goal - FAR) < 2.0
    assert goes_far == far


def test_rollout_score_options_are_checked():
    with pytest.raises(ValueError, match=r"unknown goal score 'best'; valid scores are \['steady', 'rollout'\]"):
        control.GoalSearch(score="best")
    with pytest.raises(ValueError, match="rollout_top must be at least 1"):
        control.GoalSearch(score="rollout", rollout_top=0)


def test_the_search_on_the_model_alone_walks_down_to_the_deep_valley():
    """``GoalSearch.path``: from the shallow valley the searches move only when the steady score
    improves by the margin, and end in the deep valley (its value within 5 % of its floor 0.1 is not
    required: the samples are random; within 1 m of it is); no searches leave the start alone."""
    robot = Robot("P1")
    start = NEAR + np.array([0.5, 0.5])
    gs = control.GoalSearch(samples=256, settle=4, score_from=2)
    path = gs.path(ValleyModel(), control.get_task("suppress"), robot, np.random.default_rng(0), 1.0, start, 15)
    values = landscape(path)
    assert np.array_equal(path[0], start) and len(path) >= 2
    assert np.all(values[1:] <= values[:-1] * (1 - gs.margin) + 1e-12)  # each move beats the last by the margin
    assert np.linalg.norm(path[-1] - FAR) < 1.0
    assert all(robot.is_feasible(d) for d in path[1:])
    assert (
        len(gs.path(ValleyModel(), control.get_task("suppress"), robot, np.random.default_rng(0), 1.0, start, 0)) == 1
    )
    # 1 % above the deep valley's floor: any sample gains at most 4 %, under the 5 % margin, so no move
    near_floor = FAR + np.array([0.1, 0.1])  # landscape 0.1 + 0.2 * 0.02 = 0.104
    task = control.get_task("suppress")
    assert len(gs.path(ValleyModel(), task, robot, np.random.default_rng(0), 1.0, near_floor, 15)) == 1
    no_margin = control.GoalSearch(samples=256, settle=4, score_from=2, margin=0.0)
    assert len(no_margin.path(ValleyModel(), task, robot, np.random.default_rng(0), 1.0, near_floor, 15)) > 1
    with pytest.raises(ValueError, match="searches >= 0"):
        gs.path(ValleyModel(), control.get_task("suppress"), robot, np.random.default_rng(0), 1.0, start, -1)
    for bad in (1.5, float("nan"), float("inf"), "many"):
        with pytest.raises(ValueError, match="whole number of searches"):
            control.GoalSearch.checked_searches(bad)
