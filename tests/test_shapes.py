"""Shapes beyond circles: the curves, their boundary-integral T-matrices against closed forms, an
independent method (the method of fundamental solutions), symmetry and conservation laws."""

import math

import numpy as np
import pytest
from helpers import closed_form_t
from scipy import special

import scatter
from scatter import _mfs
from scatter.boundary_integral import layer_operators, rotated, shape_t_matrix
from scatter.curves import CircleCurve, CShape, Ellipse, FourierCurve, Kite, Star, Superellipse

RHO0, C0 = 1000.0, 1531.0
C1, RHO1 = 1032.0, 1000.0  # the scenario's cylinder material


def _interior(k, c1=C1, rho1=RHO1):
    return (k * C0 / c1, RHO0, rho1)


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


# ---------------------------------------------------------------------------------------- analytic


@pytest.mark.parametrize("m", [0, 1, 4, 9])
def test_layer_operators_on_a_circle_have_the_closed_form_eigenvalues(m):
    """On a circle of radius a, e^{i m t} is an eigenfunction of every layer operator:
    S -> (i pi a / 2) J_m H_m, K = K' -> (i pi k a / 4)(J_m H_m)', T -> (i pi k^2 a / 2) J_m' H_m'
    (Graf's theorem integrated over the circle)."""
    a, k, n = 0.8, 4.1, 48
    op = layer_operators(CircleCurve(a), k, n)
    t = np.pi * np.arange(2 * n) / n
    f = np.exp(1j * m * t)
    z = k * a
    j, jp, h, hp = special.jv(m, z), special.jvp(m, z), special.hankel1(m, z), special.h1vp(m, z)
    expected = {
        "single": 0.5j * np.pi * a * j * h,
        "double": 0.25j * np.pi * z * (j * hp + jp * h),
        "adjoint_double": 0.25j * np.pi * z * (j * hp + jp * h),
        "hypersingular": 0.5j * np.pi * k * z * jp * hp,
    }
    for name, value in expected.items():
        got = getattr(op, name) @ f
        assert np.abs(got - value * f).max() < 1e-12 * abs(value), name


# ka: generic, and the interior Dirichlet (j_01, j_11) and Neumann (j'_11) eigenvalues at which a
# single-layer or double-layer equation alone would fail (the combined fields must not)
RESONANT_KA = [1.0, 2.404825557695773, 3.831705970207512, 1.841183781340659, 7.3]


@pytest.mark.parametrize("kind", ["soft", "rigid", "penetrable"])
@pytest.mark.parametrize("ka", RESONANT_KA)
def test_a_circle_as_a_generic_curve_reproduces_the_analytic_t_matrix(kind, ka):
    a = 0.7
    k = ka / a
    interior = _interior(k) if kind == "penetrable" else None
    tm = shape_t_matrix(CircleCurve(a), kind, k, interior=interior)
    n, t, _ = closed_form_t(kind, k, a, interior and interior[0], RHO0, RHO1, nmax=tm.order)
    assert _rel(tm.t, np.diag(t)) < 1e-10


def test_a_circle_given_by_dense_points_reproduces_the_analytic_t_matrix():
    """A user curve (the trigonometric interpolant of samples, started off the x axis) is as good."""
    a, k = 1.2, 3.0
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False) + 0.3
    curve = FourierCurve.from_points(a * np.stack([np.cos(t), np.sin(t)], -1))
    tm = shape_t_matrix(curve, "rigid", k)
    _, tn, _ = closed_form_t("rigid", k, a, nmax=tm.order)
    assert _rel(tm.t, np.diag(tn)) < 1e-10


# -------------------------------------------------------------------------------------- properties

SHAPES = [
    Ellipse(1.0, 0.4),
    Superellipse(0.9, 0.6, 6),
    Star(0.8, 0.25, 5),
    Kite(0.6),
    CShape(1.0, 0.3, 0.8 * math.pi),
]
KINDS = ["soft", "rigid", "penetrable"]


def _tm(curve, kind, k=4.1):
    return shape_t_matrix(curve, kind, k, interior=_interior(k) if kind == "penetrable" else None)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("curve", SHAPES, ids=lambda c: c.name)
def test_lossless_shapes_conserve_energy_and_are_reciprocal(curve, kind):
    """S = I + 2T is unitary for a lossless scatterer (optical theorem); reciprocity gives
    T_nm = (-1)^(n + m) T_{-m,-n} (Martin, *Multiple Scattering*, 2006, section 5.10)."""
    tm = _tm(curve, kind)
    s = np.eye(tm.t.shape[0]) + 2 * tm.t
    assert np.abs(s.conj().T @ s - np.eye(s.shape[0])).max() < 1e-10
    q = np.arange(-tm.order, tm.order + 1)
    assert _rel(tm.t, (-1.0) ** (q[:, None] + q[None, :]) * tm.t[::-1, ::-1].T) < 1e-10


