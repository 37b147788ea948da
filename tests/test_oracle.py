"""The oracle (the exact steady landscape in the model protocol), the goal search's adaptive spread
and the suppression costs without the square's dead zone."""

import numpy as np
import pytest

import control
from control.gbo import LayoutObjective
from control.robot import Robot


def test_the_oracle_predicts_the_t_matrix_steady_values_along_a_sequence():
    oracle = control.SteadyOracle("P2", reference_energy=1.0)
    d0 = np.array([-4.0, 3.0, 4.0, -2.0])
    actions = np.zeros((2, 3, 4))
    actions[1, :, 0] = 100.0  # 0.1 m per action along x0
    pred = oracle.predict(None, d0, actions)
    assert pred.shape == (2, 2, 3)
    for task, channel in (("suppress", 0), ("focus", 1)):
        obj = LayoutObjective(Robot("P2"), task)
        np.testing.assert_allclose(pred[0, channel], obj.value(d0), rtol=1e-12)  # held still: one value
        for k in range(3):
            np.testing.assert_allclose(pred[1, channel, k], obj.value(d0 + [0.1 * (k + 1), 0, 0, 0]), rtol=1e-12)
    assert oracle.solves == 4  # the held layout solved once (memoized)
    overlapping = np.array([0.0, 0.0, 1.0, 0.0])
    assert np.isinf(oracle.steady(overlapping)).all()  # no solution: never a goal


def test_the_oracle_reference_and_bad_input():
    oracle = control.SteadyOracle("P1", reference_layouts=2)
    states = [oracle.config.initial_state(i, "train") for i in range(2)]
    assert oracle.reference_energy == pytest.approx(np.mean(oracle.steady(np.array(states))[:, 0]))
    with pytest.raises(ValueError, match="unknown configuration"):
        control.SteadyOracle("P3")
    with pytest.raises(ValueError, match="finite and > 0"):
        control.SteadyOracle("P1", reference_energy=0.0)
    with pytest.raises(ValueError, match="whole number >= 1"):
        control.SteadyOracle("P1", reference_layouts=0)
    with pytest.raises(ValueError, match="2 components"):
        oracle.steady(np.zeros((1, 4)))


def test_a_goal_search_on_the_oracle_improves_the_truth_by_its_margin_at_every_move():
    robot = Robot("P2")
    oracle = control.SteadyOracle(robot, reference_energy=100.0)
    search = control.GoalSearch(samples=24, settle=2, score_from=0, margin=0.05)
    d0 = robot.config.initial_state(0, "validation")
    path = search.path(oracle, control.get_task("suppress"), robot, np.random.default_rng(0), 100.0, d0, 4)
    truth = oracle.steady(path)[:, 0]
    assert len(path) >= 2
    assert np.all(truth[1:] <= 0.95 * truth[:-1] + 1e-9)  # each goal beats the layout before by 5 %


class Bowl:
    """E_sc = E_focus = |d - (3, 3)|^2 + 0.01 at rest: one narrow valley."""

    reference_energy = 1.0

    def predict(self, observation, robot_state, actions, t0=0.0, cold=False):
        d = np.atleast_2d(robot_state)[:, None] + 1e-3 * np.cumsum(actions, axis=1)
        v = ((d - 3.0) ** 2).sum(-1) + 0.01
        return np.stack([v, v], 1)


def test_the_adaptive_spread_halves_after_a_search_without_a_goal_and_recovers():
    robot = Robot("P1")
    search = control.GoalSearch(samples=64, settle=2, score_from=0, adapt=True, spread=0.125, min_spread=0.01)
    task, rng = control.get_task("suppress"), np.random.default_rng(1)
    at_floor = np.array([3.0, 3.0])
    search.path(Bowl(), task, robot, rng, 1.0, at_floor, 3)  # nothing beats the floor: three halvings
    assert search.spread == pytest.approx(0.125 / 8)
    search.path(Bowl(), task, robot, rng, 1.0, at_floor, 10)
    assert search.spread == pytest.approx(0.01)  # its floor
    search.reset()
    assert search.spread == 0.125
    far = np.array([-6.0, -6.0])
    before = search.spread
    search.path(Bowl(), task, robot, rng, 1.0, far, 1)  # a goal taken: capped at the initial spread
    assert search.spread == before
    fixed = control.GoalSearch(samples=64, settle=2, score_from=0)
    fixed.path(Bowl(), task, robot, rng, 1.0, at_floor, 3)
    assert fixed.spread == 0.125  # without adapt it never changes
    with pytest.raises(ValueError, match="floor"):
        control.GoalSearch(adapt=True, spread=0.1, min_spread=0.2)
    with pytest.raises(ValueError, match="adapt is True"):
        control.GoalSearch(adapt="yes")


