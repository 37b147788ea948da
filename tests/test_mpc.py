"""MPC planners on a model with a known optimum (the protocol, not the learned models)."""

import numpy as np
import pytest
import torch

import control
from control.robot import Robot

TARGET = np.array([4.0, -2.0])  # P1: the predicted energy is the squared distance to this point


class QuadraticModel:
    """Predicts E_sc = E_focus = |d(t) - target|^2 along each candidate (K samples per action)."""

    reference_energy = 1.0
    K = 4

    def _signals(self, d0, acts, lib):
        interval = 1e-3
        steps = lib.cumsum(acts, 1) * interval + (lib.as_tensor(d0, dtype=acts.dtype) if lib is torch else d0)
        dist = ((steps - (lib.as_tensor(TARGET, dtype=acts.dtype) if lib is torch else TARGET)) ** 2).sum(-1)
        sig = dist.repeat_interleave(self.K, dim=1) if lib is torch else np.repeat(dist, self.K, axis=1)
        return lib.stack([sig, sig], 1)

    def predict(self, observation, robot_state, actions, t0=0.0):
        a = np.asarray(actions, float)
        return self._signals(np.asarray(robot_state, float), a if a.ndim == 3 else a[None], np)

    def predict_torch(self, observation, robot_state, actions, t0=0.0):
        return self._signals(np.asarray(robot_state, float), actions.double(), torch)


@pytest.mark.parametrize("planner", ["shooting", "gradient"])
def test_planner_heads_for_the_optimum(planner):
    robot = Robot("P1")
    model = QuadraticModel()
    if planner == "shooting":
        mpc = control.RandomShootingMPC(model, "suppress", robot, horizon=3, candidates=512, beta=1e-4)
    else:
        mpc = control.GradientMPC(model, "suppress", robot, horizon=3, iterations=60, lr=0.2, beta=1e-4)
    mpc.reset(0)
    d = np.array([0.0, 0.0])
    obs = {"state": d, "image": np.zeros((3, 8, 8))}
    a = mpc.act(obs, {"time": 0.0})
    direction = (TARGET - d) / np.linalg.norm(TARGET - d)
    assert a @ direction / np.linalg.norm(a) > 0.9
    assert np.all(np.abs(a) <= robot.max_rate + 1e-9)
    # the receding horizon reaches the optimum and stays there
    for _ in range(30):
        d = d + a * robot.interval
        obs = {"state": d, "image": obs["image"]}
        a = mpc.act(obs, {"time": 0.0})
    assert np.linalg.norm(d - TARGET) < 0.3


def test_focus_maximizes_and_candidates_stay_in_bounds():
    robot = Robot("P1")
    mpc = control.RandomShootingMPC(QuadraticModel(), "focus", robot, horizon=4, candidates=64)
    d = np.array([7.9, 7.9])  # the farthest point from the target is the corner (-8, 8); focus runs away
    cand = mpc._clip_to_bounds(d, np.full((5, 4, 2), 250.0))
    states = d + np.cumsum(cand, 1) * robot.interval
    assert (states <= robot.upper + 1e-12).all() and (states >= robot.lower - 1e-12).all()
    a = mpc.act({"state": np.array([0.0, 0.0]), "image": None}, {})
    assert a @ (TARGET / np.linalg.norm(TARGET)) < 0  # away from the target: more "energy"


class DelayedModel(QuadraticModel):
    """The energy answers the state ``delay`` actions late: |d(t - delay) - target|^2."""

    delay = 3

    def _signals(self, d0, acts, lib):
        acts = (
            lib.cat([acts.new_zeros(acts.shape[0], self.delay, acts.shape[2]), acts], 1)[:, : acts.shape[1]]
            if lib is torch
            else np.concatenate([np.zeros((acts.shape[0], self.delay, acts.shape[2])), acts], 1)[:, : acts.shape[1]]
        )
        return super()._signals(d0, acts, lib)