@pytest.mark.parametrize("kind", KINDS)
def test_an_ellipse_rotated_a_quarter_turn_is_the_ellipse_with_swapped_axes(kind):
    """Rotation by phases is exact: T(Ellipse(a, b)) rotated by pi/2 equals T(Ellipse(b, a))."""
    wide, tall = _tm(Ellipse(1.0, 0.45), kind), _tm(Ellipse(0.45, 1.0), kind)
    assert _rel(rotated(wide.t, np.pi / 2), tall.t) < 1e-10


@pytest.mark.parametrize("kind", KINDS)
def test_rotating_a_kite_by_phases_is_the_kite_drawn_rotated(kind):
    """Rotation by phases is exact and of the right sense: the kite's T-matrix rotated by 0.7 rad
    equals the T-matrix of the kite's points rotated by 0.7 rad, given as a user curve."""
    angle = 0.7
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    kite = Kite(0.6)
    drawn = FourierCurve.from_function(lambda t: kite.points(t) @ rot.T, samples=256)
    a, b = _tm(kite, kind), _tm(drawn, kind)
    n = min(a.order, b.order)
    assert (
        _rel(
            rotated(a.t, angle)[a.order - n : a.order + n + 1, a.order - n : a.order + n + 1],
            b.t[b.order - n : b.order + n + 1, b.order - n : b.order + n + 1],
        )
        < 1e-10
    )


def test_symmetries_of_a_star_and_an_ellipse_show_in_their_t_matrices():
    """An n-fold symmetric star couples only orders with n - m divisible by n; a shape symmetric
    about the x axis has T_{-n,-m} = T_nm."""
    star = _tm(Star(0.8, 0.25, 5), "rigid")
    q = np.arange(-star.order, star.order + 1)
    off = (q[:, None] - q[None, :]) % 5 != 0
    assert np.abs(star.t[off]).max() < 1e-12 * np.abs(star.t).max()
    ell = _tm(Ellipse(1.0, 0.4), "soft")
    assert _rel(ell.t[::-1, ::-1], ell.t) < 1e-12


# ------------------------------------------------------------------------------------- convergence


def test_an_ellipse_converges_exponentially_in_the_number_of_nodes():
    """Kress's quadrature converges exponentially for an analytic boundary: the error against a
    finely resolved reference falls by a decade every few nodes, to round-off by 64 nodes."""
    curve, k = Ellipse(1.0, 0.5), 4.1
    ref = shape_t_matrix(curve, "rigid", k, order=14, nodes=256).t
    nodes = [16, 20, 24, 28, 32]  # before the error reaches round-off (about 36 nodes here)
    err = [_rel(shape_t_matrix(curve, "rigid", k, order=14, nodes=n).t, ref) for n in nodes]
    assert all(e2 < e1 / 10 for e1, e2 in zip(err, err[1:]))
    slope = np.polyfit(nodes, np.log10(err), 1)[0]
    assert slope < -0.3  # log10 error falls linearly in the node count (measured: -0.51): exponential
    assert _rel(shape_t_matrix(curve, "rigid", k, order=14, nodes=64).t, ref) < 1e-13


@pytest.mark.parametrize(
    "curve,kind,ka",
    [(Star(1.0, 0.3, 8), "soft", 3.0), (CShape(1.0, 0.3, 0.93 * np.pi), "soft", 6.0)],
    ids=["star", "C"],
)
def test_slowly_converging_shapes_meet_the_tolerance_at_the_automatic_node_count(curve, kind, ka):
    """Two shapes whose first node counts converge slowly (pre-asymptotic rates): the automatic count
    is within tol of a reference on far more nodes (measured 2.1e-12 and 8.9e-12). A count accepted
    on the error its early rates predicted, without a measured change, missed it here (1.6e-10 and
    2.5e-10); the check accepts on measured changes only."""
    k = ka / curve.reach
    tm = shape_t_matrix(curve, kind, k, order=12)
    ref = shape_t_matrix(curve, kind, k, order=12, nodes=max(800, 2 * tm.nodes)).t
    assert _rel(tm.t, ref) < 1e-10


# ------------------------------------------------------------------------------------ cross-method


@pytest.mark.parametrize("kind", ["soft", "rigid"])
def test_the_far_field_of_an_ellipse_agrees_with_the_method_of_fundamental_solutions(kind):
    """Two independent discretizations (the Nystrom T-matrix, and point sources fitted inside the
    ellipse) agree on the far-field pattern to 1e-8 relative."""
    curve, k, alpha = Ellipse(1.0, 0.6), 4.1, 0.3
    angles = np.linspace(0, 2 * np.pi, 37)
    f_t = _mfs.t_matrix_far_field(shape_t_matrix(curve, kind, k).t, alpha, angles)
    assert _rel(f_t, _mfs.far_field(curve, kind, k, alpha, angles)) < 1e-8


# ----------------------------------------------------------------------------------------- speed


