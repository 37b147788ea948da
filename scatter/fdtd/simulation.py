"""Time stepping of 2D acoustics with (moving) cylinders, energies, snapshots and steady state.

First-order pressure-velocity form on the staggered grid of :mod:`scatter.fdtd.grid`:

    p_t = -K div v + c0^2 A g(x) Q(t),      v_t = -b grad p,     (K = rho c^2, b = 1/rho)

leapfrogged in time (velocities at half steps). With the single-frequency dispersion correction
the stiffness is scaled by ``(w~ / w)^2``, ``w~ = (2 / dt) sin(w dt / 2)``, so that the discrete
time derivative of a pure tone matches the continuous one, and the source by ``w~ / w`` so that the
steady amplitude is that of the continuous equation.
"""

from __future__ import annotations

import math

import numpy as np

from ..cylinders import Cylinders
from ..medium import Medium
from .grid import Grid
from .kernels import accumulate_dft, add_source, pressure_kernel, velocity_kernel
from .materials import BOX_MARGIN_CELLS, CylinderArrays, energy_correction, fill_box
from .pml import DEFAULT_REFLECTION, pml_factors
from .source import GaussianSource

__all__ = ["Simulation", "Energies"]


class Energies:
    """Energy signals of the steps advanced, in Pa^2 m^2: ``scattered`` E_sc, ``focus`` E_focus
    (quadrant x > 0, y > 0), ``incident`` (the incident field over the fluid region), at ``times`` s."""

    def __init__(self, times, scattered, focus, incident):
        self.times, self.scattered, self.focus, self.incident = times, scattered, focus, incident

    def __len__(self):
        return len(self.times)


