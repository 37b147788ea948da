"""Frequency-domain answers from the time-domain solver: run to steady state, take the amplitude.

``solve_steady`` (``scatter.fdtd.solve_steady``) is what ``scatter.solve(..., method="fdtd")`` runs;
its :class:`FDTDSolution` holds fields on a grid, not the multipole coefficients of a
:class:`scatter.Solution`, so it is no entry of :data:`scatter.SOLVERS`. The line source becomes the
scenario's Gaussian source with its Fourier factor divided out, so the returned fields are in the
same convention as the T-matrix solution: a designer can solve a layout twice and compare.

The steady amplitude is a single-bin DFT ``P = (2/N) sum_n p(t_n) e^{i w t_n}`` over whole periods,
accumulated in float64, in windows of ``window_periods`` periods after the incident field's
transient; the run stops when the scattered amplitude of consecutive windows agrees to ``tol``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from .._checks import points_array
from ..cylinders import Cylinders
from ..region import Rectangle
from ..shapes import Shapes
from ..sources import LineSource
from .grid import Grid
from .incident import IncidentField
from .simulation import Simulation
from .source import GaussianSource

__all__ = ["solve_steady", "FDTDSolution"]

#: Defaults of :func:`solve_steady`'s domain: the half-width (m) of the square it resolves and the
#: Gaussian width (m) of a point source. They are the project's world's (``control.scenarios.World``:
#: Omega = [-15, 15]^2 m, sigma = 0.3 m), written here so that the solver depends on no scenario.
DOMAIN_HALF_WIDTH = 15.0
SOURCE_WIDTH = 0.3


class FDTDSolution:
    """Steady-state complex amplitudes from the FDTD solver, on Omega's cell centres.

    Attributes:
        grid: the :class:`~scatter.fdtd.grid.Grid`.
        x: (n_omega,) cell-centre coordinates of Omega along either axis, m.
        total_field, incident_field, scattered_field: complex (n_omega, n_omega) amplitudes, rows = y.
        fluid_fraction: (n_omega, n_omega) fluid area fraction of each cell.
        windows: relative change of the scattered amplitude between consecutive DFT windows.
        steps: time steps of the total run.
    """

    method = "fdtd"

    def __init__(self, cylinders, source, frequency, medium, grid, total, incident, fluid_fraction, windows, steps):
        self.cylinders, self.source, self.frequency, self.medium = cylinders, source, frequency, medium
        self.wavenumber = medium.wavenumber(frequency)
        self.grid = grid
        self.x = grid.omega_centers
        self.total_field, self.incident_field = total, incident
        self.scattered_field = total - incident
        self.fluid_fraction = fluid_fraction
        self.windows, self.steps = windows, steps
        self._interp = {}

    def __repr__(self):
        return (
            f"FDTDSolution(M={len(self.cylinders)}, frequency={self.frequency} Hz, dx={self.grid.dx:.4g} m, "
            f"{self.steps} steps, last window change {self.windows[-1]:.2e})"
        )

    def _sample(self, name: str, points) -> np.ndarray:
        pts = points_array(points)
        h = self.grid.half_width
        lo, hi = self.x[0], self.x[-1]
        bad = np.flatnonzero((pts < lo).any(axis=1) | (pts > hi).any(axis=1))
        if bad.size:
            raise ValueError(
                f"FDTD fields are known over Omega's cell centres, [{lo:.4g}, {hi:.4g}]^2 m "
                f"(Omega = [-{h}, {h}]^2); point {bad[0]} at {pts[bad[0]].tolist()} m is outside"
            )
        if name not in self._interp:
            field = getattr(self, f"{name}_field")
            if name != "incident":
                field = _extend_into_bodies(field, self.x, self.cylinders)
            self._interp[name] = (
                RegularGridInterpolator((self.x, self.x), field.real.T, method="cubic"),
                RegularGridInterpolator((self.x, self.x), field.imag.T, method="cubic"),
            )
        re, im = self._interp[name]
        return re(pts) + 1j * im(pts)

    def total(self, points) -> np.ndarray:
        """Total pressure amplitude (P,) at points (P, 2) m in Omega (cubic interpolation)."""
        return self._sample("total", points)

    def incident(self, points) -> np.ndarray:
        """Incident pressure amplitude (P,) at points (P, 2) m in Omega."""
        return self._sample("incident", points)

    def scattered(self, points) -> np.ndarray:
        """Scattered pressure amplitude (P,) at points (P, 2) m in the fluid part of Omega."""
        pts = points_array(points)
        what = "points where the scattered field is evaluated"
        if isinstance(self.cylinders, Shapes):  # the grid knows the field up to the true boundary
            inside = self.cylinders.containing(pts)
            bad = np.flatnonzero(inside >= 0)
            if bad.size:
                i, j = bad[0], inside[bad[0]]
                raise ValueError(
                    f"{what} must lie in the fluid; {bad.size} point(s) are inside a shape, e.g. point {i} at "
                    f"{pts[i].tolist()} m is inside shape {j} ({self.cylinders.curves[j]!r} at "
                    f"{self.cylinders.centers[j].tolist()} m)"
                )
        else:
            self.cylinders.require_outside(pts, what)
        return self._sample("scattered", pts)

    def energy(self, region=None) -> float:
        """``(1/2) integral |P_sc|^2 dA`` over the fluid part of Omega (cell quadrature with fluid
        fractions), or of ``region``, in Pa^2 m^2.

        ``region`` is a :class:`~scatter.region.Rectangle` (m), whose cut cells count with their area
        fraction in it as in :class:`Simulation`'s ``E_focus``, ``(1/2) sum fy_j fx_i phi |P_sc|^2 dA``
        (the part in Omega), or a mask function of points (P, 2) m applied at the cell centres.
        """
        w = self.fluid_fraction * self.grid.dx**2
        if isinstance(region, Rectangle):
            g = self.grid
            w = w * np.outer(g.cell_fractions(region.y_min, region.y_max), g.cell_fractions(region.x_min, region.x_max))
        elif region is not None:
            xx, yy = np.meshgrid(self.x, self.x)
            w = w * region(np.stack([xx.ravel(), yy.ravel()], axis=1)).reshape(w.shape)
        return float(0.5 * np.sum(w * np.abs(self.scattered_field) ** 2))


def _extend_into_bodies(field: np.ndarray, x: np.ndarray, cylinders: Cylinders, sweeps: int = 60) -> np.ndarray:
    """The field with its nodes inside rigid and soft cylinders (or shapes) replaced by a harmonic
    extension of the surrounding fluid values (Jacobi sweeps), so that interpolation near a surface
    does not reach into the body's meaningless values (0 total, -P_inc scattered). Penetrable
    interiors carry the physical interior field and are kept."""
    out = field.copy()
    xx, yy = np.meshgrid(x, x)
    dx = x[1] - x[0]
    shapes = isinstance(cylinders, Shapes)
    for m, (c, a, kind) in enumerate(zip(cylinders.centers, cylinders.radii, cylinders.kind)):
        if kind == "penetrable":
            continue
        i0, i1 = np.searchsorted(x, [c[0] - a - 2 * dx, c[0] + a + 2 * dx])
        j0, j1 = np.searchsorted(x, [c[1] - a - 2 * dx, c[1] + a + 2 * dx])
        i0, j0, i1, j1 = max(i0, 1), max(j0, 1), min(i1, len(x) - 1), min(j1, len(x) - 1)
        bx, by = xx[j0:j1, i0:i1], yy[j0:j1, i0:i1]
        if shapes:  # a shape's radius is its circumradius: the box holds it; test its true boundary
            inside = (cylinders.containing(np.stack([bx.ravel(), by.ravel()], axis=1)) == m).reshape(bx.shape)
        else:
            inside = np.hypot(bx - c[0], by - c[1]) < a
        block = out[j0 - 1 : j1 + 1, i0 - 1 : i1 + 1]  # a view: sweeps write through to out
        for _ in range(sweeps):
            mean = 0.25 * (block[:-2, 1:-1] + block[2:, 1:-1] + block[1:-1, :-2] + block[1:-1, 2:])
            block[1:-1, 1:-1][inside] = mean[inside]
    return out


def solve_steady(
    cylinders: Cylinders,
    source,
    frequency: float,
    medium,
    order=None,
    *,
    points_per_wavelength: float = 20.0,
    courant: float = 0.5,
    pml_cells: int = 20,
    half_width: float = DOMAIN_HALF_WIDTH,
    source_width: float = SOURCE_WIDTH,
    tol: float = 2e-4,
    window_periods: int = 4,
    max_time: float = 0.4,
    cache: bool = True,
    incident: IncidentField | None = None,
    progress: bool = False,
) -> FDTDSolution:
    """Run the FDTD solver to steady state for ``cylinders`` lit by a line ``source``.

    Args:
        cylinders, source, frequency, medium: as :func:`scatter.solve` (``source`` a LineSource;
            ``cylinders`` a :class:`scatter.Cylinders` or static :class:`scatter.Shapes`, whose
            circumscribed circles may overlap here).
        order: must be None (a T-matrix option).
        points_per_wavelength, courant, pml_cells: grid options (:meth:`Grid.for_domain`).
        half_width: Omega = [-half_width, half_width]^2 m (default the scenario's 15 m).
        source_width: width sigma of the Gaussian that realizes the line source, m.
        tol: relative change of the scattered amplitude between windows that ends the run.
        window_periods: periods per DFT window.
        max_time: give up (RuntimeError) past this simulated time, s.
        cache: reuse the incident field from the disk cache (computed once per grid and source).
        incident: a precomputed incident field (overrides ``cache``).
        progress: tqdm bars.
    """
    if order is not None:
        raise ValueError("order is a T-matrix option; method='fdtd' is set by points_per_wavelength")
    if not isinstance(source, LineSource):
        raise ValueError(
            "method='fdtd' needs a LineSource: a plane wave would need a total-field/scattered-field boundary, "
            "which this solver does not implement; use method='tmatrix' for plane waves"
        )
    speeds = np.where(cylinders.penetrable, cylinders.sound_speed, 0.0)
    c_max = max(medium.sound_speed, float(np.nanmax(speeds)))
    grid = Grid.for_domain(
        half_width,
        frequency,
        medium.sound_speed,
        points_per_wavelength=points_per_wavelength,
        courant=courant,
        pml_cells=pml_cells,
        c_max=c_max,
    )
    k = medium.wavenumber(frequency)
    gsrc = GaussianSource.from_line_source(source, source_width, k, frequency)
    if incident is None:
        incident = (
            IncidentField.cached(grid, medium, gsrc, progress=progress)
            if cache
            else IncidentField.compute(grid, medium, gsrc, progress=progress)
        )
    sim = Simulation(grid, medium, gsrc, cylinders, incident=incident)
    period = grid.steps_per_period
    # wait for the incident transient, then for the scattered wave to cross Omega's diagonal
    settle = incident.n_transient + grid.steps(math.sqrt(8) * half_width / medium.sound_speed)
    settle = period * math.ceil(settle / period)
    sim.run(settle)
    windows, previous = [], None
    max_steps = grid.steps(max_time)
    while True:
        sim.start_dft()
        sim.run(window_periods * period)
        total = sim.dft_amplitude()
        scattered = total - incident.amplitude
        if previous is not None:
            windows.append(float(np.linalg.norm(scattered - previous) / max(np.linalg.norm(scattered), 1e-300)))
            if windows[-1] < tol:
                break
        previous = scattered
        if sim.step_index >= max_steps:
            raise RuntimeError(f"no steady state to {tol:g} within {max_time} s (window changes {windows})")
    o = grid.omega
    return FDTDSolution(
        cylinders,
        source,
        frequency,
        medium,
        grid,
        total,
        incident.amplitude,
        sim.phi[o, o].astype(np.float64),
        windows,
        sim.step_index,
    )