@pytest.mark.parametrize("planner", ["shooting", "gradient"])
def test_tail_lets_a_short_horizon_see_a_delayed_effect(planner):
    """With the response 3 actions late, a 2-action horizon sees no effect of its actions and the
    action penalty keeps the robot still; a 4-action tail at rest exposes the effect."""
    robot = Robot("P1")
    obs = {"state": np.zeros(2), "image": np.zeros((3, 8, 8))}
    direction = TARGET / np.linalg.norm(TARGET)
    moves = {}
    for tail in (0, 4):
        if planner == "shooting":
            mpc = control.RandomShootingMPC(
                DelayedModel(), "suppress", robot, horizon=2, candidates=512, beta=1e-3, tail=tail
            )
        else:
            mpc = control.GradientMPC(
                DelayedModel(), "suppress", robot, horizon=2, iterations=60, lr=0.2, beta=1e-3, tail=tail
            )
        mpc.reset(0)
        moves[tail] = mpc.act(obs, {"time": 0.0})
    assert np.linalg.norm(moves[0]) < 1e-6 * robot.max_rate
    assert moves[4] @ direction > 0.5 * robot.max_rate


def test_planner_options_are_validated():
    robot = Robot("P1")
    for kwargs, words in (
        (dict(horizon=0), "horizon"),
        (dict(tail=-1), "tail"),
        (dict(candidates=1), "candidates"),
        (dict(beta=-1.0), "beta"),
    ):
        with pytest.raises(ValueError, match=words):
            control.RandomShootingMPC(QuadraticModel(), "suppress", robot, **kwargs)
    for kwargs in (dict(iterations=0), dict(lr=0.0)):
        with pytest.raises(ValueError, match="iterations"):
            control.GradientMPC(QuadraticModel(), "suppress", robot, **kwargs)


def test_tail_cost_by_hand():
    """The cost of a sequence with a tail: the energy term over horizon + tail actions (time in
    actions), the penalty over the horizon only, both normalized as documented."""
    robot = Robot("P1")
    model = QuadraticModel()
    mpc = control.RandomShootingMPC(model, "suppress", robot, horizon=2, candidates=2, beta=0.3, tail=3)
    d0 = np.array([1.0, 1.0])
    acts = np.array([[[250.0, 0.0], [0.0, -125.0]]])
    signals = model.predict(None, d0, mpc._extended(acts))
    assert signals.shape == (1, 2, 5 * model.K)
    states = d0 + np.cumsum(mpc._extended(acts)[0], 0) * robot.interval
    energy = (((states - TARGET) ** 2).sum(-1) ** 2).sum()  # K samples of 1/K action each
    penalty = 0.3 * ((acts[0] / 250.0) ** 2).sum() / 2
    assert mpc._costs(signals, acts)[0] == pytest.approx(energy + penalty, rel=1e-12)


class CollisionModel(QuadraticModel):
    """P2: predicts an energy that falls as the two cylinders approach, lowest where they overlap,
    a layout no dataset holds: a planner that believed it would drive them into each other."""

    K = 2

    def _signals(self, d0, acts, lib):
        states = lib.cumsum(acts, 1) * 1e-3 + (lib.as_tensor(d0, dtype=acts.dtype) if lib is torch else d0)
        gap = ((states[..., 0:2] - states[..., 2:4]) ** 2).sum(-1)
        sig = gap.repeat_interleave(self.K, dim=1) if lib is torch else np.repeat(gap, self.K, axis=1)
        return lib.stack([sig, sig], 1)


@pytest.mark.parametrize("planner", ["shooting", "gradient"])
def test_planners_never_plan_through_overlapping_or_too_close_layouts(planner):
    """Every state of every plan the planners choose satisfies the pair gap and the source
    clearance (docs/scenarios.md), even when the model rewards breaking them."""
    robot = Robot("P2")
    model = CollisionModel()
    if planner == "shooting":
        mpc = control.RandomShootingMPC(model, "suppress", robot, horizon=4, candidates=128, beta=0.0)
    else:
        mpc = control.GradientMPC(model, "suppress", robot, horizon=4, iterations=20, lr=0.3, beta=0.0)
    mpc.reset(0)
    d = np.array([0.0, 0.0, 2.6, 0.0])  # radius 1 m each: the gap condition needs 2.1 m between centres
    assert robot.is_feasible(d)
    closest = np.inf
    for _ in range(40):
        a = mpc.act({"state": d, "image": np.zeros((3, 8, 8))}, {"time": 0.0})
        plan_states = d + robot.interval * np.cumsum(mpc.plan, axis=0)
        assert robot.feasible_many(plan_states).all()
        d = d + a * robot.interval
        assert robot.is_feasible(d), robot.config.violations(d)
        closest = min(closest, float(np.linalg.norm(d[:2] - d[2:])))
    # the planner did chase the reward as far as the constraints allow
    assert closest < 2.3


