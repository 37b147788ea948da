"""Model predictive control over any model that predicts the task signals.

Model protocol (``control`` never imports ``learning``): ``model.predict(observation, robot_state,
actions (B, H, n) m/s, t0 s) -> (B, 2, H K)`` numpy signals ``E_sc, E_focus`` in Pa^2 m^2 at each of
the K FDTD steps per action; for the gradient planner also ``model.predict_torch(...)`` returning a
differentiable torch tensor; optionally ``model.reference_energy`` (Pa^2 m^2) to normalize costs.
When the observation carries the task (a family environment's ``observation["task"]``, the (6,)
vector of :meth:`control.families.TaskSpec.vector`, m), the planners and the goal search pass it as
``task=`` to both (:func:`control.goal.task_arguments`); otherwise they pass no task.

Cost of a candidate sequence (paper Eq. 12, :meth:`control.Task.mpc_cost`) on normalized units,
signals over ``E_ref`` and actions over the largest rate ``a_max`` (250 m/s), time in actions:

    suppress:  sum_k (E_sc,k / E_ref)^2 / K  +  beta sum_tau ||a_tau / a_max||^2 / n
    focus:    -sum_k (E_focus,k / E_ref) / K +  beta sum_tau ||a_tau / a_max||^2 / n

(``energy="linear"`` or ``"log"`` puts ``E_sc,k / E_ref`` or its logarithm in place of the square,
:data:`control.tasks.ENERGY_COSTS`: the square leaves a dead zone below about 0.06 E_ref where no
candidate's energy gain pays for its motion), so ``beta`` is the cost of holding every component at
full speed for one action, against one action's worth of normalized energy: the default 0.05 makes needless full-speed motion cost about
5 % of a typical action's energy term, enough to break ties towards stillness without stopping
the search. Receding horizon: the first action of the best sequence is executed, the rest shifted
to warm-start the next plan. Candidates are kept within the state bounds, and a candidate whose
states along the sequence break a pair gap or the source clearance is scored as infeasible (an
infinite cost): the models were never shown such layouts (the data holds projected, feasible
states), so their predictions there are guesses the planner must not act on. Standing still is
always a candidate and feasible wherever the robot is.

``tail`` (default 0): the prediction, and the energy term, run ``tail`` actions past the horizon
with the robot at rest at the sequence's last state, a terminal cost: the scattered field takes
about one domain crossing (30 m / 1531 m/s = 20 ms = 20 actions) to settle after a move, so a
few-action horizon alone sees little of a move's effect.

``goals`` (default None): a :class:`control.GoalSearch` (or its keyword arguments as a dict) for
long-range moves: the model's steady response at sampled layouts picks a goal the robot travels
to before the planner refines (see :mod:`control.goal`); it needs ``model.predict(..., cold=True)``
and a batch of robot states.
"""

from __future__ import annotations

import numpy as np

from .goal import GoalSearch, task_arguments
from .robot import Robot
from .scenarios import check_stream, stream_rng
from .tasks import get_task

__all__ = ["RandomShootingMPC", "GradientMPC"]


