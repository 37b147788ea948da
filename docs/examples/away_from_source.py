"""A hand-written controller for the generalization benchmark (docs/benchmark.md): every cylinder
moves away from the task's source at full speed, the task read from the observation.

    python -m studies generalization --quick --configs P1 P2 P4 \
        --controller docs/examples/away_from_source.py:make_policy --out results/away
"""

import numpy as np


class AwayFromSource:
    """Move every cylinder straight away from the source (P configurations: the state is the centres)."""

    name = "away"

    def __init__(self, env):
        robot = env.unwrapped.robot
        if robot.config.actuates != "centers":
            raise ValueError(
                f"AwayFromSource moves centres only; configuration {robot.config.name} actuates {robot.config.actuates}"
            )
        self.rate = robot.max_rate  # m/s per component

    def act(self, obs, info=None):
        centers = obs["state"].reshape(-1, 2)
        away = centers - obs["task"][:2]  # the task vector starts with the source (x, y), m
        return (self.rate * away / np.linalg.norm(away, axis=1, keepdims=True)).ravel()


def make_policy(env):
    return AwayFromSource(env)
