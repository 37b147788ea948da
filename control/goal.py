"""Goal search: long-range planning on a model's steady response, for the MPC planners.

A receding horizon of a few actions sees only what the robot can reach in them (0.25 m per action
and coordinate): in a multimodal landscape it settles in the nearest valley. Every ``every`` actions
the search asks the model instead for the **steady** value of the task signal at ``samples``
feasible layouts drawn uniformly in the bounds (plus the current one):

    J(g) = mean over actions [score_from, settle) of the predicted signal / E_ref,

predicted from the latent state at rest (``cold``: no dependence on the current observation) with
the robot held at ``g`` (a share ``local`` of the samples Gaussian about the current layout, the
rest uniform: successive searches refine as well as explore), at a time past the switch-on (``max(t, t_steady)``, with ``t_steady`` the
start of the world's steady window), the situation the models are trained on (cold windows
scored after a burn-in). If the best layout beats the current one by more than ``margin``
(relative), it becomes the goal and the robot travels to it with every coordinate at full speed
(0.25 m per action, so the path bends where a coordinate arrives first; the arrival time is that
of the straight line), the environment projecting each step onto the feasible set; the planner
takes over again on arrival (every coordinate within ``tolerance``, metres or metres of radius),
or when the transit stalls against a constraint (no progress for ``stall`` actions; a later
search may pick the same goal again). The ``every`` actions between searches count the planner's
actions, not the transit's. Identical cylinders are interchangeable, so a goal's cylinders are
relabelled to the nearest assignment of the current ones before the transit (the same layout,
the shortest trip; for up to 6 actuated cylinders, by enumeration).

With ``score="rollout"`` the ``rollout_top`` best layouts by that steady score (and the current one)
are scored again by the model's **open-loop rollout of the whole manoeuvre** from the current
observation (warm, not at rest): the transit at full speed to the layout and a hold of ``settle``
actions there, ``J(g) = mean of the predicted signal / E_ref over transit and hold``. A goal far
away then pays for the trip's worse signal, and the warm rollout sees the field as it is now,
which the cold steady score cannot.

With ``adapt=True`` the local share's spread follows the search's success: halved after a search
that takes no goal (down to ``min_spread``), doubled after one that does (up to ``spread``), a
success-driven step rule in the spirit of the (1+1) evolution strategy's (Rechenberg 1973; Kern et
al., Natural Computing 3, 77, 2004), though halving and doubling settle at a success rate of one
half, not the 1/5 rule's one fifth. A fixed 2 m spread per coordinate rarely lands in a valley
0.3-0.7 m wide in 4-8 dimensions; on the validation layouts of docs/experiments/oracle_search the
adaptive spread was level or worse in every cell, so it is off by default.

It is the learned model used as a surrogate of the layout optimization that GBO does on the
T-matrix solution; the MPC planners refine around the goal. It is only as good as the model's
steady response far from the data it was trained near: a model that cannot predict 20 actions at
rest (NODE on R, Fig. 3) picks poor goals.
"""

from __future__ import annotations

import itertools

import numpy as np

from .robot import Robot

__all__ = ["GoalSearch", "SCORES", "task_arguments"]

#: How candidate goals are ranked: the cold steady prediction at rest, or that followed by the warm
#: open-loop rollout of transit plus hold for the best few (see the module docstring).
SCORES = ("steady", "rollout")


def task_arguments(observation) -> dict:
    """The task keyword a planner passes to its model: ``{"task": observation["task"]}`` for the
    observation of a family environment (the (6,) task vector, m: the model predicts for that task),
    ``{}`` otherwise (the model protocol without a task: models that take none keep working)."""
    if isinstance(observation, dict) and observation.get("task") is not None:
        return {"task": observation["task"]}
    return {}


