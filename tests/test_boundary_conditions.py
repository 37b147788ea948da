"""Boundary conditions on every cylinder's surface, evaluated directly from the solved fields,
for random asymmetric layouts of mixed kinds under both sources (hypothesis)."""

import numpy as np
from helpers import layout, surface_points
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import scatter
from control.scenarios import WORLD

KINDS = st.sampled_from(list(scatter.KINDS))


@st.composite
def layouts(draw):
    m = draw(st.integers(1, 4))
    centers = np.array([[draw(st.floats(-4, 4)), draw(st.floats(-4, 4))] for _ in range(m)])
    radii = np.array([draw(st.floats(0.2, 1.2)) for _ in range(m)])
    kinds = [draw(KINDS) for _ in range(m)]
    c1 = np.array([draw(st.floats(700.0, 2500.0)) for _ in range(m)])
    rho1 = np.array([draw(st.floats(300.0, 3000.0)) for _ in range(m)])
    d = np.linalg.norm(centers[:, None] - centers[None], axis=-1) + np.eye(m) * 1e9
    assume(np.all(d - radii[:, None] - radii[None, :] >= 0.1))  # the scenario's minimum gap
    return layout(centers, radii, kinds, c1=c1, rho1=rho1)


@st.composite
def sources(draw):
    if draw(st.booleans()):
        return scatter.PlaneWave(draw(st.floats(-np.pi, np.pi)))
    return scatter.LineSource([draw(st.floats(-9, -6)), draw(st.floats(-3, 3))])


def _residuals(sol: scatter.Solution):
    cyl = sol.cylinders
    omega = 2 * np.pi * sol.frequency
    res = []
    for j, kind in enumerate(cyl.kind):
        pts, normal = surface_points(cyl, j)
        p_out = sol.incident(pts) + sol.scattered(pts)
        g_out = sol.pressure_gradient(pts, "total")  # the surface counts as fluid
        vn_out = np.sum(g_out * normal, axis=1) / (1j * omega * sol.medium.density)
        scale_p = np.max(np.abs(p_out)) + np.max(np.abs(sol.incident(pts)))
        scale_v = np.max(np.abs(g_out)) / (omega * sol.medium.density)
        if kind == "soft":
            res.append(np.max(np.abs(p_out)) / np.max(np.abs(sol.incident(pts))))
        elif kind == "rigid":
            res.append(np.max(np.abs(vn_out)) / scale_v)
        else:
            p_in = sol.interior(j, pts)
            vn_in = np.sum(sol.interior_gradient(j, pts) * normal, axis=1) / (1j * omega * cyl.density[j])
            res.append(max(np.max(np.abs(p_out - p_in)) / scale_p, np.max(np.abs(vn_out - vn_in)) / scale_v))
    return np.array(res)


@settings(max_examples=50)
@given(cylinders=layouts(), source=sources())
def test_boundary_conditions_hold_on_every_surface(cylinders, source):
    assume(
        not isinstance(source, scatter.LineSource)
        or np.all(np.linalg.norm(cylinders.centers - source.position, axis=1) > cylinders.radii + 1.0)
    )
    # order_tol bounds the coefficients, not the surface field (scatter.truncation): 20 orders more
    # leave the surface residuals to the series' tail beyond them. 12 were too few for a close pair
    # (hypothesis drew r = 0.25 and 1.0 m, 0.25 m apart, source at (-7, 0): residual 1.05e-8 at +12,
    # 2.5e-9 at +16, 1.7e-11 at +30 orders, the tail decaying geometrically as it should)
    base = scatter.solve(cylinders, source, WORLD.frequency, WORLD.medium)
    sol = scatter.solve(cylinders, source, WORLD.frequency, WORLD.medium, order=base.orders + 20)
    assert np.all(_residuals(sol) < 1e-8)


def test_scenario_layout_boundary_conditions(water, frequency):
    """P4-like layout with the scenario's closest allowed gap (0.1 m) and source clearance (1 m)."""
    cyl = layout([[0.0, 0.0], [2.1, 0.0], [1.05, 2.1], [-6.5, 3.0]], [1.0, 1.0, 1.0, 1.0])
    base = scatter.solve(cyl, scatter.LineSource([-8.5, 3.0]), frequency, water)
    # the source 1 m from the surface of cylinder 3: its field there converges as (a / rho)^n = 2^-n
    assert np.all(_residuals(scatter.solve(cyl, base.source, frequency, water, order=base.orders + 20)) < 1e-8)
    # at the default tolerance the residual on cylinder 3's surface is the incident field's tail beyond
    # its order 13, |J_N(k a) H_N(k rho)| ~ 1e-4 (the energies and their gradients stay within 1e-11:
    # the truncation targets the scattered coefficients, scatter.truncation), on the others below 1e-5
    res = _residuals(base)
    assert res[3] < 2e-4 and np.all(res[:3] < 1e-5)
