"""The staggered grid of the time-domain solver, derived from the scenario.

Pressure lives at cell centres ``(x_i, y_j) = (x0 + (i + 1/2) dx, y0 + (j + 1/2) dx)``, the x velocity
on vertical faces ``x0 + i dx`` and the y velocity on horizontal faces (a Yee-type staggering);
time is leapfrogged, pressure at integer steps ``t_n = n dt`` and velocities at half steps.
Omega ``[-h, h]^2`` is covered exactly by an even number of cells (so that the focus quadrant
``x > 0, y > 0`` is a union of cells), the PML lies outside it.

Defaults follow from the physics (as in jwave): ``dx = lambda0 / ppw`` rounded so Omega holds an
integer number of cells, ``dt <= courant dx / c_max`` rounded down so that a source period holds an
integer number of steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Grid", "STABILITY_LIMIT", "MIN_POINTS_PER_WAVELENGTH"]

#: 2D leapfrog with the (9/8, -1/24) staggered stencil is stable for c dt / dx below
#: 1 / (sqrt(2) (9/8 + 1/24)) (von Neumann analysis; Levander 1988, Geophysics 53).
STABILITY_LIMIT = 1.0 / (math.sqrt(2.0) * (9.0 / 8.0 + 1.0 / 24.0))
#: Below this the 4th-order scheme's dispersion error exceeds a few per cent per wavelength.
MIN_POINTS_PER_WAVELENGTH = 8.0
MIN_PML_CELLS = 20


@dataclass(frozen=True)
class Grid:
    """A square staggered grid over Omega plus a PML frame.

    Attributes:
        dx: cell size in m.
        dt: time step in s.
        n_omega: cells across Omega per axis (even).
        n_pml: PML cells on each side.
        half_width: Omega = [-half_width, half_width]^2 in m.
        frequency: drive frequency in Hz.
        steps_per_period: ``1 / (frequency dt)``, an integer.
        c_max: the fastest sound speed the grid was sized for, m/s.
    """

    dx: float
    dt: float
    n_omega: int
    n_pml: int
    half_width: float
    frequency: float
    steps_per_period: int
    c_max: float

    def __post_init__(self):
        if self.n_omega % 2:
            raise ValueError(f"n_omega must be even so the focus quadrant is a union of cells; got {self.n_omega}")
        if self.n_pml < MIN_PML_CELLS:
            raise ValueError(f"the PML needs at least {MIN_PML_CELLS} cells; got {self.n_pml}")
        if self.courant > STABILITY_LIMIT:
            raise ValueError(
                f"time step dt = {self.dt:.4g} s gives a Courant number c_max dt / dx = {self.courant:.4f} above the "
                f"stability limit {STABILITY_LIMIT:.4f} of the 4th-order leapfrog scheme; the largest stable step is "
                f"dt = {STABILITY_LIMIT * self.dx / self.c_max:.4g} s (default: Courant 0.5)"
            )

    @classmethod
    def for_domain(
        cls,
        half_width: float,
        frequency: float,
        sound_speed: float,
        *,
        points_per_wavelength: float = 20.0,
        courant: float = 0.5,
        pml_cells: int = MIN_PML_CELLS,
        c_max: float | None = None,
    ) -> "Grid":
        """Derive the grid from the physics.

        Args:
            half_width: Omega's half width in m.
            frequency: drive frequency in Hz.
            sound_speed: background sound speed c0 in m/s (sets the wavelength).
            points_per_wavelength: cells per background wavelength, >= 8 (default 20).
            courant: target ``c_max dt / dx`` (default 0.5, limit ~0.606); the step is rounded down
                to an integer number of steps per period.
            pml_cells: PML thickness in cells, >= 20.
            c_max: the fastest sound speed present (default c0).
        """
        if not (np.isfinite(points_per_wavelength) and points_per_wavelength >= MIN_POINTS_PER_WAVELENGTH):
            raise ValueError(
                f"{points_per_wavelength!r} points per wavelength is too coarse for the 4th-order scheme; "
                f"use at least {MIN_POINTS_PER_WAVELENGTH:g} (default 20)"
            )
        if not (np.isfinite(courant) and 0 < courant <= STABILITY_LIMIT):
            raise ValueError(
                f"Courant number {courant!r} must lie in (0, {STABILITY_LIMIT:.4f}] (the 2D stability limit of the "
                "4th-order leapfrog scheme); the default is 0.5"
            )
        for name, v in (("half_width", half_width), ("frequency", frequency), ("sound_speed", sound_speed)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite; got {v!r}")
        c_max = sound_speed if c_max is None else float(c_max)
        wavelength = sound_speed / frequency
        n = math.ceil(2 * half_width / (wavelength / points_per_wavelength))
        n += n % 2
        dx = 2 * half_width / n
        period = 1.0 / frequency
        steps = math.ceil(period / (courant * dx / c_max))
        return cls(
            dx=dx,
            dt=period / steps,
            n_omega=n,
            n_pml=int(pml_cells),
            half_width=float(half_width),
            frequency=float(frequency),
            steps_per_period=steps,
            c_max=c_max,
        )

    @classmethod
    def from_world(cls, world, **options) -> "Grid":
        """The grid of a :class:`control.scenarios.World` (Omega, frequency, c0)."""
        return cls.for_domain(world.half_width, world.frequency, world.medium.sound_speed, **options)

    @property
    def n(self) -> int:
        """Cells per axis including the PML."""
        return self.n_omega + 2 * self.n_pml

    @property
    def courant(self) -> float:
        return self.c_max * self.dt / self.dx

    @property
    def points_per_wavelength(self) -> float:
        return self.c_max / self.frequency / self.dx

    @property
    def origin(self) -> float:
        """Coordinate of the grid's lower-left corner (both axes), m."""
        return -self.half_width - self.n_pml * self.dx

    @property
    def centers(self) -> np.ndarray:
        """Cell-centre coordinates (n,) in m (pressure nodes, either axis)."""
        return self.origin + (np.arange(self.n) + 0.5) * self.dx

    @property
    def faces(self) -> np.ndarray:
        """Face coordinates (n + 1,) in m (velocity nodes along their own axis)."""
        return self.origin + np.arange(self.n + 1) * self.dx

    @property
    def omega(self) -> slice:
        """Index range of Omega's cells along either axis."""
        return slice(self.n_pml, self.n_pml + self.n_omega)

    @property
    def omega_centers(self) -> np.ndarray:
        return self.centers[self.omega]

    def cell_fractions(self, lo: float, hi: float) -> np.ndarray:
        """Fraction of each of Omega's cells, along either axis, that lies in ``[lo, hi]`` (m).

        ``w_i = clip(min(hi, x_i + dx/2) - max(lo, x_i - dx/2), 0, dx) / dx`` for the cell centres
        ``x_i``, evaluated in cell units with ``lo`` and ``hi`` snapped onto a face within 1e-9 cells,
        so an interval that ends on faces gets weights exactly 1 or 0. Returns (n_omega,) float64 in [0, 1].
        """
        edges = []
        for v in (lo, hi):
            u = (v + self.half_width) / self.dx  # in cells from Omega's lower edge
            edges.append(float(round(u)) if abs(u - round(u)) <= 1e-9 * max(1.0, abs(u)) else u)
        cells = np.arange(self.n_omega, dtype=float)
        return np.clip(np.minimum(edges[1], cells + 1.0) - np.maximum(edges[0], cells), 0.0, 1.0)

    def index_of(self, x: float) -> int:
        """Index of the cell containing coordinate x."""
        return int(math.floor((x - self.origin) / self.dx))

    def steps(self, duration: float) -> int:
        """Number of steps in ``duration`` s (rounded to the nearest step)."""
        return int(round(duration / self.dt))
