"""Policies: anything with ``act(observation, info) -> action`` (and optionally ``reset(run)``).

- :class:`RandomPolicy`: uniform in the action box (the paper's random baseline);
- :class:`StaticPolicy`: zero velocity, holding a layout (GBO's optimum held static).
"""

from __future__ import annotations

import numpy as np

from scatter.scenarios import check_stream, stream_rng

__all__ = ["RandomPolicy", "StaticPolicy"]


class RandomPolicy:
    """Actions drawn uniformly in the box ``[low, high]`` of an action space; reproducible per run:
    ``reset(run)`` draws from the policy stream ``(stream, seed, run)``
    (:func:`scatter.scenarios.stream_rng`), so an evaluation (``stream="test"``) never replays the
    actions of a dataset episode (``"train"``)."""

    name = "random"

    def __init__(self, action_space, seed: int = 0, stream: str = "test"):
        self.low = np.asarray(action_space.low, float)
        self.high = np.asarray(action_space.high, float)
        self.seed, self.stream = int(seed), check_stream(stream)
        self.rng = stream_rng("policy", self.stream, self.seed, 0)

    def reset(self, run: int = 0):
        self.rng = stream_rng("policy", self.stream, self.seed, int(run))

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
