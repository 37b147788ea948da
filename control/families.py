"""Task families: the source position and the focus region drawn per episode, from named streams.

The paper's protocol has one task per cell (the source at (-10, 0), the quadrant ``x > 0, y > 0``),
so every start of a cell shares one optimum and a controller that learned one layout per cell would
win it. A family draws the task itself:

- the line source anywhere in ``source_boxes`` (one or more rectangles, drawn in proportion to
  their areas, outside the reach of the cylinders of the configurations the family serves:
  ``Configuration.source_reach``);
- for ``focus``, the focus region a square of side ``region_size`` whose centre lies anywhere in
  ``region_centers`` (within Omega); ``suppress`` integrates over Omega whatever the task.

A family holds three finite task sets drawn from the named streams as layouts are
(``stream_rng("task", stream, index)``): ``train`` (what datasets, training and the memorizer may see),
``validation`` (for tuning) and ``test`` (every reported number). Validation and test tasks lie at
least ``separation`` from every training task, test tasks also from every validation task, in the
task distance ``|xs - xs'|^2 + |c - c'|^2`` (source positions ``xs``, region centres ``c``, m): a test
task holds out the task itself, not only the start. The frequency stays the world's 1 kHz (the
FDTD grid is sized to it).

The task's parameters are the vector ``(xs, ys, x_min, x_max, y_min, y_max)`` (m) of
:meth:`TaskSpec.vector`, part of a family environment's observation.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from .scenarios import STREAMS, WORLD, Configuration, World, check_stream, stream_rng
from .tasks import get_task

__all__ = ["TaskSpec", "TaskFamily", "FAMILIES", "get_family", "fixed_task"]

#: Smallest distance (m) of the Gaussian source's centre from Omega's edge: 6.7 sigma of the 0.3 m
#: Gaussian, so its tails never reach the absorbing layer.
_SOURCE_EDGE = 2.0


def _box(name, value) -> tuple:
    v = tuple(float(x) for x in value)
    if len(v) != 4 or not all(math.isfinite(x) for x in v) or not (v[0] <= v[1] and v[2] <= v[3]):
        raise ValueError(
            f"{name} must be (x_min, x_max, y_min, y_max) in m with x_min <= x_max and y_min <= y_max; got {value!r}"
        )
    return v


def _inside(box, other) -> bool:
    return other[0] <= box[0] and box[1] <= other[1] and other[2] <= box[2] and box[3] <= other[3]


@dataclass(frozen=True)
class TaskSpec:
    """One task of a family: which signal, where the source is, which region a focus task fills.

    Attributes:
        task: ``suppress`` or ``focus`` (:data:`control.tasks.TASKS`).
        source: (x, y) m of the line source.
        region: (x_min, x_max, y_min, y_max) m of the focus region, ``None`` for the world's own (the
            quadrant); a suppression task ignores it.
    """

    task: str
    source: tuple
    region: tuple | None = None

    def __post_init__(self):
        get_task(self.task)
        src = tuple(float(v) for v in np.asarray(self.source, dtype=float).ravel())
        if len(src) != 2 or not all(math.isfinite(v) for v in src):
            raise ValueError(f"a task's source must be a finite (x, y) in m; got {self.source!r}")
        object.__setattr__(self, "source", src)
        if self.region is not None:
            object.__setattr__(self, "region", _box("a task's focus region", self.region))

    def world(self, base: World = WORLD) -> World:
        """``base`` with this task's source (its amplitude re-normalized: ``|P_inc(0, 0)| = 1``) and, for
        focus, its focus region."""
        region = self.region if self.task == "focus" else base.focus_box
        return dataclasses.replace(base, source_position=self.source, focus_box=region)

    def configuration(self, config: Configuration) -> Configuration:
        """``config`` in this task's world (same name, bounds and cylinders); a ValueError if the
        source lies within reach of the configuration's cylinders."""
        x, y = self.source
        margin = config.source_reach((x, x, y, y))
        if margin < 0:
            raise ValueError(
                f"the source at {self.source} m lies within reach of configuration {config.name}'s cylinders: a "
                f"feasible layout could come {-margin:.3g} m closer than the {config.world.source_clearance} m "
                "clearance; place the source farther from the bounds of the cylinders"
            )
        return dataclasses.replace(config, world=self.world(config.world))

    @property
    def region_box(self) -> tuple:
        """The region the task's signal integrates over: the focus region, or Omega for suppress."""
        r = self.world().focus_region if self.task == "focus" else WORLD.omega_region
        return (r.x_min, r.x_max, r.y_min, r.y_max)

    def vector(self) -> np.ndarray:
        """(6,) float64 ``(xs, ys, x_min, x_max, y_min, y_max)`` m: the source and the signal's region."""
        return np.array([*self.source, *self.region_box], dtype=float)

    @property
    def region_center(self) -> tuple:
        b = self.region_box
        return (0.5 * (b[0] + b[1]), 0.5 * (b[2] + b[3]))

    def distance(self, other: "TaskSpec") -> float:
        """Task distance (m): ``sqrt(|xs - xs'|^2 + |c - c'|^2)`` over source positions and region centres."""
        ds = np.subtract(self.source, other.source)
        dc = np.subtract(self.region_center, other.region_center)
        return float(math.sqrt(ds @ ds + dc @ dc))


