"""Analytic (adjoint) gradients against central finite differences of the solver itself."""

import numpy as np
import pytest
from helpers import layout

import scatter
from scatter import _area_rule

ORDER = 14  # fixed, so that the objective is a smooth function of the parameters
H = 1e-5  # m; truncation error ~ H^2 k^3 ~ 1e-8 relative, round-off ~ 1e-16 / H


def _layout(kind):
    centers = [[0.0, 0.0], [2.6, 1.1], [-1.1, -2.7]]
    return layout(centers, [0.9, 0.5, 0.7], kind, c1=[1032.0, 1800.0, 900.0], rho1=[1000.0, 2200.0, 700.0])


def _fd(fun, cyl):
    """Central differences of fun(cylinders) -> float for every centre coordinate and radius."""
    dc = np.zeros(cyl.centers.shape)
    for j in range(len(cyl)):
        for d in range(2):
            e = np.zeros(cyl.centers.shape)
            e[j, d] = H
            dc[j, d] = (fun(cyl.with_centers(cyl.centers + e)) - fun(cyl.with_centers(cyl.centers - e))) / (2 * H)
    dr = np.zeros(len(cyl))
    for j in range(len(cyl)):
        e = np.zeros(len(cyl))
        e[j] = H
        dr[j] = (fun(cyl.with_radii(cyl.radii + e)) - fun(cyl.with_radii(cyl.radii - e))) / (2 * H)
    return dc, dr


def _check(analytic, fd):
    scale = max(np.max(np.abs(fd[0])), np.max(np.abs(fd[1])))
    for a, f in zip(analytic, fd):
        np.testing.assert_allclose(a, f, rtol=1e-6, atol=1e-6 * scale)


SOURCES = {"line": scatter.LineSource([-6.0, 0.7]), "plane": scatter.PlaneWave(0.4)}


@pytest.mark.parametrize("kind", ["penetrable", "rigid", "soft"])
@pytest.mark.parametrize("source", ["line", "plane"])
def test_energy_gradient(kind, source, water, frequency):
    cyl, src = _layout(kind), SOURCES[source]
    rng = np.random.default_rng(2)
    pts = rng.uniform(-8, 8, (300, 2))
    pts = pts[np.min(np.linalg.norm(pts[:, None] - cyl.centers[None], axis=-1) - cyl.radii * 1.1, axis=1) > 0]
    w = rng.uniform(0.5, 1.5, len(pts))

    def energy(c):
        u = scatter.solve(c, src, frequency, water, order=ORDER).scattered(pts)
        return np.sum(w * np.abs(u) ** 2)

    value, dc, dr = _area_rule.energy_and_gradient(cyl, src, frequency, water, pts, w, order=ORDER)
    assert value == pytest.approx(energy(cyl), rel=1e-13)
    _check((dc, dr), _fd(energy, cyl))


@pytest.mark.parametrize("kind", ["penetrable", "rigid", "soft"])
@pytest.mark.parametrize("source", ["line", "plane"])
def test_tscs_gradient(kind, source, water, frequency):
    cyl, src = _layout(kind), SOURCES[source]

    def tscs(c):
        return scatter.solve(c, src, frequency, water, order=ORDER).tscs()

    sigma, dc, dr = scatter.tscs_and_gradient(cyl, src, frequency, water, order=ORDER)
    assert sigma == pytest.approx(tscs(cyl), rel=1e-13)
    _check((dc, dr), _fd(tscs, cyl))


def test_mixed_kinds_and_uneven_orders(water, frequency):
    """Per-cylinder orders (a compact unknown vector) and kinds mixed in one layout."""
    cyl = layout([[0.0, 0.0], [2.6, 1.1], [-1.1, -2.7]], [0.9, 0.5, 0.7], ["rigid", "penetrable", "soft"])
    src, order = SOURCES["line"], [15, 9, 12]
    pts = np.array([[4.0, 4.0], [-4.0, 3.0], [0.0, -6.0], [5.0, -1.0]])

    def energy(c):
        return np.sum(np.abs(scatter.solve(c, src, frequency, water, order=order).scattered(pts)) ** 2)

    _, dc, dr = _area_rule.energy_and_gradient(cyl, src, frequency, water, pts, order=order)
    _check((dc, dr), _fd(energy, cyl))