class _MPCBase:
    def __init__(
        self,
        model,
        task,
        robot,
        horizon: int = 5,
        beta: float = 0.05,
        seed: int = 0,
        name: str = "mpc",
        tail: int = 0,
        goals=None,
        stream: str = "test",
        energy: str = "square",
    ):
        from .tasks import ENERGY_COSTS

        if energy not in ENERGY_COSTS:
            raise ValueError(f"unknown energy cost {energy!r}; valid energy costs are {list(ENERGY_COSTS)}")
        self.energy = energy
        if int(horizon) < 1:
            raise ValueError(f"the MPC horizon must be at least 1 action; got {horizon}")
        if int(tail) < 0:
            raise ValueError(f"the MPC tail must be >= 0 actions; got {tail}")
        if not (np.isfinite(beta) and beta >= 0):
            raise ValueError(f"the action penalty beta must be finite and >= 0; got {beta}")
        self.tail = int(tail)
        self.model, self.task = model, get_task(task)
        self.robot = robot if isinstance(robot, Robot) else Robot(robot)
        self.horizon, self.beta, self.seed, self.name = int(horizon), float(beta), int(seed), name
        self.reference = float(getattr(model, "reference_energy", 1.0))
        self.signal = self.task.channel
        self.plan = None
        self.stream = check_stream(stream)
        self.rng = stream_rng("planner", self.stream, self.seed, 0)
        if goals is not None and not isinstance(goals, (dict, GoalSearch)):
            raise ValueError(f"goals must be None, a control.GoalSearch or a dict of its options; got {goals!r}")
        self.goals = GoalSearch(**goals) if isinstance(goals, dict) else goals  # one search per planner

    def reset(self, run: int = 0):
        self.plan = None
        self.rng = stream_rng("planner", self.stream, self.seed, int(run))
        if self.goals is not None:
            self.goals.reset()

    def _goal_action(self, observation, d0, t0):
        """The goal search's transit action, or None (the planner acts)."""
        if self.goals is None:
            return None
        a = self.goals.action(self.model, self.task, self.robot, self.rng, self.reference, observation, d0, t0)
        if a is not None:
            self.plan = None  # the warm start no longer fits where the robot is going
        return a

    def _clip_to_bounds(self, d0, actions):
        """Clip (B, H, n) actions so that every state along each sequence stays within the bounds."""
        rb = self.robot
        out = np.clip(actions, -rb.max_rate, rb.max_rate)
        d = np.broadcast_to(d0, out[:, 0].shape).copy()
        for t in range(out.shape[1]):
            nxt = np.clip(d + out[:, t] * rb.interval, rb.lower, rb.upper)
            out[:, t] = (nxt - d) / rb.interval
            d = nxt
        return out

    def feasible_steps(self, d0, actions) -> np.ndarray:
        """(..., H) whether each state along the (..., H, n) sequences from ``d0`` is feasible."""
        return self.robot.feasible_many(d0 + self.robot.interval * np.cumsum(actions, axis=-2))

    def feasible(self, d0, actions) -> np.ndarray:
        """(B,) whether every state along each of the (B, H, n) sequences from ``d0`` is feasible."""
        return self.feasible_steps(d0, actions).all(axis=1)

    def _extended(self, actions):
        """The actions followed by ``tail`` actions at rest (numpy or torch)."""
        if not self.tail:
            return actions
        shape = actions.shape[:-2] + (self.tail, actions.shape[-1])
        try:
            import torch

            if isinstance(actions, torch.Tensor):
                return torch.cat([actions, actions.new_zeros(shape)], dim=-2)
        except ImportError:  # pragma: no cover
            pass
        return np.concatenate([actions, np.zeros(shape)], axis=-2)

    def _costs(self, signals, actions):
        """Cost of (B, H, n) ``actions`` given the predicted (B, 2, (H + tail) K) signals."""
        pred = signals[:, self.signal] / self.reference
        k = pred.shape[-1] / (actions.shape[-2] + self.tail)
        return self.task.mpc_cost(
            pred, actions / self.robot.max_rate / np.sqrt(actions.shape[-1]), self.beta, 1.0 / k, 1.0, self.energy
        )

    def _descend(self, observation, d0, t0, start, iterations: int, lr: float) -> np.ndarray:
        """Adam on the (H, n) action sequence ``start`` through ``model.predict_torch``, on actions
        over ``a_max``, projected onto the action box and the state bounds after every step."""
        import torch

        rb = self.robot
        x = torch.tensor(start / rb.max_rate, dtype=torch.float32, requires_grad=True)  # normalized
        opt = torch.optim.Adam([x], lr=lr)
        for _ in range(iterations):
            acts = x * rb.max_rate
            signals = self.model.predict_torch(
                observation, d0, self._extended(acts[None]), t0=t0, **task_arguments(observation)
            )
            cost = self._costs(signals, acts[None])
            opt.zero_grad()
            cost.sum().backward()
            opt.step()
            with torch.no_grad():
                clipped = self._clip_to_bounds(d0, (x.detach().numpy() * rb.max_rate)[None])[0]
                x.copy_(torch.as_tensor(clipped / rb.max_rate, dtype=torch.float32))
        return x.detach().numpy() * rb.max_rate

    def _warm(self):
        n = self.robot.size
        if self.plan is None:
            return np.zeros((self.horizon, n))
        return np.concatenate([self.plan[1:], self.plan[-1:]], axis=0)