class GoalSearch:
    """State of the goal search of one planner (see the module docstring)."""

    def __init__(
        self,
        samples: int = 256,
        every: int = 10,
        settle: int = 20,
        score_from: int = 10,
        margin: float = 0.05,
        tolerance: float = 0.05,
        stall: int = 3,
        local: float = 0.5,
        spread: float = 0.125,
        score: str = "steady",
        rollout_top: int = 8,
        adapt: bool = False,
        min_spread: float = 0.01,
    ):
        if int(samples) < 1:
            raise ValueError(f"the goal search needs at least 1 sampled layout; got {samples}")
        if int(every) < 1:
            raise ValueError(f"the goal search runs every >= 1 actions; got {every}")
        if not 0 <= int(score_from) < int(settle):
            raise ValueError(
                f"the goal score averages actions [score_from, settle); need 0 <= score_from < settle, "
                f"got {score_from}, {settle}"
            )
        if not (margin >= 0 and tolerance > 0 and int(stall) >= 1):
            raise ValueError(
                f"need margin >= 0, tolerance > 0 m, stall >= 1 action; got {margin}, {tolerance}, {stall}"
            )
        if not (0 <= local <= 1 and spread > 0):
            raise ValueError(
                f"need 0 <= local <= 1 (the share of samples near the current layout) and spread > 0; "
                f"got {local}, {spread}"
            )
        if not isinstance(adapt, (bool, np.bool_)):
            raise ValueError(
                f"adapt is True (halve the local spread after a search that takes no goal) or False; got {adapt!r}"
            )
        if adapt and not (np.isfinite(min_spread) and 0 < min_spread <= spread):
            raise ValueError(
                f"the adaptive spread's floor must lie in (0, spread = {spread}] (shares of the bounds' width); "
                f"got min_spread = {min_spread}"
            )
        if score not in SCORES:
            raise ValueError(f"unknown goal score {score!r}; valid scores are {list(SCORES)}")
        if int(rollout_top) < 1:
            raise ValueError(f"rollout_top must be at least 1 layout; got {rollout_top}")
        self.score, self.rollout_top = score, int(rollout_top)
        self.local, self.initial_spread, self.spread = float(local), float(spread), float(spread)
        self.adapt, self.min_spread = bool(adapt), float(min_spread)
        self.samples, self.every, self.settle, self.score_from = int(samples), int(every), int(settle), int(score_from)
        self.margin, self.tolerance, self.stall = float(margin), float(tolerance), int(stall)
        self.reset()

    def reset(self):
        self.spread = self.initial_spread
        self.goal = None
        self.since_search = None  # actions since the last search (None: never searched)
        self.best_distance, self.stalled = np.inf, 0
        self.searches, self.goals_taken = 0, 0

    # -- the search ------------------------------------------------------------------------------
    def layouts(self, robot: Robot, rng, n: int, near=None) -> np.ndarray:
        """(n', n_state) feasible layouts (rejection; n' <= n if draws run out): uniform in the bounds,
        or with ``near`` a state, Gaussian about it with ``spread`` times the bounds' width per
        coordinate, clipped to the bounds."""
        out, tries = [], 0
        width = robot.upper - robot.lower
        while len(out) < n and tries < 50 * n:
            if near is None:
                draws = rng.uniform(robot.lower, robot.upper, (n, robot.size))
            else:
                draws = np.clip(
                    near + self.spread * width * rng.standard_normal((n, robot.size)), robot.lower, robot.upper
                )
            tries += n
            out += [d for d in draws if robot.is_feasible(d)]
        return np.array(out[:n]).reshape(-1, robot.size)

    def steady_values(
        self, model, observation, states, t0: float, signal: int, reference: float, robot: Robot
    ) -> np.ndarray:
        """(B,) predicted steady signal / E_ref at rest at each of ``states`` (B, n)."""
        t_eval = max(float(t0), float(robot.world.steady_window[0]))
        rest = np.zeros((len(states), self.settle, robot.size))
        pred = model.predict(observation, states, rest, t0=t_eval, cold=True, **task_arguments(observation))
        pred = np.asarray(pred)[:, signal] / reference
        k = pred.shape[-1] // self.settle
        return pred[:, self.score_from * k :].mean(axis=-1)

    def transit_actions(self, robot: Robot, d0, goals) -> np.ndarray:
        """(B, T + settle, n) actions: full speed from ``d0`` to each of ``goals`` (B, n), every
        coordinate stopping on arrival (zeros after), then ``settle`` actions at rest; ``T`` the
        longest trip in actions."""
        goals = np.atleast_2d(goals)
        trips = np.ceil(np.max(np.abs(goals - d0), axis=1) / robot.max_step - 1e-9).astype(int)
        steps = int(trips.max(initial=0)) + self.settle
        out = np.zeros((len(goals), steps, robot.size))
        d = np.broadcast_to(np.asarray(d0, float), goals.shape).copy()
        for s in range(int(trips.max(initial=0))):
            a = np.clip((goals - d) / robot.interval, -robot.max_rate, robot.max_rate)
            out[:, s] = a
            d = d + a * robot.interval
        return out

    def rollout_values(
        self, model, observation, d0, goals, t0: float, signal: int, reference: float, robot: Robot
    ) -> np.ndarray:
        """(B,) mean predicted signal / E_ref over the transit to each goal and the hold there, by
        the model's warm open-loop rollout from the current observation."""
        actions = self.transit_actions(robot, d0, goals)
        states = np.broadcast_to(np.asarray(d0, float), (len(goals), robot.size))
        pred = model.predict(observation, states, actions, t0=float(t0), **task_arguments(observation))
        pred = np.asarray(pred)[:, signal] / reference
        return pred.mean(axis=-1)

    def relabel(self, robot: Robot, d0, goal) -> np.ndarray:
        """``goal`` with its cylinders reassigned to the current ones by least squared travel."""
        cfg = robot.config
        if cfg.actuates == "radii" or cfg.n_actuated < 2 or cfg.n_actuated > 6:
            return goal
        c_now, r_now = cfg.split_state(d0)
        c_goal, r_goal = cfg.split_state(goal)
        feats_now = np.column_stack([c_now, r_now])
        feats_goal = np.column_stack([c_goal, r_goal])
        best = min(
            itertools.permutations(range(cfg.n_actuated)),
            key=lambda p: float(((feats_goal[list(p)] - feats_now) ** 2).sum()),
        )
        c, r = c_goal[list(best)], r_goal[list(best)]
        return np.concatenate([c.ravel(), r]) if cfg.actuates == "centers+radii" else c.ravel()

    # -- one action ------------------------------------------------------------------------------
    def action(self, model, task, robot: Robot, rng, reference: float, observation, d0, t0: float):
        """The transit action towards the goal (n,) m/s, or None when the planner should act.

        Args:
            model: the planner's model (``predict(..., cold=True)``); task: its :class:`control.Task`;
            robot: the :class:`control.Robot`; rng: the planner's generator (the sampled layouts);
            reference: the energy (Pa^2 m^2) the predictions are divided by.
            observation, d0, t0: the current observation, robot state (n,) m and time (s).
        """
        rb = robot
        if self.goal is not None:
            distance = float(np.max(np.abs(self.goal - d0)))
            if distance <= self.tolerance:
                self.goal = None  # arrived: the planner refines from here
            else:
                self.stalled = 0 if distance < self.best_distance - 1e-3 else self.stalled + 1
                self.best_distance = min(self.best_distance, distance)
                if self.stalled >= self.stall:
                    self.goal = None  # blocked by a constraint: give the planner back the robot
                else:
                    return self._toward_goal(rb, d0)
        if self.since_search is not None and self.since_search < self.every:
            self.since_search += 1
            return None
        self.since_search = 1
        self.searches += 1
        goal = self._search(model, task, rb, rng, reference, observation, d0, t0, self.score)
        if goal is None:
            return None
        self.goal = self.relabel(rb, d0, goal)
        self.goals_taken += 1
        self.best_distance, self.stalled = float(np.max(np.abs(self.goal - d0))), 0
        return self._toward_goal(rb, d0)

    @staticmethod
    def checked_searches(searches) -> int:
        """``searches`` as an int if it is a whole number >= 0 (the length of a :meth:`path`);
        otherwise a ValueError."""
        try:
            whole = float(searches) == int(searches) and int(searches) >= 0
        except (TypeError, ValueError, OverflowError):  # not a number, NaN or infinite
            whole = False
        if not whole:
            raise ValueError(f"a path takes a whole number of searches >= 0; got {searches!r}")
        return int(searches)

    def path(self, model, task, robot: Robot, rng, reference: float, d0, searches: int, task_vector=None) -> np.ndarray:
        """(m + 1, n) the layouts a run of ``searches`` searches moves through on the model alone:
        ``d0`` and each goal taken, the robot placed on it at once (no transit, no planner between
        searches, no environment). Scored by the steady prediction at rest (``score="steady"``), so
        no observation is needed. On the shipped quick models from test layouts 0-2 the T-matrix value
        of its last layout over the GBO optimum's is 0.76-1.27x MPC's outcome per cell and model (P4
        the farthest) and orders the cells as MPC does, though not the models within a
        cell (docs/experiments/goal_search); the data policy of an active round travels through it.
        ``task_vector``: the (6,) task (m) a task-conditioned model predicts for (a family task), or None."""
        searches = self.checked_searches(searches)
        obs = {"image": np.zeros((1, 1, 1), np.float32)}  # a cold prediction does not read it
        if task_vector is not None:
            obs["task"] = np.asarray(task_vector, dtype=float)
        d = np.asarray(d0, float)
        out = [d]
        for _ in range(searches):
            goal = self._search(model, task, robot, rng, reference, obs, d, 0.0, "steady")
            if goal is not None:
                d = goal
                out.append(d)
        return np.array(out)

    def _search(self, model, task, rb: Robot, rng, reference, observation, d0, t0, score):
        """The best sampled layout if it beats ``d0`` by the margin, else None (one search); with
        ``adapt``, the local spread halves after a search that takes no goal (down to ``min_spread``)
        and doubles after one that takes a goal (up to its initial value)."""
        goal = self._best_sample(model, task, rb, rng, reference, observation, d0, t0, score)
        if self.adapt:
            factor = 2.0 if goal is not None else 0.5
            self.spread = float(np.clip(self.spread * factor, self.min_spread, self.initial_spread))
        return goal

    def _best_sample(self, model, task, rb: Robot, rng, reference, observation, d0, t0, score):
        n_local = int(round(self.local * self.samples))
        cand = np.vstack(
            [
                d0[None],
                self.layouts(rb, rng, self.samples - n_local),
                self.layouts(rb, rng, n_local, near=d0),
            ]
        )
        values = self.steady_values(model, observation, cand, t0, task.channel, reference, rb)
        values = task.objective(values)  # lower is better
        values = np.where(np.isfinite(values), values, np.inf)  # a non-finite prediction is never a goal
        if score == "rollout":  # the best few and the current layout, scored by their manoeuvre
            top = np.argsort(values[1:])[: self.rollout_top] + 1
            keep = np.concatenate([[0], top[np.isfinite(values[top])]])
            goals = np.array([self.relabel(rb, d0, cand[i]) if i else cand[0] for i in keep])
            rolled = task.objective(self.rollout_values(model, observation, d0, goals, t0, task.channel, reference, rb))
            values = np.full(len(cand), np.inf)
            values[keep] = np.where(np.isfinite(rolled), rolled, np.inf)
        best = int(np.argmin(values))
        if best == 0 or not np.isfinite(values[0]) or values[best] > values[0] - self.margin * abs(values[0]):
            return None
        return cand[best]

    def _toward_goal(self, rb: Robot, d0) -> np.ndarray:
        """The transit action: every coordinate at full speed towards the goal, none past it."""
        return rb.full_speed_toward(d0, self.goal)
