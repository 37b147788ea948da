"""Descent: a (1+1) evolution strategy on the signal the environment measures, as a data policy.

Training data drawn uniformly (:class:`control.TravelHoldPolicy`) hold about 100 distinct layouts
per dataset, 5-9 m apart in 4-8 dimensions, while the optima sit in valleys about a wavelength wide on
faces of the feasible set: no uniform dataset samples them, and a model trained on it is pessimistic
there. This policy lets the **measured** steady signal decide where the data go next, with no
T-matrix, no GBO and no model anywhere:

1. hold the incumbent layout ``x*`` still and measure the task's signal (``E_sc`` or ``E_focus``
   from the step's ``info``) as the mean over the last ``measure`` actions of the hold;
2. propose ``x' = clip(x* + s w z)``, ``z ~ N(0, I)``, ``w`` the bounds' width per coordinate,
   feasible by rejection; travel to it at full speed (the environment projects each step onto the
   feasible set; a trip that makes no progress for 3 actions ends where it is, and that layout is
   the one measured), hold ``hold`` actions and measure;
3. keep ``x'`` if it beats ``x*`` (lower ``E_sc``, higher ``E_focus``); the step share ``s`` follows
   the 1/5 success rule, times 1.5 after a success and 1.5^(-1/4) after a failure, kept within
   ``[min_step, max_step]`` (Rechenberg 1973; Kern, Mueller, Hansen, Buche, Ocenasek, Koumoutsakos,
   Natural Computing 3, 77-112, 2004, Sec. 3.1: the rule's fixed point is a success rate of 1/5);
4. after ``patience`` failures in a row at the smallest step, restart from a fresh uniform feasible
   layout (a multi-start, as GBO's; the landscape is multimodal for suppression);
5. optionally, migration between chains (an island model: Whitley, Rana and Heckendorn, Journal of
   Computing and Information Technology 7, 33-47, 1999): an episode's carried chain may hold
   ``migrants``, the incumbents other chains ended their last episode with; after the first hold
   each is travelled to, held and measured on this chain's own task, and kept if it beats the
   incumbent. A migrant leaves the step alone (the 1/5 rule is about the Gaussian proposals). Which
   chains' incumbents migrate is the data generation's choice (``migrate`` of
   ``learning.generate_dataset``), from the measured values alone.

A hold of ``hold`` = 20 actions measured over its last 5 is settled: the scattered field of a P2
layout reaches its steady energy within 0.1 % 12-17 actions after a 2 m move (one crossing of the
30 m domain is 20 ms = 20 actions). An episode starts from rest (no field): its first hold, at the
incumbent, lasts ``warmup`` = 30 actions and re-measures it. A chain spans several episodes: the
next episode of a chain starts at the incumbent the last one ended with, with its step
(:meth:`chain`, carried by ``learning.generate_dataset``).
"""

from __future__ import annotations

import numpy as np

from .robot import Robot
from .scenarios import check_stream, stream_rng
from .tasks import get_task

__all__ = ["DescentPolicy"]

_UP, _DOWN = 1.5, 1.5 ** (-0.25)  # the 1/5 rule's factors: four failures undo one success