@pytest.mark.parametrize("curve", [Star(0.8, 0.25, 5), Kite(0.6)], ids=lambda c: c.name)
def test_the_automatic_order_is_the_smallest_past_which_the_entries_fall_below_tol(curve):
    """Every entry with |n| or |m| above the automatic order is below 1e-10 of the largest (checked on
    a T-matrix six orders higher), and one order less would leave an entry above it."""
    tm = _tm(curve, "soft")
    big = shape_t_matrix(curve, "soft", 4.1, order=tm.order + 6).t
    q = np.abs(np.arange(-tm.order - 6, tm.order + 7))
    edge = np.maximum(q[:, None], q[None, :])
    scale = np.abs(big).max()
    assert np.abs(big[edge > tm.order]).max() < 1e-10 * scale
    assert np.abs(big[edge == tm.order]).max() >= 1e-10 * scale
    assert tm.error < 1e-10 and tm.nodes % 2 == 0


# ---------------------------------------------------------------------------------------- bad input


def test_bad_curves_are_refused_in_physics_words():
    with pytest.raises(ValueError, match="intersects itself"):
        FourierCurve.from_function(lambda t: np.stack([np.cos(t), np.sin(2 * t) / 2], -1))
    with pytest.raises(ValueError, match="not closed"):
        FourierCurve.from_function(lambda t: np.stack([t, np.sin(t)], -1))
    with pytest.raises(ValueError, match="do not resolve"):
        square = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
        FourierCurve.from_points(np.repeat(square, 8, axis=0))
    with pytest.raises(ValueError, match="even integer"):
        Superellipse(1.0, 1.0, 3)
    with pytest.raises(ValueError, match=r"\[0, 1\)"):
        Star(1.0, 1.2, 4)
    with pytest.raises(ValueError, match="closes the slit"):
        CShape(1.0, 0.3, math.pi)
    with pytest.raises(ValueError, match="cavity"):
        CShape(1.0, 2.5)
    with pytest.raises(ValueError, match="positive"):
        Ellipse(1.0, -0.5)


def test_bad_t_matrix_requests_are_refused():
    curve = Ellipse(1.0, 0.5)
    with pytest.raises(ValueError, match="valid kinds"):
        shape_t_matrix(curve, "elastic", 4.1)
    with pytest.raises(ValueError, match="interior"):
        shape_t_matrix(curve, "penetrable", 4.1)
    with pytest.raises(ValueError, match="even count"):
        shape_t_matrix(curve, "soft", 4.1, order=8, nodes=33)
    # a thin ring's rounded ends are much finer than a coarse node budget resolves
    with pytest.raises(ValueError, match="not resolved by"):
        shape_t_matrix(CShape(1.0, 0.02, 0.9 * math.pi), "rigid", 4.1, max_nodes=200)


# ------------------------------------------------------------------------------ multiple scattering

WATER = scatter.Medium(C0, RHO0)
FREQ = 1000.0
K0 = WATER.wavenumber(FREQ)
CENTERS = np.array([[0.0, 0.0], [2.6, 1.1], [0.4, -2.7]])
ANGLES = np.array([0.3, 1.1, 2.0])


def _material(kind):
    return dict(sound_speed=C1, density=RHO1) if kind == "penetrable" else {}


@pytest.mark.parametrize("kind", KINDS)
def test_circles_given_as_shapes_solve_exactly_as_cylinders(kind):
    """Shapes whose curves are circles (any rotation) reproduce the Cylinders solve: coefficients,
    TSCS and its centre gradient, to round-off."""
    radii = [1.0, 0.6, 0.8]
    src = scatter.LineSource([-10.0, 0.0])
    cyl = scatter.Cylinders(CENTERS, radii, kind, **_material(kind))
    shapes = scatter.Shapes([CircleCurve(r) for r in radii], CENTERS, ANGLES, kind, **_material(kind))
    a, b = scatter.solve(cyl, src, FREQ, WATER), scatter.solve(shapes, src, FREQ, WATER)
    assert np.array_equal(a.orders, b.orders)
    assert _rel(b.coefficients, a.coefficients) < 1e-13
    (s1, dc1, _), (s2, dc2, _) = scatter.tscs_gradient(a), scatter.tscs_gradient(b)
    assert abs(s2 - s1) < 1e-13 * s1 and _rel(dc2, dc1) < 1e-12


def _mixed(kind="rigid"):
    curves = [Ellipse(1.0, 0.5), Star(0.6, 0.2, 4), CircleCurve(0.7)]
    return scatter.Shapes(curves, CENTERS, ANGLES, kind, **_material(kind))


@pytest.mark.parametrize("kind", KINDS)
def test_a_layout_of_shapes_is_reciprocal(kind):
    """Swapping a line source and a receiver leaves the scattered field unchanged (reciprocity of
    the Helmholtz Green's function with any boundary conditions, Martin 2006 section 2.9)."""
    shapes = _mixed(kind)
    pa, pb = np.array([-6.0, 1.0]), np.array([5.0, -4.0])
    ab = scatter.solve(shapes, scatter.LineSource(pa), FREQ, WATER).scattered(pb[None])[0]
    ba = scatter.solve(shapes, scatter.LineSource(pb), FREQ, WATER).scattered(pa[None])[0]
    assert abs(ab - ba) < 1e-10 * abs(ab)


