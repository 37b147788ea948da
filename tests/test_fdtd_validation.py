"""The time-domain solver refuses what it cannot do, saying which limit broke and what would work."""

import numpy as np
import pytest
from fdtd_helpers import grid, source
from helpers import layout

from control.scenarios import WORLD
from scatter.fdtd import GaussianSource, Grid, Simulation


def test_time_step_above_the_stability_limit():
    g = grid()
    with pytest.raises(ValueError, match=r"above the stability limit 0\.606.*largest stable step is dt ="):
        Grid(
            dx=g.dx,
            dt=g.dt * 1.3,
            n_omega=g.n_omega,
            n_pml=g.n_pml,
            half_width=g.half_width,
            frequency=g.frequency,
            steps_per_period=g.steps_per_period,
            c_max=g.c_max,
        )
    with pytest.raises(ValueError, match="Courant number 0.7 must lie in"):
        Grid.from_world(WORLD, courant=0.7)


def test_too_few_points_per_wavelength():
    with pytest.raises(ValueError, match="use at least 8"):
        Grid.from_world(WORLD, points_per_wavelength=6)


def test_thin_pml_and_odd_grids():
    with pytest.raises(ValueError, match="at least 20 cells"):
        Grid.from_world(WORLD, pml_cells=10)


def test_cylinder_in_or_near_the_pml():
    with pytest.raises(ValueError, match="reaches within .* of the PML"):
        Simulation(grid(), WORLD.medium, source(), layout([[14.5, 0.0]], [1.0]))


def test_cylinder_overlapping_the_source():
    with pytest.raises(ValueError, match="overlaps the source"):
        Simulation(grid(), WORLD.medium, source(), layout([[-9.0, 0.0]], [0.5]))


def test_faster_cylinder_than_the_grid_allows():
    with pytest.raises(ValueError, match="above the c_max .* build the grid with c_max=2500"):
        Simulation(grid(), WORLD.medium, source(), layout([[0.0, 0.0]], [1.0], c1=2500.0))


def test_non_finite_source_parameters_and_paths():
    with pytest.raises(ValueError, match="source position must be two finite"):
        GaussianSource((np.nan, 0.0), 0.3, 1.0, 1000.0)
    with pytest.raises(ValueError, match="source sigma must be positive"):
        GaussianSource((0.0, 0.0), -0.3, 1.0, 1000.0)
    with pytest.raises(ValueError, match="reaches into the PML"):
        Simulation(grid(), WORLD.medium, GaussianSource((14.0, 0.0), 0.3, 1.0, 1000.0))
    sim = Simulation(grid(), WORLD.medium, source(), layout([[0.0, 0.0], [3.0, 0.0]], [1.0, 1.0]))
    with pytest.raises(ValueError, match="velocities must be finite"):
        sim.run(5, velocities=np.array([[np.inf, 0.0], [0.0, 0.0]]))
    with pytest.raises(ValueError, match="the commanded motion breaks the layout"):
        sim.run(1000, velocities=np.array([[100.0, 0.0], [0.0, 0.0]]))  # 2.4 m: into cylinder 1