class DescentPolicy:
    """A (1+1)-ES chain of held layouts on the measured signal (see the module docstring).

    Args:
        config: configuration name, object or :class:`control.Robot`.
        task: the task whose signal the chain improves (``suppress``: ``E_sc``, ``focus``: ``E_focus``).
        seed, stream: the draws' family: the policy stream ``(stream, seed, run, 4)``, apart from
            the random, travel-hold and exploring draws; ``test`` is refused (a data policy).
        hold: actions held at each candidate (>= measure + 1); measure: the last actions of a hold
            averaged (>= 1); warmup: the first hold of an episode, at the incumbent (>= measure + 1).
        step, min_step, max_step: the proposal's initial, smallest and largest standard deviation,
            shares of the bounds' width per coordinate, 0 < min_step <= step <= max_step <= 1.
        patience: failures in a row at ``min_step`` before a restart (>= 1).
        chain: the state a chain carries into an episode (:meth:`chain` of the episode before):
            ``incumbent`` (n,) m, ``value`` (Pa^2 m^2 or None; the episode's first hold measures
            the incumbent again and replaces it), ``step``, ``fails``, and optionally ``migrants``
            (a list of feasible layouts (n,) m, tried in order after the first hold); None starts a
            chain at the episode's first layout.
    """

    name = "descent"

    def __init__(
        self,
        config,
        task,
        seed: int = 0,
        stream: str = "train",
        *,
        hold: int = 20,
        measure: int = 5,
        warmup: int = 30,
        step: float = 0.125,
        min_step: float = 0.01,
        max_step: float = 0.25,
        patience: int = 10,
        chain: dict | None = None,
    ):
        self.robot = config if isinstance(config, Robot) else Robot(config)
        self.task = get_task(task)
        self.seed, self.stream = int(seed), check_stream(stream)
        if self.stream == "test":
            raise ValueError(
                "the descent policy makes training data: its stream must be 'train' or 'validation', never "
                "'test' (every reported evaluation draws from it)"
            )
        ints = dict(hold=hold, measure=measure, warmup=warmup, patience=patience)
        bad = {k: v for k, v in ints.items() if isinstance(v, bool) or not float(v).is_integer()}
        if bad:
            raise ValueError(f"hold, measure, warmup and patience are whole numbers of actions; got {bad}")
        self.hold, self.measure, self.warmup, self.patience = (int(hold), int(measure), int(warmup), int(patience))
        if self.measure < 1 or self.hold <= self.measure or self.warmup <= self.measure or self.patience < 1:
            raise ValueError(
                f"need measure >= 1, hold > measure, warmup > measure (a settled part before the measured "
                f"one) and patience >= 1; got hold {hold}, measure {measure}, warmup {warmup}, patience {patience}"
            )
        if not all(np.isfinite(v) for v in (step, min_step, max_step)) or not (0 < min_step <= step <= max_step <= 1):
            raise ValueError(
                f"the proposal's steps are shares of the bounds' width with 0 < min_step <= step <= max_step "
                f"<= 1; got min_step {min_step}, step {step}, max_step {max_step}"
            )
        self.initial_step, self.min_step, self.max_step = float(step), float(min_step), float(max_step)
        self._carried = self.checked_chain(chain) if chain is not None else None
        self.reset(0)

    # -- the chain across episodes ---------------------------------------------------------------
    def checked_chain(self, chain: dict) -> dict:
        """``chain`` with its incumbent as an array, if it is a feasible layout with a finite value
        (or None) and a step within the bounds; otherwise a ValueError."""
        d = np.asarray(chain.get("incumbent"), dtype=float)
        if d.shape != (self.robot.size,) or not self.robot.is_feasible(d):
            raise ValueError(
                f"a carried chain's incumbent must be a feasible layout of {self.robot.config.name} "
                f"(shape ({self.robot.size},)); got {chain.get('incumbent')!r}"
            )
        value, step = chain.get("value"), float(chain.get("step", self.initial_step))
        if value is not None and not np.isfinite(value):
            raise ValueError(f"a carried chain's value must be finite (Pa^2 m^2) or None; got {value!r}")
        if not self.min_step <= step <= self.max_step:
            raise ValueError(f"a carried chain's step {step} lies outside [{self.min_step}, {self.max_step}]")
        migrants = [np.asarray(m, dtype=float) for m in chain.get("migrants", [])]
        for m in migrants:
            if m.shape != (self.robot.size,) or not self.robot.is_feasible(m):
                raise ValueError(
                    f"a carried chain's migrants must be feasible layouts of {self.robot.config.name} (shape "
                    f"({self.robot.size},)); got {m.tolist()!r}"
                )
        return dict(
            incumbent=d,
            value=None if value is None else float(value),
            step=step,
            fails=int(chain.get("fails", 0)),
            migrants=migrants,
        )

    def chain(self) -> dict:
        """What the next episode of this chain starts from (JSON-ready): the incumbent, its measured
        value, the step, the failures in a row, and the restarts of this episode (the holds of every
        episode are in ``records``; the next episode's first hold re-measures the incumbent)."""
        return dict(
            incumbent=[float(v) for v in self._incumbent],
            value=self._value,
            step=self._step,
            fails=self._fails,
            restarts=self._restarts,
        )

    def reset(self, run: int = 0):
        self.rng = stream_rng("policy", self.stream, self.seed, int(run), 4)
        carried = self._carried
        self._incumbent = None if carried is None else carried["incumbent"].copy()
        self._value = None if carried is None else carried["value"]
        self._step = self.initial_step if carried is None else carried["step"]
        self._fails = 0 if carried is None else carried["fails"]
        self._migrants = [] if carried is None else [m.copy() for m in carried["migrants"]]
        self._restarts, self._started = 0, False
        self._phase, self._held, self._length, self._values = "hold", 0, self.warmup, []
        self._kind = "incumbent"  # what the current hold measures: the incumbent, a candidate, a migrant, a restart
        self._goal, self._best, self._stalled = None, np.inf, 0
        self.records = []  # one per finished hold: state, value, kind, accepted, step

    # -- the policy ------------------------------------------------------------------------------
    def act(self, observation, info=None) -> np.ndarray:
        rb = self.robot
        d = np.asarray(observation["state"], float)
        if not self._started:
            self._started = True
            if self._incumbent is None:  # a new chain: the episode's first layout is its incumbent
                self._incumbent = d.copy()
            elif np.max(np.abs(d - self._incumbent)) > 1e-9:
                raise ValueError(
                    f"the episode starts at {d.tolist()} but the carried chain's incumbent is "
                    f"{self._incumbent.tolist()}: start the episode at the incumbent (reset(options={{'state': ...}}))"
                )
        if self._phase == "travel":
            distance = float(np.max(np.abs(self._goal - d)))
            self._stalled = 0 if distance < self._best - 1e-3 else self._stalled + 1
            self._best = min(self._best, distance)
            if distance > 1e-9 and self._stalled < 3:
                return rb.full_speed_toward(d, self._goal)
            self._phase, self._held, self._length, self._values = "hold", 0, self.hold, []
        # hold: ``info`` describes the interval just held once one has been
        if self._held > 0 and self._held > self._length - self.measure:
            self._values.append(float(np.mean((info or {})[self.task.column])))
        if self._held < self._length:
            self._held += 1
            return np.zeros(rb.size)
        self._judge(d, float(np.mean(self._values)))
        self._propose()
        return self.act(observation, info)

    def _judge(self, d, value: float) -> None:
        """Take the measurement of the hold that ended at ``d``."""
        better = self._value is None or self.task.objective(value) < self.task.objective(self._value)
        accepted = self._kind in ("incumbent", "restart") or better
        self.records.append(dict(state=d.copy(), value=value, kind=self._kind, accepted=accepted, step=self._step))
        if self._kind == "migrant":  # kept if better; the step stays the 1/5 rule's
            if better:
                self._incumbent, self._value, self._fails = d.copy(), value, 0
            return
        if self._kind == "restart":  # the fresh layout is the incumbent now: a new start of the chain
            self._restarts += 1
            self._fails, self._step = 0, self.initial_step
        if self._kind != "candidate":
            self._incumbent, self._value = d.copy(), value
            return
        if better:
            self._incumbent, self._value, self._fails = d.copy(), value, 0
            self._step = min(self.max_step, self._step * _UP)
        else:
            self._fails = self._fails + 1 if self._step <= self.min_step * (1 + 1e-9) else 0
            self._step = max(self.min_step, self._step * _DOWN)

    def _propose(self) -> None:
        """The next layout to travel to: a carried migrant, a candidate about the incumbent, or a restart."""
        rb = self.robot
        if self._migrants:
            self._kind = "migrant"
            self._phase, self._goal, self._best, self._stalled = "travel", self._migrants.pop(0), np.inf, 0
            return
        width = rb.upper - rb.lower
        restart = self._fails >= self.patience
        for _ in range(10000):
            if restart:
                d = self.rng.uniform(rb.lower, rb.upper)
            else:
                d = np.clip(
                    self._incumbent + self._step * width * self.rng.standard_normal(rb.size), rb.lower, rb.upper
                )
            if rb.is_feasible(d):
                break
        else:
            raise RuntimeError(f"no feasible proposal about {self._incumbent} in 10000 draws")
        # a restart takes effect when its hold is judged: an episode that ends on the way keeps the
        # failures, so the next episode of the chain restarts straight after its first hold
        self._kind = "restart" if restart else "candidate"
        self._phase, self._goal, self._best, self._stalled = "travel", d, np.inf, 0
