"""The oracle: the exact steady landscape (T-matrix) in the planners' model protocol, a diagnostic.

A planner (:class:`control.RandomShootingMPC`, :class:`control.GoalSearch`) run on this "model"
instead of a learned one measures the **planner's own ceiling**: what it reaches when every
prediction is the truth's steady value. It learned nothing and is never a method of a comparison,
only a labelled column beside them (docs/scenarios.md, "Protocol of the comparison table").

Prediction, quasi-static: the signal during action ``tau`` of a sequence is the steady time mean of
the layout reached at its end,

    E_sc(d) = (1/2) integral over the fluid part of Omega of |P_sc(x; d)|^2 dA,

and ``E_focus`` the same over the focus quadrant (:func:`scatter.region_energy` on the T-matrix
solution, docs/scenarios.md, "Energies"): one sample per action (``K = 1``), no transient (the
field settles within about 20 actions of a move, docs/control.md), for a cold and a warm start alike.
A layout that breaks a bound, a gap or the source clearance has no solution here and is predicted
``inf`` (never a goal, never a plan). Values are memoized per state (exact bytes of the float64
state), since a goal search and a receding horizon revisit the current layout.
"""

from __future__ import annotations

import numpy as np

from .robot import Robot
from .tasks import TASKS

__all__ = ["SteadyOracle"]


class SteadyOracle:
    """The exact steady ``(E_sc, E_focus)`` of a configuration's layouts (see the module docstring).

    Args:
        config: configuration name or object (any of :data:`control.scenarios.CONFIGURATIONS`).
        reference_energy: the energy (Pa^2 m^2) planners divide predictions by; default the mean
            steady ``E_sc`` of ``reference_layouts`` layouts of the training stream (seed 0), the
            scale a model's normalization takes from uniform data (``learning.Normalization``).
        reference_layouts: how many layouts set the default reference (>= 1).
    """

    name = "oracle"

    def __init__(self, config, reference_energy: float | None = None, reference_layouts: int = 16):
        self.robot = config if isinstance(config, Robot) else Robot(config)
        self.config = self.robot.config
        from .gbo import LayoutObjective

        self._objective = LayoutObjective(self.robot, "suppress")
        self._regions = [TASKS[name].region(self.robot.world) for name in ("suppress", "focus")]
        self._memo: dict[bytes, np.ndarray] = {}
        self.solves = 0
        if reference_energy is None:
            if (
                isinstance(reference_layouts, bool)
                or int(reference_layouts) != reference_layouts
                or reference_layouts < 1
            ):
                raise ValueError(f"reference_layouts must be a whole number >= 1; got {reference_layouts!r}")
            states = [self.config.initial_state(i, "train") for i in range(int(reference_layouts))]
            reference_energy = float(np.mean(self.steady(np.array(states))[:, 0]))
        if not (np.isfinite(reference_energy) and reference_energy > 0):
            raise ValueError(f"the reference energy must be finite and > 0 Pa^2 m^2; got {reference_energy}")
        self.reference_energy = float(reference_energy)

    def steady(self, states) -> np.ndarray:
        """(B, 2) the steady ``E_sc, E_focus`` (Pa^2 m^2) of each of ``states`` (B, n) m; ``inf`` where
        a layout is infeasible."""
        import scatter

        d = np.atleast_2d(np.asarray(states, dtype=float))
        if d.shape[-1] != self.robot.size:
            raise ValueError(f"states of {self.config.name} have {self.robot.size} components; got shape {d.shape}")
        out = np.empty((len(d), 2))
        for i, s in enumerate(d):
            key = s.tobytes()
            if key not in self._memo:
                if not self.robot.is_feasible(s):
                    self._memo[key] = np.full(2, np.inf)
                else:
                    sol = self._objective.solve(s)
                    self._memo[key] = np.array([float(scatter.region_energy(sol, r)) for r in self._regions])
                    self.solves += 1
            out[i] = self._memo[key]
        return out

    def predict(self, observation, robot_state, actions, t0: float = 0.0, cold: bool = False) -> np.ndarray:
        """(B, 2, H) the steady signals of the layouts reached after each of the ``actions``
        (B, H, n) or (H, n) m/s from ``robot_state`` (n,) or (B, n) m; the observation, the time and
        ``cold`` are not read (the model protocol of :mod:`control.mpc`)."""
        a = np.asarray(actions, dtype=float)
        a = a[None] if a.ndim == 2 else a
        d0 = np.asarray(robot_state, dtype=float)
        d0 = np.broadcast_to(d0 if d0.ndim == 2 else d0[None], (len(a), a.shape[-1]))
        states = d0[:, None] + self.robot.interval * np.cumsum(a, axis=1)  # (B, H, n)
        values = self.steady(states.reshape(-1, states.shape[-1])).reshape(len(a), a.shape[1], 2)
        return np.moveaxis(values, -1, 1)