def test_single_cylinder_gradient_has_no_translation_term(water, frequency):
    cyl = layout([[0.5, -0.3]], [0.8], "rigid")
    src = SOURCES["line"]
    pts = np.array([[4.0, 4.0], [-2.0, 3.0]])

    def energy(c):
        return np.sum(np.abs(scatter.solve(c, src, frequency, water, order=ORDER).scattered(pts)) ** 2)

    _, dc, dr = _area_rule.energy_and_gradient(cyl, src, frequency, water, pts, order=ORDER)
    _check((dc, dr), _fd(energy, cyl))


def _annulus_quadrature(c, a, center, outer, n_r=48, n_t=192):
    """Fluid region {|x - center| < outer} minus the disc (c, a): Gauss-Legendre in the radius from
    the cylinder's surface to the outer circle along each ray from c, trapezoid in angle. The
    points move with the cylinder, so the quadrature is smooth in (c, a)."""
    xg, wg = np.polynomial.legendre.leggauss(n_r)
    th = 2 * np.pi * np.arange(n_t) / n_t
    e = np.stack([np.cos(th), np.sin(th)], axis=1)
    rel = c - center
    # distance from c to the outer circle along e: |rel + s e| = outer
    b = e @ rel
    s_out = -b + np.sqrt(b**2 - (rel @ rel - outer**2))
    rho = a + (s_out[:, None] - a) * (xg[None, :] + 1) / 2  # (t, r)
    w = (s_out[:, None] - a) / 2 * wg[None, :] * rho * (2 * np.pi / n_t)
    pts = c + rho[..., None] * e[:, None, :]
    return pts.reshape(-1, 2), w.ravel()


def test_fluid_region_energy_gradient_with_moving_boundary_terms(water, frequency):
    """d/dp (1/2) int_fluid |P_sc|^2 dA = fixed-point gradient + Reynolds boundary terms, against
    central differences of the region integral itself (a quadrature that moves with the cylinder)."""
    from control.scenarios import WORLD

    src = WORLD.line_source()
    center, outer = np.zeros(2), 5.0

    def region_energy(c, a):
        pts, w = _annulus_quadrature(c, a, center, outer)
        cyl = layout([c], [a], "rigid")
        return 0.5 * np.sum(w * np.abs(scatter.solve(cyl, src, frequency, water, order=ORDER).scattered(pts)) ** 2)

    c, a = np.array([0.3, -0.2]), 0.8
    cyl = layout([c], [a], "rigid")
    pts, w = _annulus_quadrature(c, a, center, outer)
    sol = scatter.solve(cyl, src, frequency, water, order=ORDER)
    _, dc, dr = _area_rule.energy_gradient(sol, pts, 0.5 * w)
    bc, br = _area_rule.moving_boundary_terms(sol, density=0.5)
    h = 1e-5
    fd_r = (region_energy(c, a + h) - region_energy(c, a - h)) / (2 * h)
    fd_c = [(region_energy(c + e, a) - region_energy(c - e, a)) / (2 * h) for e in (np.array([h, 0]), np.array([0, h]))]
    assert dr[0] + br[0] == pytest.approx(fd_r, rel=1e-6)
    np.testing.assert_allclose(dc[0] + bc[0], fd_c, rtol=1e-6, atol=1e-6 * abs(fd_r))
    assert abs(br[0]) > 0.05 * abs(fd_r)  # the boundary term matters


def test_uneven_high_orders_stay_finite(water, frequency):
    """A tiny cylinder beside a large one at high order: padded orders must not overflow into NaN."""
    cyl = layout([[0.0, 0.0], [2.11, 0.0]], [2.0, 0.01], "rigid")
    src = scatter.PlaneWave()
    sol = scatter.solve(cyl, src, frequency, water, order=[110, 8])
    pts = np.array([[2.12, 0.0], [2.11, 0.01], [5.0, 5.0]])
    assert np.isfinite(sol.scattered(pts)).all()
    assert np.isfinite(sol.pressure_gradient(pts, "scattered")).all()
    value, dc, dr = _area_rule.energy_gradient(sol, pts)
    assert np.isfinite(value) and np.isfinite(dc).all() and np.isfinite(dr).all()
