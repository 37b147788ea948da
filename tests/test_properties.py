"""Physical properties: reciprocity, the optical theorem, the cross-section's quadratic form."""

import numpy as np
import pytest
from helpers import layout, rel
from scipy import special

import scatter

MIXED = dict(
    centers=[[0.0, 0.0], [2.6, 1.1], [-1.2, -2.8], [3.5, -2.5]],
    radii=[1.0, 0.5, 0.8, 0.4],
    kind=["penetrable", "rigid", "soft", "penetrable"],
)


def mixed(**kw):
    m = dict(MIXED, **kw)
    return layout(m["centers"], m["radii"], m["kind"], c1=[1032.0, 1.0, 1.0, 2100.0], rho1=[1000.0, 1.0, 1.0, 2600.0])


def test_reciprocity_of_the_scattered_green_function(water, frequency):
    """G_sc(x, y) = G_sc(y, x): swapping source and receiver leaves the scattered field unchanged."""
    cyl = mixed()
    x, y = np.array([-6.0, 1.5]), np.array([5.5, 4.0])
    at_y = scatter.solve(cyl, scatter.LineSource(x), frequency, water).scattered(y[None])
    at_x = scatter.solve(cyl, scatter.LineSource(y), frequency, water).scattered(x[None])
    assert abs(at_y[0] - at_x[0]) < 1e-10 * abs(at_x[0])


@pytest.mark.parametrize("angle", [0.0, 0.7, -2.2])
def test_optical_theorem(angle, water, frequency):
    """Lossless scatterers: extinction -(4/k) Re[f(angle) conj(u_inc(c0))] equals scattering sigma."""
    cyl = mixed()
    wave = scatter.PlaneWave(angle)
    sol = scatter.solve(cyl, wave, frequency, water)
    k = sol.wavenumber
    origin = cyl.centers.mean(axis=0)
    forward = sol.far_field([angle])[0] * np.conj(wave.field(origin[None], k)[0])
    extinction = -4.0 / k * forward.real
    assert abs(extinction - sol.tscs()) < 1e-10 * sol.tscs()


def test_tscs_quadrature_equals_quadratic_form(water, frequency):
    """(2/(pi k)) int |f|^2 = (4/k) b^H R b with R_{(l m),(j n)} = J_{m-n}(k d_jl) e^{-i(m-n) arg d_jl}."""
    cyl = mixed()
    sol = scatter.solve(cyl, scatter.LineSource([-7.0, 0.5]), frequency, water)
    b, k = sol.coefficients, sol.wavenumber
    nmax = (b.shape[1] - 1) // 2
    n = np.arange(-nmax, nmax + 1)
    form = 0.0
    for i, ci in enumerate(cyl.centers):
        for j, cj in enumerate(cyl.centers):
            d = cj - ci
            q = n[:, None] - n[None, :]  # rows: order m of cylinder i; columns: order n of cylinder j
            r = special.jv(q, k * np.hypot(*d)) * np.exp(-1j * q * np.arctan2(d[1], d[0]))
            form += np.conj(b[i]) @ r @ b[j]
    assert abs(4 / k * form.real - sol.tscs()) < 1e-12 * sol.tscs()
    assert abs(form.imag) < 1e-12 * abs(form.real)


def test_energy_conservation_of_lossless_cylinders_under_a_line_source(water, frequency):
    """div(I) = 0 in the lossless fluid: the total field's power flux through a small circle around
    the source equals that through a large circle around everything, and no lossless cylinder
    absorbs (zero net flux through a circle hugging it)."""
    cyl = mixed()
    src = scatter.LineSource([-6.0, 0.0])
    sol = scatter.solve(cyl, src, frequency, water)

    def flux(radius, center):
        th = 2 * np.pi * np.arange(2048) / 2048
        nrm = np.stack([np.cos(th), np.sin(th)], axis=1)
        pts = center + radius * nrm
        intensity = 0.5 * np.real(sol.total(pts)[:, None] * np.conj(sol.velocity(pts)))
        return np.sum(intensity * nrm) * radius * 2 * np.pi / len(th)

    emitted = flux(0.5, src.position)
    assert emitted > 0
    assert abs(flux(12.0, np.zeros(2)) - emitted) < 1e-9 * emitted
    for c, a in zip(cyl.centers, cyl.radii):
        assert abs(flux(a * 1.02, c)) < 1e-9 * emitted


def test_translation_invariance(water, frequency):
    """Moving the layout, the source and the receivers together changes nothing."""
    shift = np.array([1.7, -0.9])
    a = scatter.solve(mixed(), scatter.LineSource([-6.0, 1.0]), frequency, water)
    moved = mixed(centers=np.array(MIXED["centers"]) + shift)
    b = scatter.solve(moved, scatter.LineSource(np.array([-6.0, 1.0]) + shift), frequency, water)
    pts = np.array([[6.0, 6.0], [-4.0, -5.0], [1.0, 4.0]])
    assert rel(b.scattered(pts + shift), a.scattered(pts)) < 1e-12
    assert abs(b.tscs() - a.tscs()) < 1e-12 * a.tscs()