@pytest.mark.parametrize("kind", KINDS)
def test_the_optical_theorem_holds_for_a_layout_of_lossless_shapes(kind):
    """Scattered power equals extinction for lossless scatterers: ``sigma = -(4/k) Re f(alpha)`` for a
    unit plane wave, the far field referred to the origin (Martin 2006, section 4.7)."""
    shapes = _mixed(kind).moved(centers=CENTERS - CENTERS.mean(axis=0))  # centroid of centres at 0
    alpha = 0.4
    sol = scatter.solve(shapes, scatter.PlaneWave(alpha), FREQ, WATER)
    sigma = sol.tscs()
    assert abs(sigma + 4 / K0 * sol.far_field(alpha)[0].real) < 1e-10 * sigma


def _placed_nodes(curve, center, angle, n):
    t = np.pi * np.arange(2 * n) / n
    x, dx, _ = curve.frame(t)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    x, dx = x @ rot.T + center, dx @ rot.T
    speed = np.linalg.norm(dx, axis=1)
    return x, np.stack([dx[:, 1], -dx[:, 0]], -1) / speed[:, None], (np.pi / n) * speed


def _cfie_kernel(x, y, nu_y, k, eta):
    """``dPhi/dnu(y) - i eta Phi`` for targets x (P, 2), sources y (Q, 2) with normals nu_y."""
    d = x[:, None, :] - y[None, :, :]
    r = np.linalg.norm(d, axis=-1)
    dipole = 0.25j * k * special.hankel1(1, k * r) * np.einsum("jd,ijd->ij", nu_y, d) / r
    return dipole - 1j * eta * 0.25j * special.hankel1(0, k * r)


def test_a_layout_of_soft_shapes_agrees_with_one_boundary_integral_over_all_boundaries():
    """Cross-method: the T-matrix multiple scattering (each shape's T-matrix, Graf's translations)
    against one combined-field integral equation posed on the union of the boundaries (Kress's
    quadrature on each curve, the trapezoidal rule between curves), at points around the layout."""
    shapes = _mixed("soft")
    src = scatter.LineSource([-8.0, 0.5])
    n, eta = 96, K0
    parts = [_placed_nodes(c, x, a, n) for c, x, a in zip(shapes.curves, shapes.centers, shapes.angles)]
    x = np.concatenate([p[0] for p in parts])
    nu = np.concatenate([p[1] for p in parts])
    ds = np.concatenate([p[2] for p in parts])
    a = _cfie_kernel(x, x, nu, K0, eta) * ds[None, :]
    for i, curve in enumerate(shapes.curves):
        op = layer_operators(curve, K0, n)  # rigid motions leave the layer operators unchanged
        sl = slice(2 * n * i, 2 * n * (i + 1))
        a[sl, sl] = 0.5 * np.eye(2 * n) + op.double - 1j * eta * op.single
    sigma = np.linalg.solve(a, -src.field(x, K0))
    ring = 7.0 * np.stack([np.cos(np.linspace(0, 2 * np.pi, 24)), np.sin(np.linspace(0, 2 * np.pi, 24))], -1)
    direct = (_cfie_kernel(ring, x, nu, K0, eta) * ds[None, :]) @ sigma
    tmat = scatter.solve(shapes, src, FREQ, WATER).scattered(ring)
    assert _rel(tmat, direct) < 1e-9


def test_a_layout_of_rigid_shapes_agrees_with_one_boundary_integral_over_all_boundaries():
    """The rigid counterpart: one Burton-Miller equation ``(K' - 1/2 + i eta T) sigma = -du_inc/dnu``
    on the union of the boundaries (Kress and Maue on each curve, the trapezoidal rule of the
    kernels' normal derivatives between curves), against the T-matrix multiple scattering."""
    from scatter.layer_potential import _kernels

    shapes = _mixed("rigid")
    src = scatter.LineSource([-8.0, 0.5])
    n, eta = 96, 1.0 / K0
    parts = [_placed_nodes(c, x, a, n) for c, x, a in zip(shapes.curves, shapes.centers, shapes.angles)]
    x = np.concatenate([p[0] for p in parts])
    nu = np.concatenate([p[1] for p in parts])
    ds = np.concatenate([p[2] for p in parts])
    grad_phi, grad_dphi = _kernels(x, x, nu, K0, gradient=True)
    with np.errstate(invalid="ignore", divide="ignore"):  # the diagonal blocks are replaced below
        a = np.einsum("id,ijd->ij", nu, grad_phi + 1j * eta * grad_dphi) * ds[None, :]
    for i, curve in enumerate(shapes.curves):
        op = layer_operators(curve, K0, n)
        sl = slice(2 * n * i, 2 * n * (i + 1))
        a[sl, sl] = op.adjoint_double - 0.5 * np.eye(2 * n) + 1j * eta * op.hypersingular
    sigma = np.linalg.solve(a, -np.einsum("id,id->i", nu, src.gradient(x, K0)))
    ring = 7.0 * np.stack([np.cos(np.linspace(0, 2 * np.pi, 24)), np.sin(np.linspace(0, 2 * np.pi, 24))], -1)
    phi, dphi = _kernels(ring, x, nu, K0, gradient=False)
    direct = ((phi + 1j * eta * dphi) * ds[None, :]) @ sigma
    assert _rel(scatter.solve(shapes, src, FREQ, WATER).scattered(ring), direct) < 1e-9


