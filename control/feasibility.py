"""Projection of a commanded action onto the feasible set: a small convex program (cvxpy).

Over one interval the state moves by ``delta = a * interval`` along a straight line. The closest
feasible displacement solves

    min ||delta - delta_cmd||^2   s.t.   |delta_i| <= max_step,  lower <= d + delta <= upper,
                                         g(d) + G(d) delta >= 0,

with ``g``, ``G`` the pair-gap and source-clearance constraints of :class:`control.robot.Robot`
linearized at the current state. The linearization is conservative: ``|x| >= n . x`` for the unit
vector ``n = x0 / |x0|``, so a displacement that satisfies the linear rows keeps the true gaps;
and since the rows are exact at ``delta = 0`` and linear along the straight path, **the whole path**
stays feasible, not only its end. A layout can therefore never become infeasible. It is exact as
the step shrinks (one interval moves at most 0.25 m per coordinate).

The QP is parametrized once (DPP) and solved by OSQP, warm-started from the previous solution and
polished; a final check against the linear rows scales the result towards ``delta = 0`` (always
feasible) should solver tolerance leave a violation.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

from .robot import Robot

__all__ = ["ActionProjector"]


class ActionProjector:
    """``project(state, action) -> (feasible action, projected?)`` for one configuration.

    Args:
        robot: the configuration's :class:`Robot` (or a configuration / its name).
        solver: a cvxpy QP solver name (default ``"OSQP"``; ``"CLARABEL"`` also works).
        tol: relative change of the action below which it counts as not projected.
    """

    def __init__(self, robot, solver: str = "OSQP", tol: float = 1e-6):
        self.robot = robot if isinstance(robot, Robot) else Robot(robot)
        self.solver, self.tol = solver, tol
        n = self.robot.size
        k = len(self.robot.constraints(np.clip(np.zeros(n), self.robot.lower, self.robot.upper))[0])
        self._target = cp.Parameter(n)
        self._lo = cp.Parameter(n)
        self._hi = cp.Parameter(n)
        self._g = cp.Parameter(k)
        self._jac = cp.Parameter((k, n))
        self._delta = cp.Variable(n)
        cons = [self._delta >= self._lo, self._delta <= self._hi, self._jac @ self._delta + self._g >= 0]
        self._problem = cp.Problem(cp.Minimize(cp.sum_squares(self._delta - self._target)), cons)
        self.solves = 0

    def _rows_ok(self, g, jac, lo, hi, delta, slack=1e-12):
        return (delta >= lo - slack).all() and (delta <= hi + slack).all() and (jac @ delta + g >= -slack).all()

    def project(self, state, action) -> tuple[np.ndarray, bool]:
        """The feasible action (n,) m/s closest to ``action`` from ``state``, and whether it differs."""
        rb = self.robot
        d = np.asarray(state, float)
        a = np.asarray(action, float)
        step = rb.interval
        lo = np.maximum(-rb.max_step, rb.lower - d)
        hi = np.minimum(rb.max_step, rb.upper - d)
        g, jac = rb.constraints(d)
        target = a * step
        if self._rows_ok(g, jac, lo, hi, target, slack=0.0):
            return a.copy(), False
        self._target.value, self._lo.value, self._hi.value = target, lo, hi
        self._g.value, self._jac.value = g - 1e-9, jac
        kwargs = (
            dict(warm_start=True, polishing=True, eps_abs=1e-9, eps_rel=1e-9, max_iter=50000)
            if self.solver == "OSQP"
            else {}
        )
        try:
            with warnings.catch_warnings():  # accuracy is checked below, against the rows themselves
                warnings.simplefilter("ignore")
                self._problem.solve(solver=self.solver, **kwargs)
            delta = self._delta.value
        except cp.error.SolverError:
            delta = None
        self.solves += 1
        if delta is None or not np.isfinite(delta).all():
            delta = np.zeros_like(target)  # standing still is always feasible
        delta = np.clip(delta, lo, hi)
        if not self._rows_ok(g, jac, lo, hi, delta):
            s_lo, s_hi = 0.0, 1.0  # largest s with s * delta feasible (s = 0 is)
            for _ in range(60):
                s = 0.5 * (s_lo + s_hi)
                s_lo, s_hi = (s, s_hi) if self._rows_ok(g, jac, lo, hi, s * delta) else (s_lo, s)
            delta = s_lo * delta
        out = delta / step
        changed = np.linalg.norm(out - a) > self.tol * max(1.0, np.linalg.norm(a))
        return out, bool(changed)
