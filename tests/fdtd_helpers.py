"""Shared, memoized FDTD set-ups for the tests (the incident run of a grid is computed once)."""

import functools

import numpy as np

import scatter
from scatter.fdtd import GaussianSource, Grid, Simulation
from scatter.fdtd.incident import IncidentField
from scatter.scenarios import WORLD


@functools.lru_cache(maxsize=None)
def grid(points_per_wavelength=20.0, half_width=15.0):
    return Grid.for_domain(half_width, WORLD.frequency, WORLD.medium.sound_speed,
                           points_per_wavelength=points_per_wavelength)


def source(position=WORLD.source_position, sigma=WORLD.source_width):
    return GaussianSource(tuple(position), sigma, WORLD.source_amplitude, WORLD.frequency)


@functools.lru_cache(maxsize=None)
def incident(points_per_wavelength=20.0, half_width=15.0, position=WORLD.source_position):
    return IncidentField.compute(grid(points_per_wavelength, half_width), WORLD.medium, source(position))


def simulation(cylinders=None, points_per_wavelength=20.0, half_width=15.0, position=WORLD.source_position,
               with_incident=True):
    inc = incident(points_per_wavelength, half_width, position) if with_incident else None
    return Simulation(grid(points_per_wavelength, half_width), WORLD.medium, source(position), cylinders, incident=inc)


def fdtd_solve(cylinders, points_per_wavelength=20.0, half_width=15.0, position=WORLD.source_position):
    """scatter.solve(method='fdtd') on the shared incident field (in memory, no disk cache)."""
    src = scatter.LineSource(np.array(position), amplitude=WORLD.line_strength)
    return scatter.solve(cylinders, src, WORLD.frequency, WORLD.medium, method="fdtd",
                         points_per_wavelength=points_per_wavelength, half_width=half_width,
                         incident=incident(points_per_wavelength, half_width, tuple(position)))


def tmatrix_fluid_energy(solution, half_width=15.0, spacing=None, collar=0.3, n_r=16, n_t=256):
    """(1/2) int |P_sc|^2 over the fluid part of Omega from a T-matrix solution, to ~1e-5:
    polar Gauss-trapezoid rules on a collar a_j < rho < a_j + collar around each cylinder, and
    the midpoint rule elsewhere with each cell weighted by its exact area outside the collars
    (|P_sc|^2 is smooth there, so the rule is second order)."""
    from scatter.fdtd.geometry import rect_fraction

    cyl = solution.cylinders
    h = spacing or WORLD.wavelength / 30
    n = int(np.ceil(2 * half_width / h))
    h = 2 * half_width / n
    x = -half_width + (np.arange(n) + 0.5) * h
    pts = np.stack(np.meshgrid(x, x), -1).reshape(-1, 2)
    outside = np.ones(len(pts))
    for c, a in zip(cyl.centers, cyl.radii):
        near = np.flatnonzero(np.max(np.abs(pts - c), axis=1) < a + collar + h)
        for i in near:
            outside[i] -= rect_fraction(pts[i, 0] - h / 2, pts[i, 0] + h / 2, pts[i, 1] - h / 2, pts[i, 1] + h / 2,
                                        c[0], c[1], a + collar)
    keep = outside > 1e-12
    total = 0.5 * np.sum(outside[keep] * h * h * np.abs(solution.scattered(pts[keep])) ** 2)
    xg, wg = np.polynomial.legendre.leggauss(n_r)
    th = 2 * np.pi * np.arange(n_t) / n_t
    for c, a in zip(cyl.centers, cyl.radii):
        rho = a + collar * (xg + 1) / 2
        w = (collar / 2) * wg * rho * (2 * np.pi / n_t)
        ring = c + rho[None, :, None] * np.stack([np.cos(th), np.sin(th)], -1)[:, None, :]
        total += 0.5 * np.sum(np.tile(w, n_t) * np.abs(solution.scattered(ring.reshape(-1, 2))) ** 2)
    return total