def _fd(f, x0, h=1e-6):
    out = np.zeros(x0.shape)
    for i in np.ndindex(x0.shape):
        xp, xm = x0.copy(), x0.copy()
        xp[i] += h
        xm[i] -= h
        out[i] = (f(xp) - f(xm)) / (2 * h)
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_tscs_gradients_in_centres_and_rotation_angles_match_finite_differences(kind):
    """The adjoint gradient of the TSCS in each shape's centre and rotation angle (``dT/dalpha = i (m - n)
    T`` exact) against central differences (h = 1e-6: truncation error ~1e-12, round-off ~1e-10)."""
    shapes = _mixed(kind)
    src = scatter.LineSource([-10.0, 0.0])
    order = [16, 12, 12]  # fixed, so that the finite differences see one truncation

    def tscs(s):
        return scatter.solve(s, src, FREQ, WATER, order=order).tscs()

    sigma, dc, da = scatter.tscs_gradient(scatter.solve(shapes, src, FREQ, WATER, order=order))
    fd_c = _fd(lambda c: tscs(shapes.moved(centers=c)), shapes.centers.copy())
    fd_a = _fd(lambda a: tscs(shapes.moved(angles=a)), shapes.angles.copy())
    assert np.abs(dc - fd_c).max() < 1e-7 * np.abs(fd_c).max()  # measured 1e-9 to 1.2e-8 (the differences' noise)
    assert np.abs(da - fd_a).max() < 1e-7 * np.abs(fd_a).max()


@pytest.mark.parametrize("coarse", [None, "auto"])
def test_gmres_solves_shapes_as_the_dense_lu_does(coarse):
    """GMRES with full T-matrices (the block products, the coarse level on their low orders) agrees
    with the dense LU on a 4 x 4 lattice of mixed shapes, the solve and the adjoint gradient."""
    g = np.arange(4) * 2.2
    centers = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    curves = [Ellipse(0.8, 0.35), Star(0.6, 0.2, 5), CShape(0.7, 0.2), CircleCurve(0.5)]
    angles = np.random.default_rng(0).uniform(0, 2 * np.pi, len(centers))
    shapes = scatter.Shapes([curves[i % 4] for i in range(len(centers))], centers, angles, "rigid")
    src = scatter.LineSource([-10.0, 0.3])
    dense = scatter.solve(shapes, src, FREQ, WATER, method="tmatrix")
    gm = scatter.solve(shapes, src, FREQ, WATER, method="iterative", coarse=coarse)
    assert _rel(gm.coefficients, dense.coefficients) < 1e-9  # GMRES's rtol 1e-11, the LU's conditioning
    (s1, dc1, da1), (s2, dc2, da2) = scatter.tscs_gradient(dense), scatter.tscs_gradient(gm)
    assert abs(s2 - s1) < 1e-10 * s1 and _rel(dc2, dc1) < 1e-8 and _rel(da2, da1) < 1e-8


def test_the_region_energy_of_shapes_agrees_with_an_area_quadrature_and_its_gradient_with_differences():
    """Green's identity on the region's boundary (scatter.region_energy) against a tensor
    Gauss-Legendre rule over the 4 m x 4 m rectangle (60 x 60 nodes; 30 already agree to 1e-15), and
    its centre and angle gradients against central differences."""
    shapes = _mixed("rigid")
    src = scatter.LineSource([-10.0, 0.0])
    region = scatter.Rectangle(4.5, 8.5, -3.0, 1.0)
    order = scatter.solve(shapes, src, FREQ, WATER).orders  # the automatic ones, then fixed for the differences
    sol = scatter.solve(shapes, src, FREQ, WATER, order=order)
    value, dc, da = scatter.region_energy(sol, region, gradient=True)
    x, w = np.polynomial.legendre.leggauss(60)
    xs = 6.5 + 2.0 * x
    ys = -1.0 + 2.0 * x
    pts = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    area = 0.5 * np.sum(np.outer(2 * w, 2 * w).ravel() * np.abs(sol.scattered(pts)) ** 2)
    assert abs(value - area) < 1e-10 * area

    def energy(s):
        return scatter.region_energy(scatter.solve(s, src, FREQ, WATER, order=order), region)

    fd_c = _fd(lambda c: energy(shapes.moved(centers=c)), shapes.centers.copy())
    fd_a = _fd(lambda a: energy(shapes.moved(angles=a)), shapes.angles.copy())
    assert np.abs(dc - fd_c).max() < 1e-7 * np.abs(fd_c).max()  # measured 1e-9 to 1.2e-8 (the differences' noise)
    assert np.abs(da - fd_a).max() < 1e-7 * np.abs(fd_a).max()
    with pytest.raises(ValueError, match="wholly outside or wholly inside the region; shape 0"):
        scatter.region_energy(sol, scatter.Rectangle(-0.5, 1.5, -1.5, 1.5))


