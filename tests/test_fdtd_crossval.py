"""Cross-validation of the FDTD solver against the T-matrix: fields, energies, convergence."""

import numpy as np
import pytest
from fdtd_helpers import fdtd_solve, grid, simulation, tmatrix_fluid_energy
from helpers import layout

import scatter
from control.scenarios import WORLD

LAYOUTS = {
    "penetrable": (lambda: layout([[0.0, 0.0]], [1.0]), 0.01),
    "rigid": (lambda: scatter.Cylinders([[0.0, 0.0]], [1.0], "rigid"), 0.03),
    "two penetrable": (lambda: layout([[0.5, 1.2], [2.8, -1.9]], [1.0, 0.7]), 0.03),
    "four rigid": (
        lambda: scatter.Cylinders([[0.5, 1.2], [2.8, -1.9], [-3.0, -2.5], [4.0, 3.5]], [1.0, 0.7, 0.5, 0.8], "rigid"),
        0.03,
    ),
    "soft": (lambda: scatter.Cylinders([[0.0, 0.0]], [1.0], "soft"), 0.02),
}


def _compare(fd, tm):
    """Relative L2 error of the scattered field over Omega's cells that lie wholly in the fluid."""
    xx, yy = np.meshgrid(fd.x, fd.x)
    pts = np.stack([xx.ravel(), yy.ravel()], axis=1)
    fluid = fd.fluid_fraction.ravel() >= 1.0
    ref = tm.scattered(pts[fluid])
    return np.linalg.norm(fd.scattered_field.ravel()[fluid] - ref) / np.linalg.norm(ref)


@pytest.mark.parametrize("name", list(LAYOUTS))
def test_steady_scattered_field_matches_the_tmatrix(name):
    make, tol = LAYOUTS[name]
    cyl = make()
    fd = fdtd_solve(cyl)
    tm = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    assert _compare(fd, tm) < tol


@pytest.mark.parametrize("kind", ["penetrable", "rigid", "soft"])
def test_cut_cells_carry_the_right_field(kind):
    """The cells a surface cuts (centre in the fluid) are where sub-cell treatments show: < 3 %."""
    cyl = layout([[0.0, 0.0]], [1.0], kind)
    fd = fdtd_solve(cyl)
    tm = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    xx, yy = np.meshgrid(fd.x, fd.x)
    pts = np.stack([xx.ravel(), yy.ravel()], axis=1)
    frac = fd.fluid_fraction.ravel()
    cut = (frac > 0) & (frac < 1) & (cyl.containing(pts) < 0)
    ref = tm.scattered(pts[cut])
    assert cut.sum() > 40
    assert np.linalg.norm(fd.scattered_field.ravel()[cut] - ref) < 0.03 * np.linalg.norm(ref)


def test_time_mean_scattered_energy_matches_the_tmatrix():
    """E_sc(t) of the time-domain run, averaged over the steady window 0.10-0.20 s, against
    (1/2) int_fluid |P_sc|^2 dA from the T-matrix solution: < 2%."""
    cyl = layout([[0.5, 1.2], [2.8, -1.9]], [1.0, 0.7])
    sim = simulation(cyl)
    g = grid()
    e = sim.run(g.steps(WORLD.steady_window[1]))
    window = (e.times >= WORLD.steady_window[0]) & (e.times <= WORLD.steady_window[1])
    tm = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    reference = tmatrix_fluid_energy(tm)
    assert e.scattered[window].mean() == pytest.approx(reference, rel=0.02)
    # the focus quadrant's share, too
    assert e.focus[window].mean() < e.scattered[window].mean()


def test_error_falls_with_resolution():
    """Penetrable cylinder on a reduced domain at 10, 14 and 20 points per wavelength: the error
    decays at least like h^1.5 (interfaces limit the 4th-order scheme to about second order)."""
    cyl = layout([[0.3, 0.2]], [1.0])
    src = (-4.0, 0.0)
    tm = scatter.solve(cyl, scatter.LineSource(np.array(src), WORLD.line_strength), WORLD.frequency, WORLD.medium)
    ppws = [10.0, 14.0, 20.0]
    errors = [_compare(fdtd_solve(cyl, ppw, 6.0, src), tm) for ppw in ppws]
    slope = -np.polyfit(np.log(ppws), np.log(errors), 1)[0]
    assert errors[-1] < 0.01
    assert slope > 1.5


def test_front_door_refuses_what_fdtd_cannot_do():
    cyl = layout([[0.0, 0.0]], [1.0])
    with pytest.raises(ValueError, match="total-field/scattered-field"):
        scatter.solve(cyl, scatter.PlaneWave(), WORLD.frequency, WORLD.medium, method="fdtd")
    with pytest.raises(ValueError, match="order is a T-matrix option"):
        scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium, method="fdtd", order=5)


def test_fdtd_solution_interpolates_and_checks_points():
    cyl = layout([[0.0, 0.0]], [1.0])
    fd = fdtd_solve(cyl)
    tm = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    pts = np.array([[3.3, 2.1], [-5.7, 6.2], [8.0, -4.4]])
    assert np.linalg.norm(fd.scattered(pts) - tm.scattered(pts)) < 0.02 * np.linalg.norm(tm.scattered(pts))
    # next to a rigid surface the interpolation must not reach into the body's values
    rigid = scatter.Cylinders([[0.0, 0.0]], [1.0], "rigid")
    fd, tm = fdtd_solve(rigid), scatter.solve(rigid, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    th = np.linspace(0, 2 * np.pi, 90, endpoint=False)
    near = 1.1 * np.stack([np.cos(th), np.sin(th)], axis=1)
    assert np.linalg.norm(fd.scattered(near) - tm.scattered(near)) < 0.03 * np.linalg.norm(tm.scattered(near))
    with pytest.raises(ValueError, match="inside cylinder 0"):
        fd.scattered(np.array([[0.2, 0.1]]))
    with pytest.raises(ValueError, match="outside"):
        fd.total(np.array([[16.0, 0.0]]))
