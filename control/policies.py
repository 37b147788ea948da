"""Policies: anything with ``act(observation, info) -> action`` (and optionally ``reset(run)``).

- :class:`RandomPolicy`: uniform in the action box (the paper's random baseline);
- :class:`StaticPolicy`: zero velocity, holding a layout (GBO's optimum held static).
"""

from __future__ import annotations

import numpy as np

__all__ = ["RandomPolicy", "StaticPolicy"]


class RandomPolicy:
    """Actions drawn uniformly in the box ``[low, high]`` of an action space; reproducible per run
    (``reset(run)`` reseeds with ``seed + run``)."""

    name = "random"

    def __init__(self, action_space, seed: int = 0):
        self.low = np.asarray(action_space.low, float)
        self.high = np.asarray(action_space.high, float)
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)

    def reset(self, run: int = 0):
        self.rng = np.random.default_rng([self.seed, int(run)])

    def act(self, observation=None, info=None) -> np.ndarray:
        return self.rng.uniform(self.low, self.high)


class StaticPolicy:
    """Hold still: the zero action."""

    name = "static"

    def __init__(self, action_space):
        self.size = action_space.shape[0]

    def reset(self, run: int = 0):
        pass

    def act(self, observation=None, info=None) -> np.ndarray:
        return np.zeros(self.size)