# name: (shapes, region) of region energies over regions holding shapes; a line source at (-6, 0.3)
HOLDING = {
    **{
        kind: (
            lambda kind=kind: scatter.Shapes(
                [Ellipse(0.8, 0.4), Star(0.5, 0.2, 5)],
                [[0.6, 0.9], [4.5, -2.0]],
                [0.4, 0.3],
                kind,
                **(dict(sound_speed=1032.0, density=1200.0) if kind == "penetrable" else {}),
            ),
            scatter.Rectangle(-1.5, 3.0, -1.2, 3.2),
        )
        for kind in KINDS
    },
    "a rigid ellipse and a soft kite inside": (
        lambda: scatter.Shapes(
            [Ellipse(0.6, 0.3), Kite(0.4), Star(0.5, 0.2, 5)],
            [[0.0, 0.9], [1.8, 2.0], [4.5, -2.0]],
            [0.4, 1.0, 0.3],
            ["rigid", "soft", "rigid"],
        ),
        scatter.Rectangle(-1.5, 3.0, -1.2, 3.2),
    ),
    # the C-shape's reference point lies in its cavity, in the fluid; the circle takes its arcs
    "a C-shape and a circle inside, penetrable": (
        lambda: scatter.Shapes(
            [CShape(0.7, 0.25), CircleCurve(0.4), Ellipse(0.5, 0.3)],
            [[0.5, 1.0], [1.9, -0.3], [4.5, -2.0]],
            [0.7, 0.0, 0.3],
            "penetrable",
            sound_speed=1200.0,
            density=900.0,
        ),
        scatter.Rectangle(-1.5, 3.0, -1.2, 3.2),
    ),
}


@pytest.mark.parametrize("name", list(HOLDING))
def test_the_gradient_of_a_region_energy_over_a_region_holding_shapes_matches_finite_differences(name):
    """Shapes inside the region: the adjoint with each inner shape's own field on its curve as a
    function of its exciting coefficients (``g_e``, ``S^H g_e`` in the adjoint source), the exact
    projections of its waves elsewhere, and the explicit terms of its moving, turning curve
    (scatter/energy.py, ``_gradient_with_curves``). Centres and angles against central differences
    (h = 1e-5) to 1e-6 of the largest (measured 6e-11 to 2.5e-8)."""
    make, region = HOLDING[name]
    shapes = make()
    src = scatter.LineSource([-6.0, 0.3])
    order = scatter.solve(shapes, src, FREQ, WATER).orders
    value, dc, da = scatter.region_energy(scatter.solve(shapes, src, FREQ, WATER, order=order), region, gradient=True)
    assert value > 0

    def energy(s):
        return scatter.region_energy(scatter.solve(s, src, FREQ, WATER, order=order), region)

    fd_c = _fd(lambda c: energy(shapes.moved(centers=c)), shapes.centers.copy(), h=1e-5)
    fd_a = _fd(lambda a: energy(shapes.moved(angles=a)), shapes.angles.copy(), h=1e-5)
    assert np.abs(dc - fd_c).max() < 1e-6 * np.abs(fd_c).max()
    assert np.abs(da - fd_a).max() < 1e-6 * np.abs(fd_a).max()


def _offset_circle(offset, radius):
    """A circle of ``radius`` about ``offset`` in its own frame, as a user curve (no closed form)."""
    return FourierCurve.from_function(
        lambda t: np.stack([offset[0] + radius * np.cos(t), offset[1] + radius * np.sin(t)], -1), samples=64
    )


@pytest.mark.parametrize("kind", KINDS)
def test_the_region_energy_over_a_region_holding_a_shape_is_the_closed_form_circles(kind):
    """A circle given as a user curve about a point off its centre, inside the region: Green's
    identity takes its part of the fluid's boundary on the curve itself (the boundary densities'
    jump relations, Helmholtz's equation for the second normal derivative); the same circle as a
    CircleCurve takes the arcs of the closed-form expansion. They agree to 1e-10 (measured 1e-13 to
    1e-12), an ellipse outside the region beside them."""
    offset, radius, alpha = np.array([0.15, -0.1]), 0.6, 0.4
    centre = np.array([0.5, 0.8])
    rot = np.array([[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]])
    src, region = scatter.LineSource([-6.0, 0.3]), scatter.Rectangle(-1.5, 3.0, -1.2, 3.2)
    mat = _material(kind)
    curve = scatter.Shapes(
        [_offset_circle(offset, radius), Ellipse(0.5, 0.3)], [centre, [5.5, -2.0]], [alpha, 0.3], kind, **mat
    )
    sol = scatter.solve(curve, src, FREQ, WATER)
    circle = scatter.Shapes(
        [CircleCurve(radius), Ellipse(0.5, 0.3)], [centre + rot @ offset, [5.5, -2.0]], [0.0, 0.3], kind, **mat
    )
    ref = scatter.region_energy(scatter.solve(circle, src, FREQ, WATER, order=sol.orders), region)
    assert abs(scatter.region_energy(sol, region) - ref) < 1e-10 * ref


