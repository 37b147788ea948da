"""Region energies by Green's identity: against the area quadrature, additivity over quadrants,
convergence on refinement, and the exact layout gradient against finite differences."""

import numpy as np
import pytest
from helpers import layout
from hypothesis import given, settings
from hypothesis import strategies as st

import scatter
from control.scenarios import WORLD
from scatter import _area_rule
from scatter.region import Rectangle, fluid_boundary

W = WORLD
OMEGA, FOCUS = W.omega_region, W.focus_region
QUADRANTS = [Rectangle(-15, 0, -15, 0), Rectangle(0, 15, -15, 0), Rectangle(-15, 0, 0, 15), FOCUS]


def _solve(cyl):
    return scatter.solve(cyl, W.line_source(), W.frequency, W.medium)


# a layout with cylinders across both axes (the focus quadrant cuts them) and a 0.1 m gap
ACROSS = layout([[0.3, 2.0], [3.0, -0.4], [-2.0, -3.0], [-2.0, -0.9]], [1.0, 0.7, 1.0, 1.0])


def test_omega_energy_matches_the_area_quadrature():
    """Green's identity on dD against the converged area rule of scatter._area_rule.fluid_quadrature (whose
    own error at lambda/24 is ~1e-5)."""
    sol = _solve(ACROSS)
    area = _area_rule.fluid_energy(sol, 15.0, W.wavelength / 24)
    assert scatter.region_energy(sol, OMEGA) == pytest.approx(area, rel=5e-5)


def test_focus_energy_matches_the_area_quadrature():
    """The quadrant's sides cut cylinders; an even cell count puts cell edges on the axes, so the
    area rule stays second order there."""
    sol = _solve(ACROSS)
    area = _area_rule.fluid_energy(sol, 15.0, 30.0 / 480, region=W.in_focus)
    assert scatter.region_energy(sol, FOCUS) == pytest.approx(area, rel=2e-4)


def test_quadrants_add_up_to_omega():
    sol = _solve(ACROSS)
    parts = [scatter.region_energy(sol, q) for q in QUADRANTS]
    assert sum(parts) == pytest.approx(scatter.region_energy(sol, OMEGA), rel=1e-10)
    assert min(parts) > 0


def test_converged_on_refinement():
    """Doubling every node count changes the energy by < 1e-10 (the goal: < 1 %)."""
    sol = _solve(ACROSS)
    for region in (OMEGA, FOCUS):
        a, b = (scatter.region_energy(sol, region, refine=f) for f in (1.0, 2.0))
        assert abs(a - b) < 1e-10 * abs(b)


def test_boundary_length_is_exact():
    """Weights sum to the perimeter of the rectangle minus chords plus the arcs inside it."""
    cyl = layout([[0.0, 5.0]], [1.0])  # centred on the quadrant's side x = 0: half the circle inside
    bq = fluid_boundary(FOCUS, cyl, W.wavenumber)
    assert bq.weights.sum() == pytest.approx(60.0 - 2.0 + np.pi, rel=1e-12)
    assert np.all(bq.points[:, 0] >= -1e-12)


def _fd(cyl, region, what, j, d, h=1e-6):
    def value(delta):
        c, r = cyl.centers.copy(), cyl.radii.copy()
        if what == "center":
            c[j, d] += delta
        else:
            r[j] += delta
        return scatter.region_energy(_solve(cyl.moved(c, r)), region)

    return (value(h) - value(-h)) / (2 * h)


@pytest.mark.parametrize("region", [OMEGA, FOCUS], ids=["omega", "focus"])
@pytest.mark.parametrize("kind", ["penetrable", "rigid"])
def test_gradient_matches_finite_differences(region, kind):
    """The exact derivative of the region integral: fixed-point adjoint plus the moving boundary
    (arcs that the focus quadrant's sides cut included)."""
    cyl = layout(ACROSS.centers[:2], ACROSS.radii[:2], kind=kind)
    _, dc, dr = scatter.region_energy(_solve(cyl), region, gradient=True)
    scale = np.abs(np.concatenate([dc.ravel(), dr])).max()
    for j in range(2):
        for d in range(2):
            assert dc[j, d] == pytest.approx(_fd(cyl, region, "center", j, d), abs=1e-6 * scale)
        assert dr[j] == pytest.approx(_fd(cyl, region, "radius", j, 0), abs=1e-6 * scale)


@settings(max_examples=8, deadline=None)
@given(x=st.floats(-6, 6), y=st.floats(-6, 6), r=st.floats(0.2, 1.0))
def test_random_single_cylinder_gradient(x, y, r):
    cyl = layout([[x, y]], [r])
    _, dc, dr = scatter.region_energy(_solve(cyl), FOCUS, gradient=True)
    scale = max(np.abs(dc).max(), abs(dr[0]), 1e-3)
    assert dc[0, 0] == pytest.approx(_fd(cyl, FOCUS, "center", 0, 0), abs=2e-6 * scale)
    assert dr[0] == pytest.approx(_fd(cyl, FOCUS, "radius", 0, 0), abs=2e-6 * scale)


def test_rectangle_validates():
    with pytest.raises(ValueError, match="x_min < x_max"):
        Rectangle(1.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        Rectangle(0.0, np.nan, 0.0, 1.0)