class RandomShootingMPC(_MPCBase):
    """Random shooting (paper Sec. III-C): ``candidates`` sequences, two of them the warm start
    (the shifted previous plan) and standing still, the rest uniform in the action box; the cheapest
    predicted sequence wins.

    ``refine`` (default 0: none): that many Adam steps (``refine_lr``, on actions over ``a_max``)
    through the differentiable model (``model.predict_torch``, through the AEM's latent wave
    equation) starting from the winner, projected as :class:`GradientMPC` projects; the refined
    sequence replaces the winner only if it is feasible and its predicted cost (the same
    ``model.predict`` that scored the candidates) is lower.
    """

    def __init__(
        self,
        model,
        task,
        robot,
        horizon: int = 5,
        candidates: int = 256,
        beta: float = 0.05,
        seed: int = 0,
        name: str = "mpc",
        tail: int = 0,
        goals=None,
        stream: str = "test",
        refine: int = 0,
        refine_lr: float = 0.05,
        energy: str = "square",
    ):
        super().__init__(model, task, robot, horizon, beta, seed, name, tail, goals, stream, energy)
        if int(candidates) < 2:
            raise ValueError(
                f"random shooting needs at least 2 candidates (the warm start and standing still); got {candidates}"
            )
        if (
            isinstance(refine, bool)
            or not isinstance(refine, (int, np.integer))
            or refine < 0
            or not (np.isfinite(refine_lr) and refine_lr > 0)
        ):
            raise ValueError(
                f"the refinement needs an integer refine >= 0 of Adam steps and a finite refine_lr > 0; got "
                f"{refine!r}, {refine_lr!r}"
            )
        self.candidates = int(candidates)
        self.refine, self.refine_lr = int(refine), float(refine_lr)
        self.refined = 0  # plans the refinement improved (of the acts that refined)

    def reset(self, run: int = 0):
        super().reset(run)
        self.refined = 0

    def act(self, observation, info=None) -> np.ndarray:
        rb = self.robot
        d0 = np.asarray(observation["state"], float)
        t0 = float((info or {}).get("time", 0.0))
        transit = self._goal_action(observation, d0, t0)
        if transit is not None:
            return transit
        cand = self.rng.uniform(-rb.max_rate, rb.max_rate, (self.candidates, self.horizon, rb.size))
        cand[0] = self._warm()
        cand[1] = 0.0
        cand = self._clip_to_bounds(d0, cand)
        pred = self.model.predict(observation, d0, self._extended(cand), t0=t0, **task_arguments(observation))
        costs = self._costs(pred, cand)
        costs = np.where(self.feasible(d0, cand), costs, np.inf)
        costs[1] = costs[1] if np.isfinite(costs[1]) else np.finfo(float).max  # standing still: the fallback
        best = int(np.argmin(costs))
        self.plan = cand[best]
        self.last_cost = float(costs[best])
        if self.refine and np.isfinite(self.last_cost):
            self._refine(observation, d0, t0)
        return self.plan[0].copy()

    def _refine(self, observation, d0, t0) -> None:
        plan = self._descend(observation, d0, t0, self.plan, self.refine, self.refine_lr)
        # projected again in double precision: Adam's float32 leaves states on a bound ~1e-8 outside it
        plan = self._clip_to_bounds(d0, plan[None].astype(float))[0]
        if not self.feasible(d0, plan[None])[0]:
            return
        pred = self.model.predict(observation, d0, self._extended(plan[None]), t0=t0, **task_arguments(observation))
        cost = float(self._costs(pred, plan[None])[0])
        if cost < self.last_cost:
            self.plan, self.last_cost = plan, cost
            self.refined += 1


class GradientMPC(_MPCBase):
    """Gradient planner: Adam on the action sequence through the differentiable model, projected
    onto the action box and the state bounds after every step, warm-started from the shifted plan."""

    def __init__(
        self,
        model,
        task,
        robot,
        horizon: int = 5,
        iterations: int = 20,
        lr: float = 0.1,
        beta: float = 0.05,
        seed: int = 0,
        name: str = "mpc_grad",
        tail: int = 0,
        goals=None,
        stream: str = "test",
        energy: str = "square",
    ):
        super().__init__(model, task, robot, horizon, beta, seed, name, tail, goals, stream, energy)
        if int(iterations) < 1 or not lr > 0:
            raise ValueError(f"the gradient planner needs iterations >= 1 and lr > 0; got {iterations}, {lr}")
        self.iterations, self.lr = int(iterations), float(lr)

    def act(self, observation, info=None) -> np.ndarray:
        d0 = np.asarray(observation["state"], float)
        t0 = float((info or {}).get("time", 0.0))
        transit = self._goal_action(observation, d0, t0)
        if transit is not None:
            return transit
        self.plan = self._descend(observation, d0, t0, self._warm(), self.iterations, self.lr)
        # the box projection keeps the bounds, not the gaps: the plan stops before its first infeasible state
        ok = self.feasible_steps(d0, self.plan)
        if not ok.all():
            self.plan[int(np.argmin(ok)) :] = 0.0
        return self.plan[0].copy()