def test_the_region_energy_around_an_ellipse_agrees_with_an_area_rule_in_its_circumscribed_circle():
    """A rigid ellipse inside the region: Green's identity on its boundary against an independent
    split, Green's identity outside a circle 1.25 times its circumradius (where its expansion
    converges) plus a polar rule between that circle and the ellipse (Gauss-Legendre from the
    boundary outwards, trapezoidal in the angle; the field by the layer potentials). The annulus holds
    a fifth of the energy; they agree to 1e-8 (measured 7.4e-10 with this rule and with rules 2 and 3
    times finer, and the energy is the same with twice the boundary nodes: what is left is the
    solve's own truncation, not either quadrature)."""
    from types import SimpleNamespace

    from scatter._energy_kernels import boundary_fields
    from scatter.energy import _h01
    from scatter.region import fluid_boundary

    a, b, alpha, centre = 0.8, 0.4, 0.4, np.array([0.6, 0.9])
    shapes = scatter.Shapes([Ellipse(a, b), Ellipse(0.5, 0.3)], [centre, [5.5, -2.0]], [alpha, 0.3], "rigid")
    region = scatter.Rectangle(-1.5, 3.0, -1.2, 3.2)
    sol = scatter.solve(shapes, scatter.LineSource([-6.0, 0.3]), FREQ, WATER)
    value = scatter.region_energy(sol, region)
    k, big = sol.system.k, 1.25 * shapes.radii[0]
    discs = SimpleNamespace(centers=shapes.centers, radii=np.array([big, shapes.radii[1]]))
    bq = fluid_boundary(region, discs, k)
    h01 = _h01(bq.points, shapes.centers, k)
    u, du, uk, duk = boundary_fields(bq.points, bq.normals, shapes.centers, h01, sol.system.scattered, sol.orders, k)
    outer = float(np.real(-0.25 / k * np.sum(bq.weights * (u.conj() * duk - uk * du.conj()))))
    theta = 2 * np.pi * np.arange(128) / 128
    rho = a * b / np.hypot(b * np.cos(theta), a * np.sin(theta))  # the ellipse in polar form about its centre
    x, w = np.polynomial.legendre.leggauss(16)
    r = rho[:, None] + (big - rho)[:, None] * (x + 1) / 2
    weights = ((big - rho)[:, None] / 2 * w * r * (2 * np.pi / 128)).ravel()
    local = np.stack([r * np.cos(theta)[:, None], r * np.sin(theta)[:, None]], -1).reshape(-1, 2)
    rot = np.array([[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]])
    inner = 0.5 * np.sum(weights * np.abs(sol.scattered(centre + local @ rot.T)) ** 2)
    assert 0.1 < inner / (inner + outer) < 0.3
    assert abs(value - (outer + inner)) < 1e-8 * value


@pytest.mark.parametrize("kind", KINDS)
def test_fields_near_and_inside_a_shape_agree_with_the_closed_form_of_an_offset_circle(kind):
    """A circle given as a user curve about a point 0.35 m off its centre is a shape whose
    circumscribed circle (1.15 m) holds 0.35 m of fluid around it: there the fields come from its layer
    potentials (refined towards the boundary), inside it (penetrable) from the interior potentials;
    both against the Cylinders solve of the same circle about its true centre, whose series converges
    everywhere outside (and inside) the circle. Order 40 for both, so that truncation does not
    limit the comparison near the surface."""
    a, off, alpha = 0.8, 0.35, 0.7
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    curve = FourierCurve.from_points(np.stack([off + a * np.cos(t), a * np.sin(t)], -1))
    ref_point = np.array([0.3, -0.2])
    true_center = ref_point + off * np.array([np.cos(alpha), np.sin(alpha)])
    src = scatter.LineSource([-10.0, 0.3])
    cyl = scatter.Cylinders([true_center, [3.0, 1.5]], [a, 0.5], kind, **_material(kind))
    shapes = scatter.Shapes([curve, CircleCurve(0.5)], [ref_point, [3.0, 1.5]], [alpha, 0.3], kind, **_material(kind))
    exact, sol = (scatter.solve(x, src, FREQ, WATER, order=40) for x in (cyl, shapes))
    rng = np.random.default_rng(1)
    ang = rng.uniform(0, 2 * np.pi, 40)
    # near (from 5 mm, a tenth of the solve's node spacing, where the finest refinement keeps 1e-10), and inside
    r = np.concatenate([a + np.geomspace(5e-3, 0.4, 30), rng.uniform(0.0, 0.75, 10)])
    pts = true_center + np.stack([r * np.cos(ang), r * np.sin(ang)], -1)
    fluid = r > a
    assert (np.linalg.norm(pts[fluid] - ref_point, axis=1) < shapes.radii[0]).any()  # near points exist
    got, want = sol.total(pts), exact.total(pts)
    if kind != "penetrable":
        assert np.abs(got[~fluid]).max() == 0.0
    assert _rel(got, want) < 1e-10
    assert _rel(sol.scattered(pts[fluid]), exact.scattered(pts[fluid])) < 1e-10
    # gradients (one order more singular: 1e-9) and the particle velocity, the interior density inside
    assert _rel(sol.pressure_gradient(pts), exact.pressure_gradient(pts)) < 1e-9
    assert _rel(sol.velocity(pts), exact.velocity(pts)) < 1e-9


