"""The wave-robot environment: a gymnasium ``Env`` over the FDTD solver (docs/scenarios.md, "The robot").

Each step holds the action ``a`` (m/s, the robot's ``d' = a``) for one action interval (1 ms = one
period at 1 kHz, 41 FDTD steps on the default grid) while the cylinders move through the time-domain
simulation, then returns the observation and the task reward. An episode is 200 actions (0.2 s); the
steady-state metric is the mean over 0.10-0.20 s.

Observation (what a sensor array could see, not the simulator's state), a ``Dict``:

- ``"image"``: (frames, size, size) float32, the total pressure (Pa) over Omega box-filtered to
  ``size`` x ``size`` pixels (rows along y), ``frames`` snapshots ``frame_spacing`` apart ending at
  the end of the interval (spacing rounded to whole FDTD steps: 4 steps = 0.098 ms by default);
- ``"state"``: (n,) float64, the robot state ``d`` (centres, then radii, m);
- ``"task"`` (family environments only): (6,) float64, the task's ``(xs, ys, x_min, x_max, y_min,
  y_max)`` m, its source and the region its signal integrates over (:meth:`TaskSpec.vector`).

A family environment (``family=``, :mod:`control.families`) draws the task (source position, focus
region) at every reset from the family's named task streams; without one the task is the paper's
fixed one (the source at (-10, 0), the quadrant) and the observation has no ``"task"``.

``info`` of a step: ``times`` (s), ``E_sc``, ``E_focus`` and ``E_inc`` (Pa^2 m^2) of every FDTD step
of the interval (the training targets), the executed and commanded actions, the states before and
after, and ``projected`` (whether the action was replaced by the closest feasible one).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from scatter.fdtd import GaussianSource, Grid, Simulation
from scatter.fdtd.incident import IncidentField

from .families import TaskSpec, fixed_task, get_family
from .feasibility import ActionProjector
from .robot import Robot
from .scenarios import check_stream
from .tasks import get_task

__all__ = ["WaveEnv", "make_env"]


def world_source(world) -> GaussianSource:
    """The time-domain Gaussian source of a world (docs/scenarios.md, "The source")."""
    return GaussianSource.from_line_source(
        world.line_source(), world.source_width, world.wavenumber, world.frequency, world.ramp_periods
    )


_INCIDENT = {}


def _incident(grid, world, source, cache):
    """The incident field for this grid: memoized in the process, and on disk unless ``cache`` is False."""
    key = (grid, source, bool(cache))
    if key not in _INCIDENT:
        _INCIDENT.clear()  # one grid at a time: the frames are large
        _INCIDENT[key] = (
            IncidentField.cached(grid, world.medium, source, progress=True)
            if cache
            else IncidentField.compute(grid, world.medium, source)
        )
    return _INCIDENT[key]


class WaveEnv(gym.Env):
    """Cylinders moved by a robot in water lit by a 1 kHz line source (see the module docstring).

    Args:
        config: configuration name (``R``, ``P1``, ``P2``, ``P4``, ``F2``) or object.
        task: ``suppress`` or ``focus``.
        image_size: sensor image side in pixels (default 64; 128 for the paper's model).
        frames: snapshots per observation (default 3).
        frame_spacing: time between snapshots, s (default 0.1 ms).
        points_per_wavelength: FDTD resolution (default 20: 432^2 cells; >= 8).
        episode_actions: actions per episode (default the world's 200).
        incident_cache: keep the incident field on disk (``$WAVECONTROL_CACHE``) between processes.
        render_mode: ``None`` or ``"rgb_array"`` (the total field over Omega).
        family: ``None`` (the fixed task) or a task family (:data:`control.families.FAMILIES` key or
            object) of ``task``: each reset then draws its task (see :meth:`reset`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        config="P2",
        task="suppress",
        *,
        image_size: int = 64,
        frames: int = 3,
        frame_spacing: float = 1e-4,
        points_per_wavelength: float = 20.0,
        episode_actions: int | None = None,
        incident_cache: bool = True,
        render_mode=None,
        projector_solver: str = "OSQP",
        family=None,
    ):
        self.task = get_task(task)
        self.family = None if family is None else get_family(family)
        self._base_config = Robot(config).config
        self._projector_solver = projector_solver
        self._incident_cache = incident_cache
        self._bound = {}
        if self.family is not None:
            if self.family.task != self.task.name:
                raise ValueError(
                    f"family {self.family.name} holds {self.family.task} tasks; the environment was asked for "
                    f"{self.task.name}: pass task={self.family.task!r} or a {self.task.name} family"
                )
            self.family.check_configuration(self._base_config)
        self.task_spec = fixed_task(self.task) if self.family is None else self.family.tasks("train")[0]
        self._bind(self.task_spec)
        world = self.world
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"unknown render_mode {render_mode!r}; valid modes are [None, 'rgb_array']")
        self.render_mode = render_mode
        self.grid = Grid.from_world(world, points_per_wavelength=points_per_wavelength)
        if not (1 <= int(image_size) <= self.grid.n_omega):
            raise ValueError(f"image_size must lie in [1, {self.grid.n_omega}] pixels; got {image_size}")
        self.image_size, self.n_frames = int(image_size), int(frames)
        self.steps_per_action = self.grid.steps(world.action_interval)
        self.frame_steps = max(1, int(round(frame_spacing / self.grid.dt)))
        if self.n_frames < 1 or (self.n_frames - 1) * self.frame_steps > self.steps_per_action:
            raise ValueError(
                f"{frames} frames {frame_spacing} s apart do not fit in one action interval of "
                f"{world.action_interval} s"
            )
        self.interval = self.steps_per_action * self.grid.dt
        self.episode_actions = int(world.episode_actions if episode_actions is None else episode_actions)
        self._bind(self.task_spec)  # now that the grid exists: the source and its incident field

        n = self.robot.size
        self.action_space = spaces.Box(-self.robot.max_rate, self.robot.max_rate, shape=(n,), dtype=np.float64)
        observed = {
            "image": spaces.Box(
                -np.inf, np.inf, shape=(self.n_frames, self.image_size, self.image_size), dtype=np.float32
            ),
            "state": spaces.Box(self.robot.lower, self.robot.upper, dtype=np.float64),
        }
        if self.family is not None:
            h = world.half_width
            observed["task"] = spaces.Box(-h, h, shape=(6,), dtype=np.float64)
        self.observation_space = spaces.Dict(observed)
        self.sim = None
        self.state = None
        self.actions_taken = 0
        self._images = None

    def _bind(self, spec: TaskSpec) -> None:
        """Make ``spec`` the current task: its configuration (the same cylinders in the task's world),
        robot, action projector and, once the grid exists, its source and incident field."""
        if spec not in self._bound:
            config = spec.configuration(self._base_config)
            robot = Robot(config)
            self._bound[spec] = (robot, ActionProjector(robot, solver=self._projector_solver))
        self.task_spec = spec
        self.robot, self.projector = self._bound[spec]
        self.config, self.world = self.robot.config, self.robot.config.world
        if hasattr(self, "grid"):
            self.source = world_source(self.world)
            self.incident = _incident(self.grid, self.world, self.source, self._incident_cache)

    def _choose_task(self, options) -> TaskSpec:
        """The task of a family environment's episode (see :meth:`reset`)."""
        stream = check_stream(options.get("task_stream", options.get("stream", "test")))
        chosen = options.get("task")
        if chosen is None:
            chosen = int(self.np_random.integers(0, self.family.count(stream)))
        if isinstance(chosen, TaskSpec):
            return self.family.check_held_out(chosen, stream)
        if isinstance(chosen, (int, np.integer)):
            return self.family.get(stream, int(chosen))
        raise ValueError(
            f"options['task'] must be a TaskSpec of family {self.family.name} or the index of one of its "
            f"{stream} tasks; got {chosen!r}"
        )

    # -- gymnasium API --------------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        """Start an episode at t = 0 (the source switches on).

        The initial layout is ``options["state"]`` if given (an infeasible one is an error), else
        layout ``options.get("run", seed)`` of the layout stream ``options.get("stream", "test")``
        (:meth:`control.scenarios.Configuration.initial_state`): run i of an evaluation uses
        ``reset(seed=i)``, the i-th test layout. With neither, the env's generator draws the run number.

        A family environment's task is ``options["task"]``: the index of a task of the family's
        stream ``options.get("task_stream", stream)`` or a :class:`TaskSpec` (refused outside the
        family, or within the family's separation of a task that stream is held out from); without
        it the env's generator draws one of that stream's tasks. ``info["task"]`` is the task.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        if self.family is not None:
            self._bind(self._choose_task(options))
        elif options.get("task") is not None:
            raise ValueError(
                f"options['task'] needs a family environment (family=...); this one has the fixed task {self.task_spec}"
            )
        if "state" in options and options["state"] is not None:
            d = np.array(options["state"], dtype=float)
            bad = self.config.violations(d)
            if bad:
                raise ValueError(f"the initial layout is infeasible for {self.config.name}: " + "; ".join(bad))
        else:
            run = options.get("run", seed)
            if run is None:
                run = int(self.np_random.integers(0, 2**31 - 1))
            d = self.config.initial_state(int(run), options.get("stream", "test"))
        self.state = d
        focus = None if self.world.focus_box is None else self.world.focus_region  # None: the quadrant, bit for bit
        self.sim = Simulation(
            self.grid, self.world.medium, self.source, self.robot.cylinders(d), incident=self.incident, focus=focus
        )
        self.actions_taken = 0
        blank = self.sim.sensor_image((self.image_size, self.image_size))
        self._images = np.repeat(blank[None], self.n_frames, axis=0)
        return self._observation(), {"state": d.copy(), "time": 0.0, "task": self.task_spec}

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        if self.actions_taken >= self.episode_actions:
            raise RuntimeError(f"the episode ended after {self.episode_actions} actions; call reset() to start another")
        a = np.asarray(action, dtype=float)
        if a.shape != (self.robot.size,):
            raise ValueError(
                f"action must have shape ({self.robot.size},) (m/s per state component of "
                f"{self.config.name}); got {a.shape}"
            )
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite m/s; got {a.tolist()}")
        executed, projected = self.projector.project(self.state, a)
        before = self.state.copy()
        velocities, rates = self.robot.rates(executed)
        parts, images = [], []
        first = self.steps_per_action - (self.n_frames - 1) * self.frame_steps
        for count in [first] + [self.frame_steps] * (self.n_frames - 1):
            parts.append(self.sim.run(count, velocities=velocities, radius_rates=rates))
            images.append(self.sim.sensor_image((self.image_size, self.image_size)))
        self._images = np.stack(images)
        self.state = before + executed * self.interval
        self.actions_taken += 1
        times = np.concatenate([p.times for p in parts])
        e_sc = np.concatenate([p.scattered for p in parts])
        e_focus = np.concatenate([p.focus for p in parts])
        e_inc = np.concatenate([p.incident for p in parts])
        signal = {"E_sc": e_sc, "E_focus": e_focus}[self.task.column]
        reward = self.task.reward(signal)
        truncated = self.actions_taken >= self.episode_actions
        info = {
            "time": float(self.sim.time),
            "times": times,
            "E_sc": e_sc,
            "E_focus": e_focus,
            "E_inc": e_inc,
            "projected": projected,
            "action": executed,
            "commanded": a.copy(),
            "state_before": before,
            "state": self.state.copy(),
        }
        return self._observation(), reward, False, truncated, info

    def render(self):
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        from matplotlib import colormaps

        p = self.sim.pressure()[::-1]  # rows from top (y = +15) down
        scale = max(float(np.abs(p).max()), 1e-12)
        return (colormaps["RdBu_r"](0.5 + 0.5 * p / scale)[..., :3] * 255).astype(np.uint8)

    # -- helpers --------------------------------------------------------------------------------
    def _observation(self):
        obs = {"image": self._images.astype(np.float32), "state": self.state.copy()}
        if self.family is not None:
            obs["task"] = self.task_spec.vector()
        return obs

    @property
    def time(self) -> float:
        return 0.0 if self.sim is None else self.sim.time

    @property
    def cylinders(self):
        return None if self.sim is None else self.sim.cylinders


def make_env(config="P2", task="suppress", **options) -> WaveEnv:
    """The environment of ``config`` and ``task`` (see :class:`WaveEnv` for the options)."""
    return WaveEnv(config, task, **options)
