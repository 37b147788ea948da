"""One cylinder of each kind against the closed-form separable series, and material limits."""

import numpy as np
import pytest
from helpers import closed_form_t, layout, rel
from scipy import special

import scatter

K_KINDS = ["penetrable", "rigid", "soft"]


@pytest.mark.parametrize("kind", K_KINDS)
def test_plane_wave_on_one_cylinder_matches_series(kind, water, frequency):
    a, alpha = 1.0, 0.4
    cyl = layout([[0.0, 0.0]], [a], kind)
    src = scatter.PlaneWave(alpha)
    # points on the surface and inside: the series' tail there needs more orders than the default
    # truncation's tolerance, which bounds the coefficients (scatter.truncation)
    sol = scatter.solve(cyl, src, frequency, water, order=25)
    k = water.wavenumber(frequency)
    k1 = k * water.sound_speed / 1032.0
    n, t, c = closed_form_t(kind, k, a, k1, water.density, 1000.0)
    rng = np.random.default_rng(0)
    r = np.concatenate([[a], rng.uniform(a, 8.0, 40)])
    th = rng.uniform(0, 2 * np.pi, r.size)
    pts = np.stack([r * np.cos(th), r * np.sin(th)], axis=1)
    series = np.array(
        [
            np.sum(t * 1j**n * np.exp(-1j * n * alpha) * special.hankel1(n, k * ri) * np.exp(1j * n * ti))
            for ri, ti in zip(r, th)
        ]
    )
    assert rel(sol.scattered(pts), series) < 1e-10
    # at the default orders the field off the surface (r >= 2 a) is within 10x of order_tol = 1e-10
    far = r >= 2 * a
    assert rel(scatter.solve(cyl, src, frequency, water).scattered(pts[far]), series[far]) < 1e-9
    if kind == "penetrable":
        ri = rng.uniform(0, a * 0.999, 20)
        inner = np.stack([ri * np.cos(th[:20]), ri * np.sin(th[:20])], axis=1)
        interior = np.array(
            [
                np.sum(c * 1j**n * np.exp(-1j * n * alpha) * special.jv(n, k1 * rr) * np.exp(1j * n * tt))
                for rr, tt in zip(ri, th[:20])
            ]
        )
        assert rel(sol.total(inner), interior) < 1e-10


def test_line_source_on_rigid_cylinder_matches_series(water, frequency):
    """u_sc = (i/4) sum_n T_n H_n(k r_s) (-1)^n H_n(k r) e^{i n theta} for a source at (-r_s, 0)."""
    k = water.wavenumber(frequency)
    cyl = layout([[0.0, 0.0]], [1.0], "rigid")
    sol = scatter.solve(cyl, scatter.LineSource([-10.0, 0.0]), frequency, water, order=25)  # a surface point
    n, t, _ = closed_form_t("rigid", k, 1.0, nmax=40)
    pts = np.array([[3.0, 1.0], [0.0, -1.0], [7.0, 7.0], [-2.0, 0.5]])
    r, th = np.hypot(*pts.T), np.arctan2(pts[:, 1], pts[:, 0])
    series = np.array(
        [
            0.25j
            * np.sum(t * special.hankel1(n, 10 * k) * (-1.0) ** n * special.hankel1(n, k * ri) * np.exp(1j * n * ti))
            for ri, ti in zip(r, th)
        ]
    )
    assert rel(sol.scattered(pts), series) < 1e-11


def test_matched_cylinder_does_not_scatter(water, frequency):
    cyl = layout([[0.5, 0.0]], [1.0], "penetrable", c1=water.sound_speed, rho1=water.density)
    sol = scatter.solve(cyl, scatter.PlaneWave(), frequency, water, order=25)  # the interior field's series
    assert np.max(np.abs(sol.coefficients)) < 1e-14
    pts = np.array([[0.4, 0.3], [0.0, 0.0]])  # inside: the interior field is the incident one
    assert rel(sol.total(pts), sol.incident(pts)) < 1e-13


@pytest.mark.parametrize("limit,densities", [("rigid", [1e7, 1e9, 1e11]), ("soft", [1e-1, 1e-3, 1e-5])])
def test_penetrable_tends_to_rigid_and_soft(limit, densities, water, frequency):
    """Impedance ratio gamma = rho0 c0 / (rho1 c1) -> 0 gives Neumann, -> inf gives Dirichlet, and the
    difference is first order in gamma (or 1/gamma): 100x closer per 100x in density."""
    centers, radii = [[0.0, 0.0], [3.0, 1.5]], [1.0, 0.6]
    src = scatter.LineSource([-6.0, 1.0])
    pts = np.array([[5.0, 5.0], [-3.0, -4.0], [1.5, 0.0], [0.0, 8.0]])
    ref = scatter.solve(layout(centers, radii, limit), src, frequency, water, order=20).scattered(pts)
    errors = [
        rel(
            scatter.solve(layout(centers, radii, "penetrable", rho1=rho1), src, frequency, water, order=20).scattered(
                pts
            ),
            ref,
        )
        for rho1 in densities
    ]
    assert errors[-1] < 1e-7
    for coarse, fine in zip(errors, errors[1:]):
        assert 60 < coarse / fine < 160
