"""GBO: gradient-based optimization of a static layout on the T-matrix solution (the ground truth).

The objective is the steady-state metric of the task: the time-mean scattered energy
``J(d) = (1/2) integral |P_sc|^2 dA`` over the fluid part of Omega (suppress, minimized) or of the
focus quadrant (focus, maximized), evaluated by Green's identity on the region's boundary with its
exact gradient (:func:`scatter.region_energy`: converged to ~1e-13 on refinement, 1e-8 against
finite differences), pulled back to the robot state. Constraints are the box bounds of the state and
the pair gaps and source clearance of docs/scenarios.md with their analytic Jacobians
(:class:`control.robot.Robot`).

The optimizer is scatter's design optimizer (:func:`scatter.design.optimize_design`): GBO is one
client of it, with the robot as the design (its state, bounds and constraint rows). Solver: scipy's
SLSQP. The problems are small (2-18 parameters, <= 190 smooth inequality rows),
each evaluation is cheap (one LU and one adjoint solve), and SLSQP's quasi-Newton SQP handles the
nonlinear gap constraints directly with active-set steps, which a sequential convex program would
re-linearize every iteration at more cost. The landscape is multimodal (interference), so the study
multi-starts from the 12 seeded layouts. Constraints are tightened by 1e-7 m so the returned layout
is strictly feasible; the best feasible iterate is kept should the last one not be.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

import scatter
from scatter.design import DesignObjective, Objective, RegionEnergy, optimize_design

from .robot import Robot
from .tasks import get_task

__all__ = ["GBOResult", "LayoutObjective", "optimize_layout", "optimize_layouts"]


class LayoutObjective(DesignObjective):
    """``J(d)`` of a task and its gradient with respect to the robot state, memoized per state: the
    design objective (:class:`scatter.design.DesignObjective`) of the task's region energy at the
    world's frequency and line source, over the robot's layout. Outside the solvable set (an SQP line
    search may probe there) ``J`` is extended continuously from the last solvable point ``p`` on the
    segment towards ``d``, penalized against the task: ``J(p) - sense * rho |d - p|^2`` with
    ``rho = 10 |J(p)|`` per m^2, so the optimizer is pushed back without ever overlapping cylinders."""

    def __init__(self, robot: Robot, task):
        self.robot, self.task = robot, get_task(task)
        self.world = robot.world
        objective = Objective(
            RegionEnergy(self.task.region(self.world)),
            self.world.line_source(),
            self.world.medium,
            [self.world.frequency],
        )
        super().__init__(robot, objective, self.task.sense)

    def solve(self, d):
        return scatter.solve(self.robot.cylinders(d), self.world.line_source(), self.world.frequency, self.world.medium)

    def value(self, d) -> float:
        return float(scatter.region_energy(self.solve(d), self.task.region(self.world)))


@dataclass
class GBOResult:
    """One GBO run.

    Attributes:
        config, task, seed: what was optimized, from which seeded start.
        initial_state, state: robot states (n,) before and after.
        cylinders: the optimal layout (:class:`scatter.Cylinders`).
        metric, initial_metric: the T-matrix steady-state metric (Pa^2 m^2) at the optimum and the start.
        tscs: total scattering cross-section of the optimum, m.
        record: per iteration ``iteration, metric, violation`` (largest constraint violation, m).
        success, message, evaluations, wall_s: the optimizer's report.
    """

    config: str
    task: str
    seed: int
    initial_state: np.ndarray
    state: np.ndarray
    cylinders: object
    metric: float
    initial_metric: float
    tscs: float
    record: pd.DataFrame
    success: bool
    message: str
    evaluations: int
    wall_s: float
    extra: dict = field(default_factory=dict)

    def row(self) -> dict:
        """The tidy record (``method = "gbo"``)."""
        return {
            "config": self.config,
            "task": self.task,
            "method": "gbo",
            "seed": self.seed,
            "metric": self.metric,
            "initial_metric": self.initial_metric,
            "tscs": self.tscs,
            "evaluations": self.evaluations,
            "iterations": len(self.record) - 1,
            "success": self.success,
            "wall_s": self.wall_s,
            "state": " ".join(repr(float(v)) for v in self.state),
        }


def optimize_layout(
    config, task, initial=None, seed: int = 0, *, max_iter: int = 200, ftol: float = 1e-9, stream: str = "test"
) -> GBOResult:
    """Optimize the static layout of ``config`` for ``task`` from ``initial`` (a robot state) or
    from layout ``seed`` of the layout ``stream``.

    Returns:
        a :class:`GBOResult` with the optimal layout, its T-matrix metric and the optimizer's record.
    """
    start = time.perf_counter()
    robot = Robot(config)
    task = get_task(task)
    cfg = robot.config
    if initial is None:
        d0 = cfg.initial_state(int(seed), stream)
    else:
        d0 = np.array(initial, dtype=float)
        bad = cfg.violations(d0)
        if bad:
            raise ValueError(f"the initial layout is infeasible for {cfg.name}: " + "; ".join(bad))
    objective = LayoutObjective(robot, task)
    res = optimize_design(robot, objective, task.sense, x0=d0, method="SLSQP", max_iter=max_iter, ftol=ftol)
    d, value = res.x, res.value
    sol = objective.solve(d)
    return GBOResult(
        config=cfg.name,
        task=task.name,
        seed=int(seed),
        initial_state=d0,
        state=d,
        cylinders=robot.cylinders(d),
        metric=float(value),
        initial_metric=res.initial_value,
        tscs=float(sol.tscs()),
        record=res.record.rename(columns={"value": "metric"}),
        success=res.success,
        message=res.message,
        evaluations=res.evaluations,
        wall_s=time.perf_counter() - start,
    )


def optimize_layouts(config, task, seeds=range(12), n_jobs: int = 1, **options) -> list[GBOResult]:
    """Multi-start GBO: one :func:`optimize_layout` per seeded start (layouts ``seeds`` of the stream
    ``options.get("stream", "test")``; in parallel with joblib when ``n_jobs`` > 1)."""
    seeds = [int(s) for s in seeds]
    if n_jobs == 1:
        return [optimize_layout(config, task, seed=s, **options) for s in seeds]
    from joblib import Parallel, delayed

    return Parallel(n_jobs=n_jobs)(delayed(optimize_layout)(config, task, seed=s, **options) for s in seeds)