def test_the_adaptive_spread_finds_a_narrow_valley_the_fixed_one_misses():
    robot = Robot("P4")  # 8 dimensions: a 2 m Gaussian rarely lands within 0.3 m of a point

    class Narrow:
        reference_energy = 1.0
        target = np.array([-6.0, -6.0, 6.0, -6.0, 6.0, 6.0, -6.0, 6.0])

        def predict(self, observation, robot_state, actions, t0=0.0, cold=False):
            d = np.atleast_2d(robot_state)[:, None] + 1e-3 * np.cumsum(actions, axis=1)
            v = np.sqrt(((d - self.target) ** 2).sum(-1)) + 0.01
            return np.stack([v, v], 1)

    task, start = control.get_task("suppress"), Narrow.target + 1.5
    ends = {}
    for adapt in (False, True):
        search = control.GoalSearch(samples=64, settle=2, score_from=0, margin=0.0, adapt=adapt)
        path = search.path(Narrow(), task, robot, np.random.default_rng(3), 1.0, start, 30)
        ends[adapt] = np.linalg.norm(path[-1] - Narrow.target)
    assert ends[True] < 0.25 * ends[False]


def test_a_log_or_linear_suppression_cost_moves_where_the_square_does_not():
    """Below ~0.06 E_ref the square's energy gain cannot pay for motion: the robot stays put."""
    robot = Robot("P1")

    class Shallow:  # E / E_ref = 0.01 (1 + |d - (2, 0)|^2): tiny everywhere near the valley
        reference_energy = 1.0

        def predict(self, observation, robot_state, actions, t0=0.0, cold=False):
            d = np.atleast_2d(robot_state)[:, None] + 1e-3 * np.cumsum(actions, axis=1)
            v = 0.01 * (1.0 + ((d - [2.0, 0.0]) ** 2).sum(-1))
            return np.stack([v, v], 1)

    ends = {}
    for energy in ("square", "linear", "log"):
        mpc = control.RandomShootingMPC(Shallow(), "suppress", robot, horizon=3, tail=10, candidates=64, energy=energy)
        mpc.reset(0)
        d = np.array([3.5, 0.0])
        for i in range(30):
            d = d + mpc.act({"state": d, "image": None}, {"time": 1e-3 * i}) * robot.interval
        ends[energy] = float(np.linalg.norm(d - [2.0, 0.0]))
    assert ends["square"] > 1.4  # 1.5 m off at the start
    assert ends["log"] < 0.5
    with pytest.raises(ValueError, match="valid energy costs"):
        control.RandomShootingMPC(Shallow(), "suppress", robot, energy="cube")
    with pytest.raises(ValueError, match="valid energy costs"):
        control.get_task("suppress").mpc_cost(np.ones((1, 2)), np.zeros((1, 1, 2)), 0.0, 1.0, 1.0, "cube")


def test_the_costs_rank_energies_alike_and_the_log_keeps_a_torch_graph():
    import torch

    task = control.get_task("suppress")
    pred = np.array([[0.5, 0.5], [0.2, 0.2], [0.05, 0.05]])
    acts = np.zeros((3, 1, 2))
    for energy in ("square", "linear", "log"):
        costs = task.mpc_cost(pred, acts, 0.0, 1.0, 1.0, energy)
        assert np.all(np.diff(costs) < 0)  # less energy, less cost, whatever the weighing
    t = torch.tensor(pred, requires_grad=True)
    task.mpc_cost(t, torch.zeros(3, 1, 2), 0.0, 1.0, 1.0, "log").sum().backward()
    np.testing.assert_allclose(t.grad.numpy(), 1.0 / pred)  # d log T / dT
