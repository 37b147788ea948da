"""The fast multipole product (scatter._fmm) against the direct pair sums it replaces, the solver with
it against the dense LU, its gradient identity, and its bad input."""

import numpy as np
import pytest
from scipy import special

import scatter
from control.scenarios import WORLD
from scatter._fmm import FMMProduct, _toeplitz_matrix
from scatter._translation_kernels import DirectProduct, pair_hankels, translate
from scatter.bessel import outgoing_waves, regular_waves

K = 2 * np.pi * WORLD.frequency / WORLD.medium.sound_speed


def _lattice(m, pitch=1.0):
    side = int(np.ceil(np.sqrt(m)))
    x = np.arange(side) * pitch
    return np.stack(np.meshgrid(x, x), axis=-1).reshape(-1, 2)[:m]


def _clusters(m, seed=0):
    """Two clusters 60 m apart and a line of cylinders between them: empty boxes, uneven leaves."""
    rng = np.random.default_rng(seed)
    a = _lattice(m // 3, 1.1) + rng.uniform(-0.05, 0.05, (m // 3, 2))
    b = _lattice(m // 3, 1.3) + np.array([60.0, 20.0])
    line = np.stack([np.linspace(5.0, 55.0, m - 2 * (m // 3)), np.full(m - 2 * (m // 3), 40.0)], axis=1)
    return np.concatenate([a, b, line])


LAYOUTS = {
    "lattice": lambda: (_lattice(400), np.full(400, 0.3)),
    "clusters": lambda: (_clusters(300), np.random.default_rng(1).uniform(0.1, 0.24, 300)),
    "line": lambda: (np.stack([np.arange(200) * 0.9, np.zeros(200)], axis=1), np.full(200, 0.35)),
}


def test_the_layouts_are_valid():
    for name, make in LAYOUTS.items():
        centers, radii = make()
        scatter.Cylinders(centers, radii, "rigid")  # no overlaps: the balanced norm's premise holds


def _balanced_error(centers, radii, nmax, tol, leaf, adjoint, low, nout):
    """The FMM product's error relative to the direct one in the solver's balanced norm: inputs
    ``x / |H_m(k a)|`` (the waves' size on their cylinder's surface), outputs weighted by
    ``|J_n(k a)|`` (what ``D T`` keeps of them)."""
    rng = np.random.default_rng(0)
    m = len(centers)
    n_in, n_out = np.arange(-nmax, nmax + 1), np.arange(-nout, nout + 1)
    x = rng.standard_normal((m, 2 * nmax + 1)) + 1j * rng.standard_normal((m, 2 * nmax + 1))
    x[:, np.abs(n_in) > low] = 0.0
    x /= np.abs(special.hankel1(n_in[None, :], K * radii[:, None]))
    fmm = FMMProduct(centers, radii, K, nmax, tol, leaf=leaf)
    got = fmm.apply(x, adjoint=adjoint, low=low, nout=nout)
    wide = np.zeros((m, 2 * nout + 1), complex)  # the direct product at the output's width
    top = min(nmax, nout)
    wide[:, nout - top : nout + top + 1] = x[:, nmax - top : nmax + top + 1]
    if nout > nmax:
        want = translate(centers, pair_hankels(centers, K), K, nout, wide, adjoint, low)
    else:
        want = translate(centers, pair_hankels(centers, K), K, nmax, x, adjoint, low)[:, nmax - nout : nmax + nout + 1]
    weight = np.abs(special.jv(n_out[None, :], K * radii[:, None]))
    return float(np.abs((got - want) * weight).max() / np.abs(want * weight).max()), fmm


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
@pytest.mark.parametrize("tol", [1e-6, 1e-10])
def test_the_fmm_product_is_the_direct_product_to_its_tolerance(layout, tol):
    """Forward and adjoint, through a tree of at least three levels (leaf to leaf M2L, M2M and L2L
    all used), on a lattice, two clusters with a line between (empty boxes, uneven leaves) and a
    line: within 10x of the tolerance in the balanced norm."""
    centers, radii = LAYOUTS[layout]()
    for adjoint in (False, True):
        err, fmm = _balanced_error(centers, radii, 6, tol, 3, adjoint, 6, 6)
        assert fmm.depth >= 3, fmm.depth
        assert err <= 10 * tol, (layout, adjoint, err)


@pytest.mark.parametrize("low, nout", [(2, 6), (6, 7), (0, 0)])
def test_the_fmm_product_of_low_orders_and_one_order_more(low, nout):
    """Inputs holding only the orders ``|m| <= low`` (the coarse level's products) and outputs one
    order beyond the inputs' (the gradient's): as the direct product, forward and adjoint."""
    centers, radii = LAYOUTS["clusters"]()
    for adjoint in (False, True):
        err, _ = _balanced_error(centers, radii, 6, 1e-9, 3, adjoint, low, nout)
        assert err <= 1e-8, (adjoint, err)


def test_graf_translations_compose():
    """The three translations the tree chains, each against the wave it re-expands at a point: an
    outgoing wave moved to a farther centre (``Z = J``), turned into a regular expansion about a
    distant one (``Z = H``), and a regular wave moved (``Z = J``): DLMF 10.23.7 to 1e-12."""
    rng = np.random.default_rng(3)
    p, src, far = 40, np.array([0.2, -0.1]), np.array([6.0, 3.0])

    def wave(kind, n, v):
        r, phi = np.hypot(*v), np.arctan2(v[1], v[0])
        z = special.hankel1(n, K * r) if kind == "H" else special.jv(n, K * r)
        return z * np.exp(1j * n * phi)

    alpha = rng.standard_normal(7) + 1j * rng.standard_normal(7)  # orders -3..3 at src
    ords = np.arange(-3, 4)
    point = np.array([5.2, 3.4])  # near far, far from src and the origin

    def field_at(x):
        return sum(a * wave("H", n, x - src) for a, n in zip(alpha, ords))

    # outgoing at src -> outgoing at the origin (P2M / M2M)
    beta = alpha @ _toeplitz_matrix(regular_waves(-src[None, :], K, 3 + p)[0], 3, p)
    outgoing = sum(b * wave("H", n, point) for b, n in zip(beta, range(-p, p + 1)))
    # outgoing at the origin -> regular about far (M2L)
    gamma = beta @ _toeplitz_matrix(outgoing_waves(far[None, :], K, 2 * p)[0], p, p)
    regular = sum(g * wave("J", n, point - far) for g, n in zip(gamma, range(-p, p + 1)))
    # regular about far -> regular about a nearby centre (L2L / L2P)
    near = far + np.array([-0.5, 0.3])
    delta = gamma @ _toeplitz_matrix(regular_waves((near - far)[None, :], K, 2 * p)[0], p, p)
    moved = sum(d * wave("J", n, point - near) for d, n in zip(delta, range(-p, p + 1)))
    want = field_at(point)
    for got in (outgoing, regular, moved):
        assert abs(got - want) <= 1e-11 * abs(want), (got, want)


def test_fmm_gradient_from_two_products_is_the_pair_sum():
    """The centre gradient's translation term from ``S b`` and ``S^T mu`` at one order more (the
    FMM's path) equals the direct pass over the ordered pairs, on the same solved system."""
    cyl = scatter.Cylinders(_clusters(150), np.full(150, 0.3), ["rigid"] * 150)
    sol = scatter.solve(cyl, scatter.PlaneWave(), WORLD.frequency, WORLD.medium, order=5, method="iterative",
                        product="direct")  # fmt: skip
    system = sol.system
    rng = np.random.default_rng(2)
    mu = (rng.standard_normal(system.active.shape) + 1j * rng.standard_normal(system.active.shape)) * system.active
    direct = system.translation_gradient(mu)
    system.product = FMMProduct(cyl.centers, cyl.radii, system.k, system.nmax, 1e-12, leaf=3)
    fast = system.translation_gradient(mu)
    np.testing.assert_allclose(fast, direct, rtol=0, atol=1e-9 * np.abs(direct).max())


def test_solve_with_the_fmm_product_agrees_with_the_dense_solver():
    """Coefficients, TSCS and its full gradient of a mixed layout (three kinds, radii 0.2-0.7 m)
    solved by GMRES with the FMM product against the dense LU."""
    from test_iterative import mixed_layout

    cyl = mixed_layout(120, seed=4)
    src = scatter.LineSource(WORLD.source_position)
    args = (cyl, src, WORLD.frequency, WORLD.medium)
    dense = scatter.tscs_and_gradient(*args, order=6, method="tmatrix")
    fast = scatter.tscs_and_gradient(*args, order=6, method="iterative", product="fmm")
    sol = scatter.solve(*args, order=6, method="iterative", product="fmm")
    assert isinstance(sol.system.product, FMMProduct)
    ref = scatter.solve(*args, order=6, method="tmatrix")
    b, b_ref = sol.system.scattered, ref.system.scattered
    assert np.abs(b - b_ref).max() <= 1e-8 * np.abs(b_ref).max()
    for got, want in zip(fast, dense):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-8 * np.max(np.abs(want)))


def test_auto_falls_back_to_the_direct_product_where_the_fmm_cannot_meet_its_tolerance(monkeypatch):
    """A line of 500 cylinders at 1 kHz needs more than 400 orders at its top level: ``product="fmm"``
    refuses it naming the cap, ``"auto"`` warns and solves with the direct product (its table
    present, no FMM), agreeing with the dense solver."""
    import scatter.iterative as iterative

    monkeypatch.setattr(iterative, "FMM_MIN_CYLINDERS", 100)
    line = scatter.Cylinders(np.stack([np.arange(120) * 3.0, np.zeros(120)], axis=1), 0.3, "rigid")
    monkeypatch.setattr("scatter._fmm._ORDER_CAP", 60)
    args = (line, scatter.PlaneWave(), WORLD.frequency, WORLD.medium)
    with pytest.raises(ValueError, match="more than order 60"):
        scatter.solve(*args, order=4, method="iterative", product="fmm")
    with pytest.warns(RuntimeWarning, match="product='auto' takes the direct product"):
        sol = scatter.solve(*args, order=4, method="iterative")
    assert isinstance(sol.system.product, DirectProduct)
    ref = scatter.solve(*args, order=4, method="tmatrix")
    assert np.abs(sol.coefficients - ref.coefficients).max() <= 1e-8 * np.abs(ref.coefficients).max()


def test_fmm_bad_input_is_named():
    centers, radii = LAYOUTS["line"]()
    with pytest.raises(ValueError, match="valid products"):
        scatter.solve(scatter.Cylinders(centers[:20], radii[:20], ["rigid"] * 20), scatter.PlaneWave(),
                      WORLD.frequency, WORLD.medium, method="iterative", product="multipole")  # fmt: skip
    with pytest.raises(ValueError, match=r"tolerance must lie in \(0, 1\)"):
        FMMProduct(centers, radii, K, 4, 0.0)
    with pytest.raises(ValueError, match="real positive wavenumber"):
        FMMProduct(centers, radii, K + 0.1j, 4, 1e-8)
    with pytest.raises(ValueError, match="too small for their cylinders"):  # 4 large cylinders, level-2 boxes of 0.5 m
        FMMProduct(np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [2.0, 2.0]]), np.full(4, 0.9), K, 4, 1e-8)
    fmm = FMMProduct(centers, radii, K, 4, 1e-8)
    with pytest.raises(ValueError, match="must be"):
        fmm.apply(np.zeros((len(centers), 7), complex))
    with pytest.raises(ValueError, match="low must lie"):
        fmm.apply(np.zeros((len(centers), 9), complex), nout=6)