@pytest.mark.parametrize(
    "shapes",
    [
        scatter.Shapes([Ellipse(1.0, 0.15)] * 2, [[0.0, 0.0], [2.3, 0.0]], [0.0, np.pi / 2], "rigid"),
        scatter.Shapes([Kite(0.5)] * 2, [[0.0, 0.0], [2.4, 0.0]], 0.0, "soft"),
    ],
    ids=["thin ellipses", "kites"],
)
def test_the_automatic_orders_of_close_shapes_meet_their_tolerance(shapes):
    """Two thin ellipses whose circumscribed circles are 0.3 m apart (a neighbour's focus 1.3 m from a
    centre: its field's re-expansion converges as 0.77^n) and two close kites: the a-posteriori check
    raises the orders until the TSCS is within 1e-9 of a solve at order 60 (the a-priori estimate
    alone, 27 and 26, leaves 1.3e-7 and 5.9e-10)."""
    src = scatter.LineSource([-10.0, 0.3])
    auto, ref = scatter.solve(shapes, src, FREQ, WATER), scatter.solve(shapes, src, FREQ, WATER, order=60)
    assert abs(auto.tscs() - ref.tscs()) < 1e-9 * ref.tscs()


@pytest.mark.parametrize("kind", KINDS)
def test_boundary_conditions_hold_on_a_star_in_a_layout(kind):
    """The fields of the layer potentials extrapolated to the boundary of a rotated star beside an
    ellipse (cubic extrapolation from 4, 8 and 12 mm off, error O(d^3)): soft P = 0, rigid dP/dn = 0,
    penetrable P and (1/rho) dP/dn continuous (density 1800 inside), to 1e-4 of the field's scale,
    and falling as the extrapolation distances halve."""
    curve, angle, center = Star(0.8, 0.2, 4), 0.4, np.array([0.2, -0.1])
    material = dict(sound_speed=C1, density=1800.0) if kind == "penetrable" else {}
    shapes = scatter.Shapes([curve, Ellipse(0.5, 0.3)], [center, [3.0, 1.5]], [angle, 0.3], kind, **material)
    sol = scatter.solve(shapes, scatter.LineSource([-10.0, 0.3]), FREQ, WATER)
    x, dx, _ = curve.frame(np.linspace(0, 2 * np.pi, 16, endpoint=False))
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    nu = (np.stack([dx[:, 1], -dx[:, 0]], -1) / np.linalg.norm(dx, axis=1)[:, None]) @ rot.T
    xb = x @ rot.T + center
    scale = np.abs(sol.incident(xb)).max()
    gscale = np.abs(sol.pressure_gradient(xb + 0.05 * nu)).max()

    def at_surface(f, d):  # cubic extrapolation to distance 0 along the normal
        return 3 * f(d) - 3 * f(2 * d) + f(3 * d)

    def pressure(d):
        return sol.total(xb + d * nu)

    def flux(d):  # (1/rho) dP/dn
        rho = WATER.density if d > 0 else material.get("density", WATER.density)
        return np.einsum("pd,pd->p", sol.pressure_gradient(xb + d * nu), nu) / rho

    errors = []
    for d in (8e-3, 4e-3):
        if kind == "soft":
            errors.append(np.abs(at_surface(pressure, d)).max() / scale)
        elif kind == "rigid":
            errors.append(np.abs(at_surface(flux, d)).max() * WATER.density / gscale)
        else:
            jump_p = np.abs(at_surface(pressure, d) - at_surface(pressure, -d)).max() / scale
            jump_v = np.abs(at_surface(flux, d) - at_surface(flux, -d)).max() * WATER.density / gscale
            errors.append(max(jump_p, jump_v))
    assert errors[1] < 1e-4 and errors[1] < errors[0] / 4


def test_bad_layouts_of_shapes_are_refused():
    with pytest.raises(ValueError, match="intersect"):
        scatter.Shapes([Ellipse(1.0, 0.3), Ellipse(1.0, 0.3)], [[0, 0], [1.5, 0.0]], [0.0, 0.0], "rigid")
    # apart on their true boundaries (an ellipse beside a thin one rotated upright) but not on their
    # circumscribed circles: built, and refused by the T-matrix solve, which names the remedy
    apart = scatter.Shapes([Ellipse(1.0, 0.2), Ellipse(1.0, 0.2)], [[0, 0], [1.5, 0.0]], [0.0, np.pi / 2], "rigid")
    with pytest.raises(ValueError, match="circumscribed circles of these shapes overlap"):
        scatter.solve(apart, scatter.LineSource([-10.0, 0.0]), FREQ, WATER)
    shapes = _mixed()
    sol = scatter.solve(shapes, scatter.LineSource([-10.0, 0.0]), FREQ, WATER)
    with pytest.raises(ValueError, match="fluid only"):
        sol.scattered(np.array([[0.5, 0.1]]))  # inside the ellipse
    with pytest.raises(ValueError, match="Curve objects"):
        scatter.Shapes([Ellipse(), "circle"], [[0, 0], [5, 0]])
    with pytest.raises(ValueError, match="line source"):
        scatter.solve(shapes, scatter.LineSource([0.0, 0.8]), FREQ, WATER)
