"""Time stepping of 2D acoustics with (moving) cylinders, energies, snapshots and steady state.

First-order pressure-velocity form on the staggered grid of :mod:`scatter.fdtd.grid`:

    p_t = -K div v + c0^2 A g(x) Q(t),      v_t = -b grad p,     (K = rho c^2, b = 1/rho)

leapfrogged in time (velocities at half steps). With the single-frequency dispersion correction
the stiffness is scaled by ``(w~ / w)^2``, ``w~ = (2 / dt) sin(w dt / 2)``, so that the discrete
time derivative of a pure tone matches the continuous one, and the source by ``w~ / w`` so that the
steady amplitude is that of the continuous equation.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import sparse

from ..cylinders import Cylinders
from ..medium import Medium
from ..region import Rectangle
from ..shapes import Shapes
from .driver import advance, cylinder_boxes
from .grid import Grid
from .materials import BOX_MARGIN_CELLS, PENETRABLE, RIGID, CylinderArrays, fill_band, fill_box, soft_theta_min
from .pml import DEFAULT_REFLECTION, pml_factors
from .records import CylinderArgs, DftArgs, FocusArgs, FrameArgs, IncidentArgs, MotionArgs, PmlArgs, SourceArgs
from .shape_cells import check_resolved, fill_shapes
from .source import GaussianPulse, GaussianSource

__all__ = ["Simulation", "Energies"]

#: Moves up to this many cells rebuild only the band around the old and new outlines.
BAND_MOVE = 0.5

#: Most travel (cells) of any point of a shape's boundary between two jumps of a moving shape.
SHAPE_JUMP = 0.25


def sub_runs(steps: int, travel: float, jump: float) -> np.ndarray:
    """The step bounds (parts + 1,) of a shape motion's sub-runs (:meth:`Simulation.run`): equal ones
    (the last shorter), the longest over which a boundary travelling ``travel`` cells in ``steps``
    steps moves at most ``jump`` cells (at least one step each); ``[0, steps]`` when nothing moves."""
    if travel <= 0 or steps <= 0:
        return np.array([0, steps])
    length = max(1, math.floor(steps * jump / travel))
    return np.minimum(np.arange(math.ceil(steps / length) + 1) * length, steps)


@functools.lru_cache(maxsize=16)
def _box_weights(n: int, m: int):
    """(m, n) sparse matrix averaging n unit cells into m equal bins by overlap length (rows sum to
    1). Sparse on purpose: a dense BLAS product would wake BLAS threads that then spin against the
    FDTD kernels' threads between steps (3x slower stepping on 2 cores)."""
    edges = np.linspace(0.0, n, m + 1)
    lo, hi = edges[:-1, None], edges[1:, None]
    cells = np.arange(n)[None, :]
    overlap = np.clip(np.minimum(hi, cells + 1) - np.maximum(lo, cells), 0.0, None)
    return sparse.csr_matrix(overlap / overlap.sum(axis=1, keepdims=True))


class _Layout:
    """Centres and radii of a layout along a path, with the kinds and materials of ``base``, for the
    checks of :meth:`Simulation._check_cylinders` (no Cylinders validation)."""

    def __init__(self, centers, radii, base):
        self.centers, self.radii = centers, radii
        self.penetrable, self.sound_speed = base.penetrable, base.sound_speed


@dataclass(frozen=True, eq=False)
class Energies:
    """Energy signals of the steps advanced, in Pa^2 m^2: ``scattered`` E_sc, ``focus`` E_focus
    (over the simulation's focus rectangle, by default the quadrant x > 0, y > 0), ``incident`` (the
    incident field over the fluid region), at ``times`` s;
    ``frames`` (steps, S, S) float32 Omega's pressure after each step when recorded, else None."""

    times: np.ndarray
    scattered: np.ndarray
    focus: np.ndarray
    incident: np.ndarray
    frames: np.ndarray | None = None

    def __len__(self):
        return len(self.times)


