"""A hand-written rule for the suppression family suppress_near (docs/benchmark.md): drive the two
cylinders of P2s to the far-corner pair, the task read from the observation.

Every suppression optimum of docs/experiments/suppress_transfer puts one cylinder in the corner of
the centre bounds farthest from the source and the other 2.77-2.79 m from it on the ray to the
source. On the T-matrix this layout keeps 1.000-1.001 of each test task's optimum
(docs/experiments/suppress_transfer/rule.txt). The spacing comes from the experiment's anchor tasks,
none of which is a test task. This is a rule that reads the task, not a learned controller: it sets
the bar that a controller carrying the physics should reach.

    python -m studies generalization --quick --configs P2s --families suppress_near \
        --controller docs/examples/far_corner.py:make_policy --out results/near
"""

import numpy as np

#: Distance (m) of the front cylinder from the rear one in the optima (2.77-2.79 m).
SPACING = 2.78


class FarCorner:
    """Full speed towards the far-corner pair, each cylinder to the nearer of the two places."""

    name = "far_corner"

    def __init__(self, env):
        robot = env.unwrapped.robot
        if robot.config.actuates != "centers" or robot.config.n_actuated != 2:
            raise ValueError(
                f"FarCorner places two cylinders by their centres; configuration {robot.config.name} actuates "
                f"{robot.config.n_actuated} x {robot.config.actuates}"
            )
        self.robot = robot
        lo, hi = robot.config.center_bounds
        self.corners = np.array([[x, y] for x in (lo, hi) for y in (lo, hi)], dtype=float)

    def goal(self, state, source) -> np.ndarray:
        """The pair's places (x0, y0, x1, y1) for the source, matched to the cylinders by least travel."""
        rear = self.corners[np.argmax(np.linalg.norm(self.corners - source, axis=1))]
        ray = (source - rear) / np.linalg.norm(source - rear)
        places = np.stack([rear, rear + SPACING * ray])
        now = state.reshape(2, 2)
        straight = np.linalg.norm(now - places, axis=1).sum()
        swapped = np.linalg.norm(now - places[::-1], axis=1).sum()
        return (places if straight <= swapped else places[::-1]).ravel()

    def act(self, obs, info=None):
        state = np.asarray(obs["state"], dtype=float)
        return self.robot.full_speed_toward(state, self.goal(state, np.asarray(obs["task"][:2], dtype=float)))


def make_policy(env):
    return FarCorner(env)
