"""The fluid-region quadrature: exact areas, convergence on refinement."""

import math

import pytest
from helpers import layout

import scatter
from control.scenarios import WORLD
from scatter._area_rule import fluid_energy, fluid_quadrature


def test_weights_sum_to_the_fluid_area():
    cyl = layout([[0.31, -0.27], [3.7, 2.2]], [1.0, 0.6])
    _, w = fluid_quadrature(cyl, 15.0, WORLD.wavelength / 10)
    assert w.sum() == pytest.approx(30.0**2 - math.pi * (1.0 + 0.36), rel=1e-12)


def test_energy_converges_on_refinement():
    cyl = layout([[0.31, -0.27], [3.7, 2.2]], [1.0, 0.6])
    sol = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    values = [fluid_energy(sol, 15.0, WORLD.wavelength / n) for n in (8, 16, 24)]
    assert abs(values[1] - values[2]) < 1e-3 * values[2]  # the goal: < 1 %
    assert abs(values[0] - values[2]) > abs(values[1] - values[2])  # and it is converging
    quadrant = fluid_energy(sol, 15.0, WORLD.wavelength / 16, region=WORLD.in_focus)
    assert 0 < quadrant < values[1]


def test_close_cylinders_get_thinner_collars():
    """At the scenario's closest gap (0.1 m) the collars thin so they do not overlap; the area is
    still exact and the energy still converged."""
    cyl = layout([[0.0, 0.0], [2.1, 0.0]], [1.0, 1.0])
    _, w = fluid_quadrature(cyl, 15.0, WORLD.wavelength / 20)
    assert w.sum() == pytest.approx(30.0**2 - 2 * math.pi, rel=1e-12)
    sol = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    coarse, fine = (fluid_energy(sol, 15.0, WORLD.wavelength / n) for n in (16, 24))
    assert abs(coarse - fine) < 1e-3 * fine
    with pytest.raises(ValueError, match="reach outside Omega"):
        fluid_quadrature(layout([[14.5, 0.0]], [1.0]), 15.0, 0.1)