class Simulation:
    """A running time-domain simulation on ``grid``.

    Args:
        grid: the staggered grid (:class:`Grid`).
        medium: the background fluid.
        source: the Gaussian source, or ``None`` for an undriven run.
        cylinders: initial cylinders or ``None``; their kinds are fixed for the run, their centres
            and radii move continuously with :meth:`run` (``velocities``, ``radius_rates``) or jump
            with :meth:`move_to`. Or :class:`scatter.Shapes`, their coefficients from their true
            boundaries (:mod:`scatter.fdtd.shape_cells`), which jump with :meth:`move_to` (centres and
            ``angles``) and move during :meth:`run` by sub-stepped jumps (``velocities``,
            ``angular_velocities``); shapes that are all circles run as the equivalent
            :class:`scatter.Cylinders`.
        incident: an :class:`~scatter.fdtd.incident.IncidentField` of the same grid and source;
            scattered energies are ``sum phi (p - p_inc)^2 dA``. Without it they are those of ``p``.
        dispersion_correction: scale stiffness (and source) for the drive frequency.
        pml_reflection: target reflection of the PML.
        focus: the :class:`~scatter.region.Rectangle` (m) of ``E_focus``, within Omega; ``None`` is the
            quadrant ``x > 0, y > 0`` of Omega. Cells its edges cut count with their area fraction:
            ``E_focus = sum fy_j fx_i phi (p - p_inc)^2 dA``, ``fx_i`` (``fy_j``) the fraction of cell
            column i's width (row j's height) inside the rectangle (:meth:`Grid.cell_fractions`).
    """

    def __init__(
        self,
        grid: Grid,
        medium: Medium,
        source: GaussianSource | None,
        cylinders: Cylinders | None = None,
        *,
        incident=None,
        dispersion_correction: bool = True,
        pml_reflection: float = DEFAULT_REFLECTION,
        focus: Rectangle | None = None,
    ):
        self.grid, self.medium, self.source = grid, medium, source
        self.focus, self._focus_args = self._focus_weights(focus)
        n = grid.n
        f32 = np.float32
        self.p = np.zeros((n, n), f32)
        self.px = np.zeros((n, n), f32)
        self.py = np.zeros((n, n), f32)
        self.vx = np.zeros((n, n + 1), f32)
        self.vy = np.zeros((n + 1, n), f32)
        self.step_index = 0

        w = 2 * math.pi * grid.frequency
        w_tilde = 2.0 / grid.dt * math.sin(w * grid.dt / 2.0)
        self.stiffness_scale = (w_tilde / w) ** 2 if dispersion_correction else 1.0
        self.source_scale = w_tilde / w if dispersion_correction else 1.0
        self._scale_k = grid.dt / grid.dx * self.stiffness_scale
        self._scale_b = grid.dt / grid.dx
        self.k0 = medium.density * medium.sound_speed**2
        self.kp = np.full((n, n), self._scale_k * self.k0, f32)
        self.bx = np.full((n, n + 1), self._scale_b / medium.density, f32)
        self.by = np.full((n + 1, n), self._scale_b / medium.density, f32)
        self.bx[:, [0, n]] = 0.0
        self.by[[0, n], :] = 0.0
        self.phi = np.ones((n, n), f32)
        self.wx = np.ones((n, n + 1), f32)
        self.wy = np.ones((n + 1, n), f32)
        self.openx = np.ones((n, n + 1), f32)
        self.openy = np.ones((n + 1, n), f32)
        self.apc, self.fpc, self.apf, self.fpf = pml_factors(grid, medium.sound_speed, pml_reflection)
        self._mats = (self.kp, self.bx, self.by, self.phi, self.wx, self.wy, self.openx, self.openy)
        self._state = (self.p, self.vx, self.vy)
        self._consts = (
            float(grid.origin),
            float(grid.dx),
            int(grid.n),
            float(self.k0),
            float(medium.density),
            float(self._scale_k),
            float(self._scale_b),
            float(grid.courant**2 / 1.9),
            float(soft_theta_min(grid.courant)),
        )

        no = grid.n_omega
        self._rows = [np.zeros(n) for _ in range(3)]
        self.incident = incident
        if incident is not None:
            incident.check_compatible(
                grid, source, medium, dispersion_correction=dispersion_correction, pml_reflection=pml_reflection
            )
        self._dft = None

        if isinstance(source, GaussianPulse) and dispersion_correction:
            raise ValueError(
                "a GaussianPulse is broadband and the dispersion correction is tuned to one frequency: pass "
                "dispersion_correction=False (and a grid fine enough for the pulse's top frequency)"
            )
        if source is not None:
            self._check_source(source)
            self._patch = source.patch(grid)
            self._source_gain = grid.dt * medium.sound_speed**2 * source.amplitude * self.source_scale

        self.cylinders = None
        self._arrays = None
        self._blend = False
        if isinstance(cylinders, Shapes) and cylinders.circular.all():
            cylinders = cylinders.bounding()  # circles: the exact disc fractions, bit for bit
        if cylinders is not None:
            self._blend = any(k != "penetrable" for k in cylinders.kind)
            self._arrays = CylinderArrays(cylinders, medium)  # of shapes: their circumscribed circles
            self._check_cylinders(cylinders)
            self.cylinders = cylinders
            if isinstance(cylinders, Shapes):
                check_resolved(cylinders, grid.dx)
                fill_shapes(cylinders, self._arrays, self._mats, self._consts)
            else:
                for box in self._boxes(self._arrays):
                    self._fill(box, self._arrays, adjust=False)
        self.last_energies = (0.0, 0.0, 0.0)
        self._no_frames = np.zeros((1, no, no), f32)
        self._no_dft = np.zeros((1, 1))
        self._no_cylinders = CylinderArgs(
            np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
        )
        self._still = MotionArgs(
            c0=np.zeros((0, 2)),
            r0=np.zeros(0),
            u=np.zeros((0, 2)),
            rdot=np.zeros(0),
            t0=0.0,
            reach=np.zeros(0),
            faces=np.zeros(0, dtype=np.bool_),
            parallel=True,
            moving=False,
        )
        if source is not None:
            j0, i0, patch = self._patch
            self._source_args = SourceArgs(
                active=True,
                j0=j0,
                i0=i0,
                patch=patch,
                gain=float(self._source_gain),
                omega=source.omega,
                ramp_time=source.ramp_time,
                pulse=isinstance(source, GaussianPulse),
                delay=getattr(source, "delay", 0.0),
                duration=getattr(source, "duration", 1.0),
            )
        else:
            self._source_args = SourceArgs(
                active=False,
                j0=0,
                i0=0,
                patch=np.zeros((1, 1)),
                gain=0.0,
                omega=1.0,
                ramp_time=1.0,
                pulse=False,
                delay=0.0,
                duration=1.0,
            )
        if incident is not None:
            self._incident_args = IncidentArgs(
                frames=incident.frames, n_transient=incident.n_transient, period=incident.period, active=True
            )
        else:
            self._incident_args = IncidentArgs(frames=self._no_frames, n_transient=1, period=1, active=False)

    # -- validation -----------------------------------------------------------------------------
    def _focus_weights(self, focus: Rectangle | None) -> tuple[Rectangle, FocusArgs]:
        """The focus rectangle (the quadrant for ``None``), checked to lie within Omega, and its cell
        weights and index ranges for the kernels."""
        g = self.grid
        h = g.half_width
        if focus is None:
            focus = Rectangle(0.0, h, 0.0, h)
        if not isinstance(focus, Rectangle):
            raise TypeError(f"focus must be a scatter.region.Rectangle (m) or None; got {type(focus).__name__}")
        slack = 1e-9 * h  # rounding of edges meant to lie on Omega's boundary
        bounds = (("x_min", focus.x_min), ("x_max", focus.x_max), ("y_min", focus.y_min), ("y_max", focus.y_max))
        outside = [f"{name} = {v:.10g} m" for name, v in bounds if abs(v) > h + slack]
        if outside:
            raise ValueError(
                f"the focus rectangle x in [{focus.x_min:g}, {focus.x_max:g}] m, y in [{focus.y_min:g}, {focus.y_max:g}] m "
                f"reaches outside Omega = [-{h:g}, {h:g}]^2 m ({', '.join(outside)} beyond |{h:g}| m): E_focus is measured "
                f"over Omega's cells only; clip the rectangle to [-{h:g}, {h:g}] m on both axes"
            )
        fx = g.cell_fractions(focus.x_min, focus.x_max)
        fy = g.cell_fractions(focus.y_min, focus.y_max)
        cols, rows = np.flatnonzero(fx), np.flatnonzero(fy)
        if not (cols.size and rows.size):
            raise ValueError(
                f"the focus rectangle x in [{focus.x_min:g}, {focus.x_max:g}] m, y in [{focus.y_min:g}, {focus.y_max:g}] m "
                f"covers no cell area of the grid (dx = {g.dx:.4g} m); make it wider than 1e-9 cells"
            )
        args = FocusArgs(fx=fx, fy=fy, i0=int(cols[0]), i1=int(cols[-1]) + 1, j0=int(rows[0]), j1=int(rows[-1]) + 1)
        return focus, args

    def _check_source(self, source: GaussianSource) -> None:
        g = self.grid
        reach = max(abs(v) for v in source.position) + source.support_radius
        if reach > g.half_width:
            raise ValueError(
                f"the source at {source.position} m with support radius {source.support_radius:.3g} m reaches into "
                f"the PML outside Omega = [-{g.half_width}, {g.half_width}]^2 m; keep it at least "
                f"{source.support_radius:.3g} m inside Omega"
            )

    def _check_cylinders(self, cylinders: Cylinders) -> None:
        """The layout (or, of shapes, their circumscribed circles) clear of the PML and the source, and
        no sound speed above the grid's ``c_max``."""
        g = self.grid
        margin = (BOX_MARGIN_CELLS + 2) * g.dx
        c, r = cylinders.centers, cylinders.radii
        noun, radius = ("shape", "circumscribed radius") if isinstance(cylinders, Shapes) else ("cylinder", "radius")
        outer = np.max(np.abs(c) + r[:, None], axis=1)
        bad = np.flatnonzero(outer > g.half_width - margin)
        if bad.size:
            j = bad[0]
            raise ValueError(
                f"{noun} {j} (centre {c[j].tolist()} m, {radius} {r[j]:.4g} m) reaches within {margin:.3g} m of the "
                f"PML at |x| = {g.half_width} m or into it; keep every {noun} at least {margin:.3g} m inside Omega"
            )
        if self.source is not None:
            clear = np.linalg.norm(c - np.array(self.source.position), axis=1) - r
            bad = np.flatnonzero(clear < self.source.clearance)
            if bad.size:
                j = bad[0]
                raise ValueError(
                    f"{noun} {j} (centre {c[j].tolist()} m, {radius} {r[j]:.4g} m) overlaps the source: its surface "
                    f"is {clear[j]:.3g} m from the source centre {list(self.source.position)} m, closer than "
                    f"{self.source.clearance:.3g} m (3 source widths)"
                )
        speeds = np.where(cylinders.penetrable, cylinders.sound_speed, 0.0)
        if np.nanmax(speeds) > g.c_max * (1 + 1e-12):
            j = int(np.nanargmax(speeds))
            raise ValueError(
                f"{noun} {j} has sound speed {speeds[j]:g} m/s, above the c_max = {g.c_max:g} m/s the grid's time step "
                f"was chosen for (Courant {g.courant:.3f}); build the grid with c_max={speeds[j]:g}, i.e. "
                f"dt <= {0.5 * g.dx / speeds[j]:.4g} s at Courant 0.5"
            )

    # -- geometry -------------------------------------------------------------------------------
    def _boxes(self, arrays: CylinderArrays) -> np.ndarray:
        """(M, 4) rows and columns (j0, j1, i0, i1) of the cells each cylinder can influence."""
        return cylinder_boxes(arrays.cx, arrays.cy, arrays.r, self.grid.origin, self.grid.dx)

    def _fill(self, box, arrays: CylinderArrays, adjust: bool) -> None:
        fill_box(box[0], box[1], box[2], box[3], arrays.as_record(), self._mats, self._state, self._consts, adjust)

    def move_to(self, centers, radii=None, *, angles=None) -> None:
        """Move (and resize) the cylinders; coefficients are rebuilt in a band around the old and new
        positions of each, and the state follows the geometry (see :func:`materials.fill_box`).

        Args:
            centers: (M, 2) new centres, m.
            radii: (M,) new radii of cylinders, m (None keeps them; shapes keep their size).
            angles: (M,) new rotations of shapes, rad (None keeps them; only for shapes).
        """
        if self.cylinders is None:
            raise ValueError("this simulation has no cylinders to move")
        if isinstance(self.cylinders, Shapes):
            self._move_shapes(centers, radii, angles)
            return
        if angles is not None:
            raise ValueError("angles= rotates shaped scatterers; these are cylinders (pass radii= to resize them)")
        new = self.cylinders.moved(centers, radii)
        self._check_cylinders(new)
        old = self._arrays
        arrays = old.moved(new.centers, new.radii)
        jump = np.hypot(arrays.cx - old.cx, arrays.cy - old.cy) + np.abs(arrays.r - old.r)  # outline shift bound
        reach = self._band_reach()
        old_boxes, new_boxes = self._boxes(old), self._boxes(arrays)
        for m in np.flatnonzero(jump > 0):
            if jump[m] <= BAND_MOVE * self.grid.dx:
                circle = np.array([arrays.cx[m], arrays.cy[m], arrays.r[m]])
                fill_band(
                    circle,
                    reach[m] + jump[m],
                    True,
                    arrays.kind[m] != RIGID,
                    arrays.as_record(),
                    self._mats,
                    self._state,
                    self._consts,
                )
            else:
                (a0, a1, a2, a3), (b0, b1, b2, b3) = old_boxes[m], new_boxes[m]
                self._fill((min(a0, b0), max(a1, b1), min(a2, b2), max(a3, b3)), arrays, adjust=True)
        self._arrays, self.cylinders = arrays, new

    # -- stepping -------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Time of the pressure field, s."""
        return self.step_index * self.grid.dt

    def step(self) -> tuple[float, float, float]:
        """Advance one step; return ``(E_sc, E_focus, E_inc)`` at the new time (Pa^2 m^2; E_focus over
        :attr:`focus`)."""
        e = self.run(1)
        return float(e.scattered[0]), float(e.focus[0]), float(e.incident[0])

    def run(
        self,
        steps: int,
        velocities=None,
        radius_rates=None,
        record_frames: bool = False,
        *,
        angular_velocities=None,
    ) -> Energies:
        """Advance ``steps`` steps, the cylinders moving at constant ``velocities`` (M, 2) m/s and
        ``radius_rates`` (M,) m/s (the robot's ``d' = a`` over an action), and return the energies of
        every step (and, with ``record_frames``, Omega's pressure after each as ``.frames``).

        The path is checked before it is taken (overlap, the PML, the source, at its end and at
        eight points along it); the material band of each moving cylinder is rebuilt every step.

        Shapes (:class:`scatter.Shapes`) move at ``velocities`` and turn at ``angular_velocities``
        (M,) rad/s by jumps (:meth:`move_to`): the run is cut into sub-runs of equal length (the last
        shorter), the longest over which no point of any boundary travels more than ``SHAPE_JUMP`` cells
        (``(|u| + |w| R) tau <= SHAPE_JUMP dx``, ``R`` the circumscribed radius), each taken at the
        path's place at its middle (the midpoint rule: the boundary's error in place is at most
        ``SHAPE_JUMP / 2`` cells; at most one jump per step); the shapes end at the path's end. Every
        place is checked before the first step.
        """
        steps = int(steps)
        if steps < 0:
            raise ValueError(f"steps must be non-negative; got {steps}")
        if isinstance(self.cylinders, Shapes) and (velocities is not None or angular_velocities is not None):
            return self._run_shapes(steps, velocities, radius_rates, angular_velocities, record_frames)
        if angular_velocities is not None:
            raise ValueError(
                "angular_velocities turns shaped scatterers (scatter.Shapes); "
                + ("this simulation has no cylinders" if self.cylinders is None else "these are circular cylinders")
            )
        moving = velocities is not None or radius_rates is not None
        if moving:
            motion, final = self._plan_motion(steps, velocities, radius_rates)
        else:
            motion, final = self._still, None
        g = self.grid
        no = g.n_omega
        out = np.empty((steps, 4))
        if record_frames:
            frames = FrameArgs(array=np.empty((steps, no, no), np.float32), active=True)
        else:
            frames = FrameArgs(array=self._no_frames, active=False)
        if self._dft is not None:
            dft = DftArgs(re=self._dft[0], im=self._dft[1], active=True)
        else:
            dft = DftArgs(re=self._no_dft, im=self._no_dft, active=False)
        cyl = self._arrays.as_record() if self._arrays is not None else self._no_cylinders
        advance(
            n=steps,
            step0=self.step_index,
            dt=g.dt,
            state=self._state,
            split=(self.px, self.py),
            mats=self._mats,
            pml=PmlArgs(a_centres=self.apc, f_centres=self.fpc, a_faces=self.apf, f_faces=self.fpf),
            npml=g.n_pml,
            source=self._source_args,
            incident=self._incident_args,
            motion=motion,
            cyl=cyl,
            consts=self._consts,
            blend=self._blend,
            rows=tuple(self._rows),
            out=out,
            dft=dft,
            frames=frames,
            focus=self._focus_args,
        )
        self.step_index += steps
        if self._dft is not None:
            self._dft[2] += steps
        if final is not None:
            self.cylinders = final
        if steps and not np.isfinite(out[:, 1:]).all():
            raise FloatingPointError(f"the simulation produced non-finite energies by t = {self.time:.4g} s")
        if steps:
            self.last_energies = tuple(out[-1, 1:])
        return Energies(out[:, 0], out[:, 1], out[:, 2], out[:, 3], frames.array if record_frames else None)

    def _move_shapes(self, centers, radii, angles) -> None:
        """Jump the shapes to ``centers`` and ``angles``: every coefficient of their old and new boxes
        is rebuilt from the polygons, the state following (:func:`shape_cells.fill_shapes`)."""
        if radii is not None:
            raise ValueError("shaped scatterers keep their size: pass centers (and angles=), not radii")
        new = self.cylinders.moved(centers, angles)
        self._check_cylinders(new)
        arrays = CylinderArrays(new, self.medium)
        fill_shapes(new, arrays, self._mats, self._consts, state=self._state, reset=self._boxes(self._arrays))
        self._arrays, self.cylinders = arrays, new

    def _rates(self, velocities, rates, name, unit):
        """``velocities`` (M, 2) m/s and a per-scatterer ``rates`` (M,) in ``unit`` (zeros for None),
        validated."""
        m = len(self.cylinders)
        u = np.zeros((m, 2)) if velocities is None else np.array(velocities, dtype=float)
        r = np.zeros(m) if rates is None else np.array(rates, dtype=float)
        if u.shape != (m, 2) or r.shape != (m,) or not (np.isfinite(u).all() and np.isfinite(r).all()):
            raise ValueError(
                f"velocities must be finite (M, 2) = ({m}, 2) m/s and {name} finite ({m},) {unit}; "
                f"got shapes {u.shape} and {r.shape}"
            )
        return u, r

    def _run_shapes(self, steps, velocities, radius_rates, angular_velocities, record_frames) -> Energies:
        """:meth:`run` for moving shapes: sub-runs between jumps (see there)."""
        if radius_rates is not None:
            raise ValueError(
                "shaped scatterers keep their size: pass velocities= and angular_velocities=, not radius_rates"
            )
        shapes = self.cylinders
        u, w = self._rates(velocities, angular_velocities, "angular_velocities", "rad/s")
        duration = steps * self.grid.dt
        travel = float(np.max((np.hypot(u[:, 0], u[:, 1]) + np.abs(w) * shapes.radii) * duration, initial=0.0))
        parts = travel > 0 and steps > 0  # whether the shapes jump at all
        bounds = sub_runs(steps, travel / self.grid.dx, SHAPE_JUMP)
        t_mid = 0.5 * (bounds[:-1] + bounds[1:]) * self.grid.dt if parts else np.zeros(0)
        places = [(shapes.centers + u * t, shapes.angles + w * t) for t in [*t_mid, duration]]
        for k, (c, a) in enumerate(places):  # the whole path before the first step
            try:
                self._check_cylinders(shapes.moved(c, a))
            except ValueError as exc:
                when = t_mid[k] if k < len(t_mid) else duration
                raise ValueError(f"the commanded motion breaks the layout {when:.4g} s into it: {exc}") from None
        records = []
        for k in range(len(bounds) - 1):
            if parts:
                self._move_shapes(places[k][0], None, places[k][1])
            records.append(self.run(int(bounds[k + 1] - bounds[k]), record_frames=record_frames))
        if parts:
            self._move_shapes(places[-1][0], None, places[-1][1])
        cat = [np.concatenate([getattr(r, f) for r in records]) for f in ("times", "scattered", "focus", "incident")]
        frames = np.concatenate([r.frames for r in records]) if record_frames else None
        return Energies(*cat, frames)

    def _plan_motion(self, steps, velocities, radius_rates):
        if self.cylinders is None:
            raise ValueError("this simulation has no cylinders to move")
        if isinstance(self.cylinders, Shapes):
            raise ValueError(
                "shaped scatterers keep their size: pass velocities= and angular_velocities=, not radius_rates"
            )
        m = len(self.cylinders)
        u, rdot = self._rates(velocities, radius_rates, "radius_rates", "m/s")
        c0, r0 = self.cylinders.centers.copy(), self.cylinders.radii.copy()
        duration = steps * self.grid.dt
        # the path at eight points at once (pairwise overlap, positive radii), then the end
        # layout in full (Cylinders' own checks, the PML, the source)
        tau = duration * np.linspace(0.125, 1.0, 8)[:, None]
        centers = c0[None] + u[None] * tau[..., None]  # (8, M, 2)
        radii = r0[None] + rdot[None] * tau  # (8, M)
        i, j = np.triu_indices(m, 1)
        gaps = np.linalg.norm(centers[:, i] - centers[:, j], axis=-1) - radii[:, i] - radii[:, j]
        bad = np.argwhere(gaps <= 0) if gaps.size else np.zeros((0, 2), int)
        if bad.size or (radii <= 0).any():
            when = tau[bad[0, 0], 0] if bad.size else tau[np.argwhere(radii <= 0)[0, 0], 0]
            what = f"cylinders {i[bad[0, 1]]} and {j[bad[0, 1]]} overlap" if bad.size else "a radius reaches zero"
            raise ValueError(f"the commanded motion breaks the layout {when:.4g} s into it: {what}")
        for k in range(7):
            self._check_cylinders(_Layout(centers[k], radii[k], self.cylinders))
        try:
            final = self.cylinders.moved(centers[-1], radii[-1])
        except ValueError as exc:
            raise ValueError(f"the commanded motion breaks the layout at its end: {exc}") from None
        self._check_cylinders(final)
        reach = self._band_reach()
        parallel = not (self._arrays.kind == RIGID).any()  # rigid re-seeding reads neighbouring rows
        motion = MotionArgs(
            c0=c0,
            r0=r0,
            u=u,
            rdot=rdot,
            t0=self.time,
            reach=reach,
            faces=self._face_updates(),
            parallel=parallel,
            moving=True,
        )
        return motion, final

    def _band_reach(self) -> np.ndarray:
        """(M,) half-width in m, beyond the outline's own shift, of the band a small move can change:
        a cell cut by the outline (half-diagonal 0.71 dx), or near rigid and soft ones the 2.5 dx
        order blend."""
        return self.grid.dx * np.where(self._arrays.kind == PENETRABLE, 0.75, 2.6)

    def _face_updates(self) -> np.ndarray:
        """(M,) whether moving each cylinder changes face coefficients (all but penetrable cylinders
        of the background's density)."""
        a = self._arrays
        return ~((a.kind == PENETRABLE) & (a.rho == self.medium.density))

    # -- outputs --------------------------------------------------------------------------------
    def pressure(self) -> np.ndarray:
        """Total pressure over Omega's cells, (n_omega, n_omega) float32 copy, rows = y."""
        o = self.grid.omega
        return self.p[o, o].copy()

    def scattered_pressure(self) -> np.ndarray:
        """``p - p_inc`` over Omega (needs the incident field)."""
        if self.incident is None:
            raise ValueError("the scattered field needs the incident field: pass incident= to the Simulation")
        return self.pressure() - self.incident.frame(self.step_index)

    def sensor_image(self, shape=(64, 64), field: str = "total") -> np.ndarray:
        """What a sensor array over Omega sees: the ``"total"`` (or ``"scattered"``) pressure averaged
        over each pixel of a ``shape`` = (rows, cols) image of Omega (an exact box filter: pixel
        ``(a, b)`` is the area mean over its square; rows run along y). float32 (rows, cols)."""
        field_values = (
            self.pressure() if field == "total" else self.scattered_pressure() if field == "scattered" else None
        )
        if field_values is None:
            raise ValueError(f"unknown field {field!r}; valid fields are ['scattered', 'total']")
        rows, cols = (int(v) for v in shape)
        if rows < 1 or cols < 1 or rows > self.grid.n_omega or cols > self.grid.n_omega:
            raise ValueError(f"image shape must lie between 1 and {self.grid.n_omega} pixels per side; got {shape}")
        ay, ax = _box_weights(self.grid.n_omega, rows), _box_weights(self.grid.n_omega, cols)
        return np.asarray((ax @ (ay @ field_values.astype(np.float64)).T).T, dtype=np.float32)

    def start_dft(self) -> None:
        """Start (or restart) the single-bin DFT of the pressure at the drive frequency."""
        n = self.grid.n
        self._dft = [np.zeros((n, n)), np.zeros((n, n)), 0]

    def dft_amplitude(self) -> np.ndarray:
        """Complex amplitude ``P`` of ``p = Re[P e^{-i w t}]`` over Omega from the steps since
        :meth:`start_dft` (which must span an integer number of periods): ``(2/N) sum p e^{i w t_n}``."""
        if self._dft is None or self._dft[2] == 0:
            raise ValueError("no DFT accumulated: call start_dft() and advance whole periods")
        count = self._dft[2]
        if count % self.grid.steps_per_period:
            raise ValueError(
                f"the DFT spans {count} steps, not a whole number of periods of {self.grid.steps_per_period} steps"
            )
        o = self.grid.omega
        return (2.0 / count) * (self._dft[0][o, o] + 1j * self._dft[1][o, o])