def test_vectorized_feasibility_is_the_configurations_test():
    """feasible_many is is_feasible, state by state, in every configuration."""
    from control.scenarios import CONFIGURATIONS, get_configuration

    rng = np.random.default_rng(3)
    for name in CONFIGURATIONS:
        cfg = get_configuration(name)
        lo, hi = cfg.state_bounds()
        d = rng.uniform(lo - 0.5, hi + 0.5, (400, cfg.state_size))
        assert np.array_equal(cfg.feasible_many(d), [cfg.is_feasible(x) for x in d])
        assert np.array_equal(cfg.feasible_many(d.reshape(20, 20, -1)).ravel(), cfg.feasible_many(d))


class BiasedGradientModel(QuadraticModel):
    """Its differentiable prediction answers the opposite actions: its gradient leads away from the
    target, and the refinement must be refused."""

    def predict_torch(self, observation, robot_state, actions, t0=0.0):
        return super().predict_torch(observation, robot_state, -actions, t0)


def test_refinement_lowers_the_shooting_cost_and_keeps_the_plan_feasible():
    """A few candidates leave the winner short of the optimum; Adam through the differentiable model
    (20 steps) lowers its predicted cost, which is the numpy cost of the plan it keeps; a gradient that
    misleads is refused (the plan and cost stay the winner's); ``refine=0`` is random shooting."""
    robot = Robot("P1")
    d = np.array([7.99, 0.0])  # beside the upper bound of x: the refined plans push against it
    obs = {"state": d, "image": None}

    def planner(model=QuadraticModel(), **kw):
        mpc = control.RandomShootingMPC(model, "suppress", robot, horizon=3, candidates=4, beta=1e-4, **kw)
        mpc.reset(0)
        mpc.act(obs, {"time": 0.0})
        return mpc

    plain = planner()
    refined = planner(refine=20, refine_lr=0.2)
    assert refined.refined == 1 and refined.last_cost < plain.last_cost
    assert refined.feasible(d, refined.plan[None])[0]
    assert np.all(np.abs(refined.plan) <= robot.max_rate + 1e-9)
    states = d + np.cumsum(refined.plan, 0) * robot.interval
    assert (states <= robot.upper).all() and (states >= robot.lower).all()
    again = refined._costs(QuadraticModel().predict(obs, d, refined.plan[None]), refined.plan[None])[0]
    assert refined.last_cost == pytest.approx(float(again), rel=1e-12)
    misled = planner(BiasedGradientModel(), refine=20, refine_lr=0.2)
    assert misled.refined == 0 and misled.last_cost == plain.last_cost
    np.testing.assert_array_equal(misled.plan, plain.plan)
    refined.reset(1)
    assert refined.refined == 0
    # focus runs away from the target into the corner: the refined plan ends on both bounds, which
    # Adam's float32 overshoots by ~1e-8; projected again, it is kept
    corner = np.array([7.99, 7.99])
    mpc = control.RandomShootingMPC(QuadraticModel(), "focus", robot, horizon=3, candidates=4, beta=1e-4, refine=20)
    mpc.reset(0)
    mpc.act({"state": corner, "image": None}, {"time": 0.0})
    assert mpc.refined == 1 and np.allclose(corner + np.cumsum(mpc.plan, 0)[-1] * robot.interval, robot.upper)
    for bad in (dict(refine=-1), dict(refine=2.7), dict(refine=True), dict(refine=2, refine_lr=float("nan"))):
        with pytest.raises(ValueError, match="the refinement needs an integer refine >= 0 of Adam steps"):
            control.RandomShootingMPC(QuadraticModel(), "suppress", robot, **bad)
