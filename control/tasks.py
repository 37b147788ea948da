"""The two tasks of docs/scenarios.md, in a registry: which signal each controls, its reward, its
steady-state metric, its MPC cost and the region of its layout objective.

- ``suppress``: minimize ``E_sc`` (the scattered energy over the fluid part of Omega);
- ``focus``: maximize ``E_focus`` (the same over the focus quadrant ``Q = {x > 0, y > 0}``).

Signals are in Pa^2 m^2 (the incident amplitude is 1 Pa at the origin).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scatter.region import Rectangle

__all__ = ["Task", "TASKS", "get_task", "ENERGY_COSTS"]

#: How a suppression cost weighs the predicted energy ``T`` (normalized by ``E_ref``): ``square``
#: ``T^2`` (paper Eq. 12, sigma* = 0), ``linear`` ``T`` or ``log`` ``log T``. The square makes the
#: differences between low energies tiny: below about 0.06 E_ref no random-shooting candidate pays for
#: its motion (docs/control.md); ``log`` is scale-free, ``linear`` in between. Focus is always linear.
ENERGY_COSTS = ("square", "linear", "log")
#: The floor (normalized energy) under ``log``: a learned model may predict zero or less.
_LOG_FLOOR = 1e-6


@dataclass(frozen=True)
class Task:
    """A control task.

    Attributes:
        name: registry key.
        signal: the energy it controls, ``"scattered"`` (E_sc) or ``"focus"`` (E_focus).
        sense: ``-1`` to minimize the signal, ``+1`` to maximize it.
        description: one line for reports.
        column: the signal's name in the environment's info, the datasets and the run tables
            (``"E_sc"`` or ``"E_focus"``).
        channel: its index among a model's predicted signals ``(E_sc, E_focus)``.
        region_name: the :class:`control.scenarios.World` property naming its region.
    """

    name: str
    signal: str
    sense: int
    description: str
    column: str
    channel: int
    region_name: str

    def __post_init__(self):
        if self.sense not in (-1, 1):
            raise ValueError(f"task {self.name}: sense must be -1 (minimize) or +1 (maximize); got {self.sense}")
        if self.channel not in (0, 1) or self.column not in ("E_sc", "E_focus"):
            raise ValueError(
                f"task {self.name}: channel must be 0 (E_sc) or 1 (E_focus) and column its name; got "
                f"{self.channel}, {self.column!r}"
            )

    def region(self, world) -> Rectangle:
        """The rectangle of ``world`` whose fluid part the signal integrates over."""
        return getattr(world, self.region_name)

    def reward(self, signal) -> float:
        """Reward of one action interval: ``sense`` times the interval mean of the signal (Pa^2 m^2)."""
        return float(self.sense * np.mean(signal))

    def metric(self, times, signal, window) -> float:
        """Steady-state metric of a run: the mean of the signal over ``window`` = (t0, t1) s (the
        world's ``steady_window``, docs/scenarios.md: 0.10-0.20 s), in Pa^2 m^2."""
        t, s = np.asarray(times), np.asarray(signal)
        sel = (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12)
        if not sel.any():
            raise ValueError(
                f"no samples in the steady window {window} s; the run covers "
                f"[{t.min() if t.size else None}, {t.max() if t.size else None}] s"
            )
        return float(np.mean(s[sel]))

    def objective(self, value: float) -> float:
        """The quantity an optimizer minimizes: ``-sense * value``."""
        return -self.sense * value

    def mpc_cost(self, predicted, actions, beta: float, dt: float, interval: float, energy: str = "square"):
        """Paper Eq. 12 on a predicted signal: ``integral (T - sigma*)^2 dt + beta sum ||a||^2 Delta``
        for ``suppress`` (sigma* = 0), ``-integral T dt + beta sum ||a||^2 Delta`` for ``focus``.

        Works on numpy arrays and torch tensors alike.

        Args:
            predicted: (..., T) predicted signal samples, ``dt`` s apart (Pa^2 m^2).
            actions: (..., H, n) action sequence (m/s), each held ``interval`` s.
            beta: action penalty in the signal's units per (m/s)^2.
            energy: the suppression term, one of ``ENERGY_COSTS``: ``square`` (the paper's),
                ``linear`` (``integral T dt``) or ``log`` (``integral log max(T, 1e-6) dt``); focus
                is linear whatever it is.
        """
        if energy not in ENERGY_COSTS:
            raise ValueError(f"unknown energy cost {energy!r}; valid energy costs are {list(ENERGY_COSTS)}")
        penalty = beta * (actions**2).sum(-1).sum(-1) * interval
        if self.sense > 0:
            return -predicted.sum(-1) * dt + penalty
        if energy == "square":
            return (predicted**2).sum(-1) * dt + penalty
        if energy == "linear":
            return predicted.sum(-1) * dt + penalty
        if hasattr(predicted, "clamp"):  # a torch tensor: keep the graph
            return predicted.clamp(min=_LOG_FLOOR).log().sum(-1) * dt + penalty
        return np.log(np.maximum(predicted, _LOG_FLOOR)).sum(-1) * dt + penalty


TASKS = {
    t.name: t
    for t in (
        Task(
            "suppress",
            "scattered",
            -1,
            "minimize the scattered energy E_sc over the fluid part of Omega",
            "E_sc",
            0,
            "omega_region",
        ),
        Task(
            "focus",
            "focus",
            +1,
            "maximize the scattered energy E_focus in the quadrant x > 0, y > 0",
            "E_focus",
            1,
            "focus_region",
        ),
    )
}


def get_task(name) -> Task:
    """The task called ``name`` (or ``name`` itself if it is a Task); the error lists the valid names."""
    if isinstance(name, Task):
        return name
    try:
        return TASKS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown task {name!r}; valid tasks are {sorted(TASKS)}") from None
