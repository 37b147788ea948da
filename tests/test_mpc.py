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