def fixed_task(task) -> TaskSpec:
    """The paper's fixed task (the world's source at (-10, 0), the quadrant) as a :class:`TaskSpec`."""
    return TaskSpec(get_task(task).name, WORLD.source_position, None)


@dataclass(frozen=True)
class TaskFamily:
    """A family of tasks (see the module docstring).

    Attributes:
        name: registry key.
        task: ``suppress`` or ``focus``.
        source_boxes: rectangles (x_min, x_max, y_min, y_max) m where the source may be, drawn in
            proportion to their areas (a single box may be given as one 4-tuple).
        region_size: side (m) of a focus task's square region (focus only).
        region_centers: (x_min, x_max, y_min, y_max) m where its centre may be (focus only).
        counts: tasks per stream: ``train``, ``validation``, ``test``.
        separation: smallest task distance (m) of a validation or test task from the tasks it is held
            out from.
    """

    name: str
    task: str
    source_boxes: tuple
    region_size: float | None = None
    region_centers: tuple | None = None
    counts: tuple = (16, 4, 8)
    separation: float = 1.5
    world: World = WORLD

    def __post_init__(self):
        task = get_task(self.task)
        raw = self.source_boxes
        raw = (raw,) if len(raw) == 4 and all(isinstance(v, (int, float)) for v in raw) else tuple(raw)
        boxes = tuple(_box(f"family {self.name}: source box", b) for b in raw)
        if not boxes:
            raise ValueError(f"family {self.name}: source_boxes needs at least one rectangle")
        object.__setattr__(self, "source_boxes", boxes)
        h = self.world.half_width - _SOURCE_EDGE
        for b in boxes:
            if not _inside(b, (-h, h, -h, h)):
                raise ValueError(
                    f"family {self.name}: the source box {b} must keep the source {_SOURCE_EDGE} m inside Omega = "
                    f"[-{self.world.half_width}, {self.world.half_width}]^2 m, i.e. within [-{h}, {h}]^2"
                )
        if task.name == "focus":
            if self.region_size is None or self.region_centers is None or not self.region_size > 0:
                raise ValueError(
                    f"family {self.name}: a focus family needs region_size > 0 (m) and region_centers; got "
                    f"{self.region_size!r}, {self.region_centers!r}"
                )
            centers = _box(f"family {self.name}: region_centers", self.region_centers)
            object.__setattr__(self, "region_centers", centers)
            half = 0.5 * float(self.region_size)
            reach = (centers[0] - half, centers[1] + half, centers[2] - half, centers[3] + half)
            h = self.world.half_width
            if not _inside(reach, (-h, h, -h, h)):
                raise ValueError(
                    f"family {self.name}: squares of side {self.region_size} m centred in {centers} reach "
                    f"{reach}, outside Omega = [-{h}, {h}]^2 m; shrink the region or its centre box"
                )
        elif self.region_size is not None or self.region_centers is not None:
            raise ValueError(f"family {self.name}: a suppression family has no focus region; leave region_* unset")
        counts = tuple(int(c) for c in self.counts)
        if len(counts) != len(STREAMS) or min(counts) < 1:
            raise ValueError(
                f"family {self.name}: counts needs at least one task per stream {list(STREAMS)}; got {self.counts}"
            )
        object.__setattr__(self, "counts", counts)
        if not self.separation >= 0:
            raise ValueError(f"family {self.name}: separation must be >= 0 m; got {self.separation}")

    # -- the task sets ---------------------------------------------------------------------------
    def _draw(self, rng) -> TaskSpec:
        areas = np.array([(b[1] - b[0]) * (b[3] - b[2]) for b in self.source_boxes])
        weights = areas / areas.sum() if areas.sum() > 0 else np.full(len(areas), 1.0 / len(areas))
        b = self.source_boxes[int(rng.choice(len(areas), p=weights))] if len(areas) > 1 else self.source_boxes[0]
        source = (rng.uniform(b[0], b[1]), rng.uniform(b[2], b[3]))
        region = None
        if self.task == "focus":
            c, half = self.region_centers, 0.5 * float(self.region_size)
            cx, cy = rng.uniform(c[0], c[1]), rng.uniform(c[2], c[3])
            region = (cx - half, cx + half, cy - half, cy + half)
        return TaskSpec(self.task, source, region)

    def count(self, stream: str) -> int:
        """How many tasks ``stream`` holds."""
        return self.counts[STREAMS.index(check_stream(stream))]

    def tasks(self, stream: str = "train") -> tuple:
        """The family's tasks of ``stream`` (``counts[stream]`` of them, always the same)."""
        return self._tasks(check_stream(stream))

    @functools.lru_cache(maxsize=None)  # noqa: B019 - a family is frozen and few exist
    def _tasks(self, stream: str) -> tuple:
        held = {"train": (), "validation": ("train",), "test": ("train", "validation")}[stream]
        others = [t for s in held for t in self._tasks(s)]
        out = []
        for i in range(100000):
            if len(out) == self.count(stream):
                return tuple(out)
            t = self._draw(stream_rng("task", stream, i))
            if all(t.distance(o) >= self.separation for o in others):
                out.append(t)
        raise RuntimeError(
            f"family {self.name}: no {self.count(stream)} {stream} tasks {self.separation} m from the held-out ones "
            "in 100000 draws; lower the separation or the counts"
        )

    def get(self, stream: str, index: int) -> TaskSpec:
        """Task ``index`` of ``stream``; the error names the stream's size."""
        tasks = self.tasks(stream)
        if not 0 <= int(index) < len(tasks):
            raise ValueError(
                f"family {self.name} has {len(tasks)} {stream} tasks (0-{len(tasks) - 1}); got index {index}"
            )
        return tasks[int(index)]

    def nearest(self, spec: TaskSpec, stream: str = "train") -> tuple[int, float]:
        """Index and task distance (m) of the task of ``stream`` nearest ``spec``."""
        d = [spec.distance(t) for t in self.tasks(stream)]
        i = int(np.argmin(d))
        return i, float(d[i])

    # -- checks ----------------------------------------------------------------------------------
    def check(self, spec: TaskSpec) -> TaskSpec:
        """``spec`` if it belongs to the family (its task, its source and region within the bounds);
        otherwise a ValueError naming the bound it breaks."""
        tol = 1e-9
        if spec.task != self.task:
            raise ValueError(f"family {self.name} holds {self.task} tasks; got a {spec.task} task")
        x, y = spec.source
        if not any(b[0] - tol <= x <= b[1] + tol and b[2] - tol <= y <= b[3] + tol for b in self.source_boxes):
            shown = ", ".join(f"x in [{b[0]}, {b[1]}], y in [{b[2]}, {b[3]}]" for b in self.source_boxes)
            raise ValueError(
                f"the source at ({x:.4g}, {y:.4g}) m lies outside family {self.name}'s source boxes ({shown} m)"
            )
        if self.task == "focus":
            r = spec.region
            if r is None:
                raise ValueError(f"family {self.name}: a focus task needs its region")
            cx, cy, c = 0.5 * (r[0] + r[1]), 0.5 * (r[2] + r[3]), self.region_centers
            sides = (r[1] - r[0], r[3] - r[2])
            if max(abs(s - self.region_size) for s in sides) > 1e-6 or not (
                c[0] - tol <= cx <= c[1] + tol and c[2] - tol <= cy <= c[3] + tol
            ):
                raise ValueError(
                    f"the focus region {r} m is not in family {self.name}: squares of side {self.region_size} m "
                    f"centred in x [{c[0]}, {c[1]}], y [{c[2]}, {c[3]}] m"
                )
        return spec

    def check_held_out(self, spec: TaskSpec, stream: str = "test") -> TaskSpec:
        """``spec`` if it is a task of the family at least ``separation`` from every task it must be held
        out from (a test task: training and validation; a validation task: training); otherwise a
        ValueError naming the nearest such task."""
        self.check(spec)
        held = {"train": (), "validation": ("train",), "test": ("train", "validation")}[check_stream(stream)]
        for s in held:
            i, d = self.nearest(spec, s)
            if d < self.separation:
                raise ValueError(
                    f"the {stream} task {spec} overlaps {s} task {i} of family {self.name} ({self.tasks(s)[i]}): "
                    f"task distance {d:.3g} m < the separation {self.separation} m; draw {stream} tasks with "
                    f"family.tasks({stream!r}) or move it away"
                )
        return spec

    def serves(self, config: Configuration) -> bool:
        """Whether every source of the family keeps clear of ``config``'s cylinders."""
        return min(config.source_reach(b) for b in self.source_boxes) >= 0

    def check_configuration(self, config: Configuration) -> Configuration:
        """``config`` if no source of the family lies within reach of its cylinders (a ValueError otherwise)."""
        margin, box = min((config.source_reach(b), b) for b in self.source_boxes)
        if margin < 0:
            raise ValueError(
                f"family {self.name}'s source box {box} m lies within reach of configuration "
                f"{config.name}'s cylinders (a feasible layout could come {-margin:.3g} m closer than the "
                f"{config.world.source_clearance} m clearance); move the box away from the bounds"
            )
        return config


