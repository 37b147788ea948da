"""Policies: anything with ``act(observation, info) -> action`` (and optionally ``reset(run)``).

- :class:`RandomPolicy`: uniform in the action box (the paper's random baseline);
- :class:`StaticPolicy`: zero velocity, holding a layout (GBO's optimum held static);
- :class:`TravelHoldPolicy`: random-walk stretches alternating with trips to a random feasible
  layout that is then held (training data that shows the models what the goal search asks: the
  steady response of a layout held still).
"""

from __future__ import annotations

import numpy as np

from .scenarios import check_stream, stream_rng

__all__ = ["RandomPolicy", "StaticPolicy", "TravelHoldPolicy", "ExploringPolicy"]


class RandomPolicy:
    """Actions drawn uniformly in the box ``[low, high]`` of an action space; reproducible per run:
    ``reset(run)`` draws from the policy stream ``(stream, seed, run)``
    (:func:`control.scenarios.stream_rng`), so an evaluation (``stream="test"``) never replays the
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


class TravelHoldPolicy:
    """Random walk, travel, hold, repeated: reproducible per run like :class:`RandomPolicy`.

    Each cycle walks ``walk`` actions uniformly in the action box, then draws a feasible layout
    uniformly in the state bounds (rejection on :meth:`control.Robot.is_feasible`), travels to it
    with every coordinate at full speed (the environment projects each step onto the feasible set;
    a trip that makes no progress for 3 actions ends where it is) and holds still for a number of
    actions drawn uniformly in ``hold`` (inclusive): at least one latent domain crossing (about 20
    actions), so the data holds steady responses. Draws come from the policy stream
    ``(stream, seed, run, 1)``, never a :class:`RandomPolicy`'s ``(stream, seed, run)``.

    With ``goals`` (m, n) feasible layouts the trips go to them first, in order (an active round's
    data: the layouts a model's goal search chose, :meth:`control.GoalSearch.path`), and then, with
    ``spread`` > 0, to feasible layouts Gaussian about the last of them (``spread`` times the bounds'
    width per coordinate, clipped to the bounds): the neighbourhood the search would refine in. The
    goals are travelled to as given: identical cylinders are not relabelled to the shortest trip, and
    a trip blocked by a constraint for 3 actions holds where it stopped.
    """

    name = "travel_hold"

    def __init__(
        self, config, seed: int = 0, stream: str = "test", walk: int = 10, hold=(20, 40), goals=None, spread=0.0
    ):
        from .robot import Robot

        if int(walk) < 0 or len(hold) != 2 or not 1 <= int(hold[0]) <= int(hold[1]):
            raise ValueError(
                f"need walk >= 0 actions and hold = (lo, hi) with 1 <= lo <= hi actions; got {walk}, {hold}"
            )
        self.robot = config if isinstance(config, Robot) else Robot(config)
        self.seed, self.stream = int(seed), check_stream(stream)
        self.walk, self.hold = int(walk), (int(hold[0]), int(hold[1]))
        self.goals = None if goals is None else np.atleast_2d(np.asarray(goals, float))
        if self.goals is not None:
            if self.goals.shape[1] != self.robot.size or len(self.goals) < 1:
                raise ValueError(
                    f"goals are layouts of {self.robot.config.name}, shape (m >= 1, {self.robot.size}); "
                    f"got {self.goals.shape}"
                )
            bad = [i for i, g in enumerate(self.goals) if not self.robot.is_feasible(g)]
            if bad:
                raise ValueError(
                    f"goals {bad} break a bound, gap or the source clearance: {self.robot.violations(self.goals[bad[0]])}"
                )
        self.spread = self.checked_spread(spread, self.goals is not None)
        self.reset(0)

    @staticmethod
    def checked_spread(spread, with_goals: bool) -> float:
        """``spread`` as a float if it is a finite share of the bounds' width >= 0, and 0 unless
        ``with_goals`` (it draws about the last of the goals); otherwise a ValueError."""
        if not (np.isfinite(spread) and spread >= 0):
            raise ValueError(f"spread is a share of the bounds' width, finite and >= 0; got {spread}")
        if spread > 0 and not with_goals:
            raise ValueError("spread draws trips about the last of the goals: pass goals=, or spread=0")
        return float(spread)

    def reset(self, run: int = 0):
        self.rng = stream_rng("policy", self.stream, self.seed, int(run), 1)
        self._phase, self._left, self._goal, self._best, self._stalled = "walk", self.walk, None, np.inf, 0
        self._trips = 0

    def _feasible_layout(self) -> np.ndarray:
        rb = self.robot
        self._trips += 1
        if self.goals is not None and self._trips <= len(self.goals):
            return self.goals[self._trips - 1]
        near = self.goals is not None and self.spread > 0
        width = rb.upper - rb.lower
        for _ in range(10000):
            if near:
                d = np.clip(
                    self.goals[-1] + self.spread * width * self.rng.standard_normal(rb.size), rb.lower, rb.upper
                )
            else:
                d = self.rng.uniform(rb.lower, rb.upper)
            if rb.is_feasible(d):
                return d
        raise RuntimeError(f"no feasible layout of {rb.config.name} in 10000 draws within its bounds")

    def act(self, observation, info=None) -> np.ndarray:
        rb = self.robot
        d = np.asarray(observation["state"], float)
        if self._phase == "walk" and self._left <= 0:
            self._phase, self._goal, self._best, self._stalled = "travel", self._feasible_layout(), np.inf, 0
        if self._phase == "travel":
            distance = float(np.max(np.abs(self._goal - d)))
            self._stalled = 0 if distance < self._best - 1e-3 else self._stalled + 1
            self._best = min(self._best, distance)
            if distance <= 1e-9 or self._stalled >= 3:
                self._phase, self._left = "hold", int(self.rng.integers(self.hold[0], self.hold[1] + 1))
            else:
                return rb.full_speed_toward(d, self._goal)
        if self._phase == "hold":
            if self._left > 0:
                self._left -= 1
                return np.zeros(rb.size)
            self._phase, self._left = "walk", self.walk
            return self.act(observation, info)  # walk == 0: straight to the next trip
        self._left -= 1
        return self.rng.uniform(-rb.max_rate, rb.max_rate, rb.size)


class ExploringPolicy:
    """Another policy's actions plus exploration noise: ``a + std * max_rate * N(0, 1)`` per
    component, clipped to the speed limit (the environment projects each step onto the feasible
    set). The data of an on-policy round: the states a planner visits, and their neighbours. Draws
    from the policy stream ``(stream, seed, run, 2)``, apart from the random and travel-hold ones.

    Args:
        policy: the inner policy (``reset(run)``, ``act(observation, info)``).
        robot: a :class:`control.Robot` or a configuration name (its speed limit).
        std: the noise's standard deviation as a share of the speed limit (>= 0).
    """

    name = "exploring"

    def __init__(self, policy, robot, std: float = 0.3, seed: int = 0, stream: str = "test"):
        from .robot import Robot

        if not (np.isfinite(std) and std >= 0):
            raise ValueError(f"the exploration std is a share of the speed limit, finite and >= 0; got {std}")
        self.policy, self.std = policy, float(std)
        self.robot = robot if isinstance(robot, Robot) else Robot(robot)
        self.seed, self.stream = int(seed), check_stream(stream)
        self.reset(0)

    def reset(self, run: int = 0):
        self.rng = stream_rng("policy", self.stream, self.seed, int(run), 2)
        self.policy.reset(run)

    def act(self, observation, info=None) -> np.ndarray:
        rb = self.robot
        a = np.asarray(self.policy.act(observation, info), float)
        return np.clip(a + self.std * rb.max_rate * self.rng.standard_normal(rb.size), -rb.max_rate, rb.max_rate)
