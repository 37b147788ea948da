"""Shared, memoized FDTD set-ups for the tests (the incident run of a grid is computed once)."""

import functools

import numpy as np

import scatter
from control.scenarios import WORLD
from scatter.fdtd import GaussianSource, Grid, Simulation
from scatter.fdtd.incident import IncidentField


@functools.lru_cache(maxsize=None)
def grid(points_per_wavelength=20.0, half_width=15.0):
    return Grid.for_domain(
        half_width, WORLD.frequency, WORLD.medium.sound_speed, points_per_wavelength=points_per_wavelength
    )


def source(position=WORLD.source_position, sigma=WORLD.source_width):
    return GaussianSource(tuple(position), sigma, WORLD.source_amplitude, WORLD.frequency)


@functools.lru_cache(maxsize=None)
def incident(points_per_wavelength=20.0, half_width=15.0, position=WORLD.source_position):
    return IncidentField.compute(grid(points_per_wavelength, half_width), WORLD.medium, source(position))


def simulation(
    cylinders=None,
    points_per_wavelength=20.0,
    half_width=15.0,
    position=WORLD.source_position,
    with_incident=True,
    **options,
):
    """A Simulation on the shared grid and incident field; ``options`` go to Simulation (e.g. focus=)."""
    inc = incident(points_per_wavelength, half_width, position) if with_incident else None
    g = grid(points_per_wavelength, half_width)
    return Simulation(g, WORLD.medium, source(position), cylinders, incident=inc, **options)


def fdtd_solve(cylinders, points_per_wavelength=20.0, half_width=15.0, position=WORLD.source_position):
    """scatter.solve(method='fdtd') on the shared incident field (in memory, no disk cache)."""
    src = scatter.LineSource(np.array(position), amplitude=WORLD.line_strength)
    return scatter.solve(
        cylinders,
        src,
        WORLD.frequency,
        WORLD.medium,
        method="fdtd",
        points_per_wavelength=points_per_wavelength,
        half_width=half_width,
        incident=incident(points_per_wavelength, half_width, tuple(position)),
    )


def tmatrix_fluid_energy(solution, half_width=15.0):
    """(1/2) int |P_sc|^2 over the fluid part of Omega from a T-matrix solution, to ~1e-5."""
    from scatter._area_rule import fluid_energy

    return fluid_energy(solution, half_width, WORLD.wavelength / 30)