_LEFT = (-13.0, -10.0, -5.0, 5.0)  # left of every layout: |x - (-8)| >= r_max + clearance = 2 m
# a frame around the P and F layouts' bounds [-8, 8]^2, 2 m clear of them (r_max + clearance) and
# 2 m inside Omega: the source on any side, so that where the cylinders should go depends on it
_FRAME = (
    (-13.0, -10.0, -13.0, 13.0),
    (10.0, 13.0, -13.0, 13.0),
    (-10.0, 10.0, 10.0, 13.0),
    (-10.0, 10.0, -13.0, -10.0),
)
# a frame 2-3.5 m outside P2s's bounds [-5, 5]^2 (r_max + clearance = 2 m): there the suppression
# optimum (a pair on the ray from the bounds' farthest corner to the source) turns with the source,
# and the memorizer of 16 training tasks keeps 1.40x of a test task's optimum on the T-matrix
# (docs/experiments/suppress_transfer, candidate near5t; the registered frame: 1.03x)
_NEAR = (
    (-8.5, -7.0, -8.5, 8.5),
    (7.0, 8.5, -8.5, 8.5),
    (-7.0, 7.0, 7.0, 8.5),
    (-7.0, 7.0, -8.5, -7.0),
)
FAMILIES = {
    f.name: f
    for f in (
        TaskFamily("suppress", "suppress", _FRAME),
        TaskFamily("suppress_near", "suppress", _NEAR),
        # 7.5 m squares (a quarter of the paper's quadrant) anywhere right of x = 0.25 m within Omega
        TaskFamily("focus", "focus", _LEFT, region_size=7.5, region_centers=(4.0, 11.0, -11.0, 11.0)),
    )
}


def get_family(name) -> TaskFamily:
    """The family called ``name`` (or ``name`` itself); the error lists the valid names."""
    if isinstance(name, TaskFamily):
        return name
    try:
        return FAMILIES[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown task family {name!r}; valid families are {sorted(FAMILIES)}") from None