class Simulation:
    """A running time-domain simulation on ``grid``.

    Args:
        grid: the staggered grid (:class:`Grid`).
        medium: the background fluid.
        source: the Gaussian source, or ``None`` for an undriven run.
        cylinders: initial cylinders or ``None``; their kinds are fixed for the run, their centres
            and radii may change with :meth:`move_to`.
        incident: an :class:`~scatter.fdtd.incident.IncidentField` of the same grid and source;
            scattered energies are ``sum phi (p - p_inc)^2 dA``. Without it they are those of ``p``.
        dispersion_correction: scale stiffness (and source) for the drive frequency.
        pml_reflection: target reflection of the PML.
    """

    def __init__(self, grid: Grid, medium: Medium, source: GaussianSource | None, cylinders: Cylinders | None = None,
                 *, incident=None, dispersion_correction: bool = True, pml_reflection: float = DEFAULT_REFLECTION):
        self.grid, self.medium, self.source = grid, medium, source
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
        self.wp = np.ones((n, n), f32)
        self.wx = np.ones((n, n + 1), f32)
        self.wy = np.ones((n + 1, n), f32)
        self.openx = np.ones((n, n + 1), f32)
        self.openy = np.ones((n + 1, n), f32)
        self.apc, self.fpc, self.apf, self.fpf = pml_factors(grid, medium.sound_speed, pml_reflection)

        no = grid.n_omega
        self._rows = [np.zeros(n) for _ in range(3)]
        self._zero_frame = np.zeros((no, no), f32)
        self.incident = incident
        if incident is not None:
            incident.check_compatible(grid, source, dispersion_correction=dispersion_correction,
                                      pml_reflection=pml_reflection)
        self._dft = None

        if source is not None:
            self._check_source(source)
            self._patch = source.patch(grid)
            self._source_gain = grid.dt * medium.sound_speed**2 * source.amplitude * self.source_scale

        self.cylinders = None
        self._arrays = None
        self._blend = False
        if cylinders is not None:
            self._blend = any(k != "penetrable" for k in cylinders.kind)
            self._arrays = CylinderArrays(cylinders, medium)
            self._check_cylinders(cylinders)
            self.cylinders = cylinders
            for box in self._boxes(self._arrays):
                self._fill(box, self._arrays, adjust=False)
        self._velocity = velocity_kernel(self._blend)
        self._pressure = pressure_kernel(self._blend)
        self.last_energies = (0.0, 0.0, 0.0)

    # -- validation -----------------------------------------------------------------------------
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
        g = self.grid
        margin = (BOX_MARGIN_CELLS + 2) * g.dx
        c, r = cylinders.centers, cylinders.radii
        outer = np.max(np.abs(c) + r[:, None], axis=1)
        bad = np.flatnonzero(outer > g.half_width - margin)
        if bad.size:
            j = bad[0]
            raise ValueError(
                f"cylinder {j} (centre {c[j].tolist()} m, radius {r[j]:.4g} m) reaches within {margin:.3g} m of the PML "
                f"at |x| = {g.half_width} m or into it; keep every cylinder at least {margin:.3g} m inside Omega"
            )
        if self.source is not None:
            clear = np.linalg.norm(c - np.array(self.source.position), axis=1) - r
            bad = np.flatnonzero(clear < self.source.clearance)
            if bad.size:
                j = bad[0]
                raise ValueError(
                    f"cylinder {j} (centre {c[j].tolist()} m, radius {r[j]:.4g} m) overlaps the source: its surface is "
                    f"{clear[j]:.3g} m from the source centre {list(self.source.position)} m, closer than "
                    f"{self.source.clearance:.3g} m (3 source widths)"
                )
        speeds = np.where(cylinders.penetrable, cylinders.sound_speed, 0.0)
        if np.nanmax(speeds) > g.c_max * (1 + 1e-12):
            j = int(np.nanargmax(speeds))
            raise ValueError(
                f"cylinder {j} has sound speed {speeds[j]:g} m/s, above the c_max = {g.c_max:g} m/s the grid's time step "
                f"was chosen for (Courant {g.courant:.3f}); build the grid with c_max={speeds[j]:g}, i.e. "
                f"dt <= {0.5 * g.dx / speeds[j]:.4g} s at Courant 0.5"
            )

    # -- geometry -------------------------------------------------------------------------------
    def _boxes(self, arrays: CylinderArrays) -> list[tuple[int, int, int, int]]:
        g = self.grid
        boxes = []
        for cx, cy, r in zip(arrays.cx, arrays.cy, arrays.r):
            reach = r + BOX_MARGIN_CELLS * g.dx
            boxes.append((g.index_of(cy - reach) - 1, g.index_of(cy + reach) + 2,
                          g.index_of(cx - reach) - 1, g.index_of(cx + reach) + 2))
        return boxes

    def _fill(self, box, arrays: CylinderArrays, adjust: bool) -> None:
        g = self.grid
        fill_box(box[0], box[1], box[2], box[3], g.origin, g.dx, g.n, arrays.cx, arrays.cy, arrays.r, arrays.kind,
                 arrays.stiffness, arrays.rho, self.k0, self.medium.density, self._scale_k, self._scale_b,
                 g.courant**2 / 1.9, self.kp, self.bx, self.by, self.phi, self.wp, self.wx, self.wy, self.openx, self.openy,
                 self.p, self.vx, self.vy, adjust)

    def move_to(self, centers, radii=None) -> None:
        """Move (and resize) the cylinders; coefficients are rebuilt in a band around the old and new
        positions of each, and the state follows the geometry (see :func:`materials.fill_box`)."""
        if self.cylinders is None:
            raise ValueError("this simulation has no cylinders to move")
        radii = self.cylinders.radii if radii is None else radii
        new = self.cylinders.with_centers(centers) if radii is self.cylinders.radii else \
            self.cylinders.with_centers(centers).with_radii(radii)
        self._check_cylinders(new)
        arrays = self._arrays.moved(new.centers, new.radii)
        for old_box, new_box in zip(self._boxes(self._arrays), self._boxes(arrays)):
            box = (min(old_box[0], new_box[0]), max(old_box[1], new_box[1]),
                   min(old_box[2], new_box[2]), max(old_box[3], new_box[3]))
            self._fill(box, arrays, adjust=True)
        self._arrays, self.cylinders = arrays, new

    # -- stepping -------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Time of the pressure field, s."""
        return self.step_index * self.grid.dt

    def step(self) -> tuple[float, float, float]:
        """Advance one step; return ``(E_sc, E_focus, E_inc)`` at the new time (Pa^2 m^2)."""
        g = self.grid
        self._velocity(self.p, self.vx, self.vy, self.bx, self.by, self.wx, self.wy,
                       self.apf, self.fpf, self.apf, self.fpf)
        if self.source is not None:
            q = float(self.source.time_integral((self.step_index + 0.5) * g.dt))
            if q != 0.0:
                j0, i0, patch = self._patch
                add_source(self.p, j0, i0, patch, self._source_gain * q)
        self.step_index += 1
        frame = self.incident.frame(self.step_index) if self.incident is not None else self._zero_frame
        e_sc, e_fo, e_in = self._rows
        self._pressure(self.p, self.px, self.py, self.vx, self.vy, self.kp, self.wp,
                       self.apc, self.fpc, self.apc, self.fpc, g.n_pml, frame, e_sc, e_fo, e_in)
        sc, fo, inc = e_sc.sum(), e_fo.sum(), e_in.sum()
        if self._arrays is not None:
            boxes = np.array(self._boxes(self._arrays), dtype=np.int64)
            dsc, dfo, dinc = energy_correction(boxes, g.n_pml, g.n_omega, self.phi, self.p, frame)
            sc, fo, inc = sc - dsc, fo - dfo, inc - dinc
        area = g.dx * g.dx
        self.last_energies = (sc * area, fo * area, inc * area)
        if self._dft is not None:
            wt = 2 * math.pi * g.frequency * self.time
            accumulate_dft(self.p, self._dft[0], self._dft[1], math.cos(wt), math.sin(wt))
            self._dft[2] += 1
        return self.last_energies

    def run(self, steps: int, trajectory=None, on_step=None) -> Energies:
        """Advance ``steps`` steps and return the energy signals of each.

        Args:
            steps: number of steps.
            trajectory: optional ``f(t) -> (centers (M, 2), radii (M,))`` giving the cylinders at time
                ``t``; applied before each step (the robot's continuous motion).
            on_step: optional callback ``f(simulation)`` after each step.
        """
        out = np.empty((steps, 4))
        for s in range(steps):
            if trajectory is not None:
                centers, radii = trajectory(self.time)
                self.move_to(centers, radii)
            e = self.step()
            out[s] = (self.time, *e)
            if on_step is not None:
                on_step(self)
        if not np.isfinite(out).all():
            raise FloatingPointError(f"the simulation produced non-finite energies by t = {self.time:.4g} s")
        return Energies(out[:, 0], out[:, 1], out[:, 2], out[:, 3])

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
            raise ValueError(f"the DFT spans {count} steps, not a whole number of periods of "
                             f"{self.grid.steps_per_period} steps")
        o = self.grid.omega
        return (2.0 / count) * (self._dft[0][o, o] + 1j * self._dft[1][o, o])
