"""The iterative (GMRES, matrix-free) solver against the dense LU: coefficients, energies, TSCS and
their adjoint gradients, its GMRES record, and its errors."""

import numpy as np
import pytest

import scatter
from control.scenarios import WORLD
from scatter._hodlr import HODLR
from scatter.iterative import GMRESError
from scatter.multiple import DenseLU

KINDS = ("penetrable", "rigid", "soft")


def mixed_layout(m: int, seed: int = 0, half_width: float = None) -> scatter.Cylinders:
    """``m`` cylinders of mixed kinds and materials, radii 0.2-0.7 m, gaps >= 0.5 m, at least 1.5 m
    from the source, uniform in a square that keeps the density of about one per 16 m^2."""
    rng = np.random.default_rng(seed)
    half = half_width or 2.0 * np.sqrt(m)
    xs = np.asarray(WORLD.source_position, float)
    centers, radii = [], []
    while len(centers) < m:
        c, a = rng.uniform(-half, half, 2), rng.uniform(0.2, 0.7)
        if np.hypot(*(c - xs)) < a + 1.5:
            continue
        if all(np.hypot(*(c - q)) > a + b + 0.5 for q, b in zip(centers, radii)):
            centers.append(c)
            radii.append(a)
    kinds = [KINDS[i % 3] for i in range(m)]
    return scatter.Cylinders(
        np.array(centers),
        np.array(radii),
        kinds,
        sound_speed=rng.uniform(900.0, 1800.0, m),
        density=rng.uniform(700.0, 2200.0, m),
    )


def _from_lu(lu) -> np.ndarray:
    """The matrix ``A = P L U`` of scipy's ``lu_factor`` output (row swaps i <-> piv[i] in order)."""
    lu_mat, piv = lu
    product = (np.tril(lu_mat, -1) + np.eye(len(piv))) @ np.triu(lu_mat)
    perm = np.arange(len(piv))
    for i, p in enumerate(piv):
        perm[[i, p]] = perm[[p, i]]
    out = np.empty_like(product)
    out[perm] = product
    return out


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("nmax, low", [(5, 5), (5, 1), (5, 0), (0, 0), (1, 1)])
def test_the_matrix_free_product_is_the_dense_translation_matrix(nmax, low):
    """The compiled product (rows of waves by order difference, three orders at a time, the
    adjoint from conjugated Hankel values) against the assembled ``S`` of the dense solver and its
    conjugate transpose, for vectors with only the orders ``|m| <= low``: agreement to rounding."""
    from scatter._translation_kernels import pair_hankels, translate
    from scatter.multiple import translation_matrix

    cyl = mixed_layout(17, seed=3)
    k = 2 * np.pi * WORLD.frequency / WORLD.medium.sound_speed
    width = 2 * nmax + 1
    _, smat = translation_matrix(cyl.centers, k, nmax, np.ones(17 * width, bool))
    rng = np.random.default_rng(4)
    x = rng.standard_normal((17, width)) + 1j * rng.standard_normal((17, width))
    x[:, : nmax - low] = 0.0
    x[:, nmax + low + 1 :] = 0.0
    h01 = pair_hankels(cyl.centers, k)
    h01[np.arange(17), np.arange(17)] = np.nan  # the kernel must not read a cylinder's pair with itself
    forward = translate(cyl.centers, h01, k, nmax, x, False, low)
    adjoint = translate(cyl.centers, h01, k, nmax, x, True, low)
    assert _rel(forward.ravel(), smat @ x.ravel()) < 1e-12
    assert _rel(adjoint.ravel(), smat.conj().T @ x.ravel()) < 1e-12


@pytest.mark.parametrize("m, source", [(40, "line"), (120, "plane")])
def test_iterative_agrees_with_the_dense_solver(m, source):
    """Coefficients to 1e-8 relative and the TSCS and region-energy gradients to 1e-6 (issue goals),
    for mixed kinds, materials and per-cylinder orders."""
    cyl = mixed_layout(m, seed=m)
    src = WORLD.line_source() if source == "line" else scatter.PlaneWave(0.3)
    dense = scatter.solve(cyl, src, WORLD.frequency, WORLD.medium, method="tmatrix")
    it = scatter.solve(cyl, src, WORLD.frequency, WORLD.medium, method="iterative")
    assert it.method == "iterative" and dense.method == "tmatrix" and np.array_equal(it.orders, dense.orders)
    assert _rel(it.coefficients, dense.coefficients) < 1e-8
    assert _rel(it.exciting_coefficients, dense.exciting_coefficients) < 1e-8
    s_d, c_d, r_d = scatter.tscs_gradient(dense)
    s_i, c_i, r_i = scatter.tscs_gradient(it)
    assert s_i == pytest.approx(s_d, rel=1e-8)
    assert _rel(c_i, c_d) < 1e-6 and _rel(r_i, r_d) < 1e-6
    e_d = scatter.region_energy(dense, WORLD.focus_region, gradient=True)
    e_i = scatter.region_energy(it, WORLD.focus_region, gradient=True)
    assert e_i[0] == pytest.approx(e_d[0], rel=1e-8)
    assert _rel(e_i[1], e_d[1]) < 1e-6 and _rel(e_i[2], e_d[2]) < 1e-6
    # the GMRES record: one solve and two adjoint solves, each at its tolerance
    assert set(it.iterations) == {"solve", "adjoint 1", "adjoint 2"} and it.iterations["solve"] > 0
    assert 0 < it.residual <= 10 * scatter.iterative.DEFAULT_RTOL
    assert dense.iterations is None and dense.residual is None


@pytest.mark.slow
def test_iterative_agrees_with_the_dense_solver_at_300_cylinders():
    cyl = mixed_layout(300, seed=3)
    src = WORLD.line_source()
    dense = scatter.solve(cyl, src, WORLD.frequency, WORLD.medium, method="tmatrix")
    it = scatter.solve(cyl, src, WORLD.frequency, WORLD.medium, method="iterative")
    assert _rel(it.coefficients, dense.coefficients) < 1e-8
    s_d, c_d, r_d = scatter.tscs_gradient(dense)
    s_i, c_i, r_i = scatter.tscs_gradient(it)
    assert _rel(c_i, c_d) < 1e-6 and _rel(r_i, r_d) < 1e-6


def test_one_cylinder_needs_no_iteration_and_matches_its_t_matrix():
    """Alone, a cylinder's coefficients are its T-matrix times the incident ones: the right-hand
    side is the solution, which GMRES finds in one step."""
    cyl = scatter.Cylinders([[1.0, 2.0]], [0.6], "rigid")
    dense = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium, method="tmatrix")
    it = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium, method="iterative")
    assert _rel(it.coefficients, dense.coefficients) < 1e-12 and it.iterations["solve"] <= 1


def test_box_preconditioner_cuts_iterations_and_not_accuracy():
    """Exact solves within boxes of 20 cylinders: the same coefficients (1e-9) in fewer iterations
    than with the single-cylinder blocks alone; one box holding every cylinder is the dense solve,
    reached in one iteration (the boxes alone: no coarse level)."""
    cyl = mixed_layout(80, seed=5)
    args = (cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    plain = scatter.solve(*args, method="iterative", box=1, coarse=None)
    boxed = scatter.solve(*args, method="iterative", box=20, coarse=None)
    whole = scatter.solve(*args, method="iterative", box=80)
    assert _rel(boxed.coefficients, plain.coefficients) < 1e-9 and _rel(whole.coefficients, plain.coefficients) < 1e-9
    assert boxed.iterations["solve"] < plain.iterations["solve"] and whole.iterations["solve"] == 1


def test_several_boxes_agree_with_the_dense_solver_and_each_box_is_its_restriction():
    """Boxes of 20 of 120 cylinders: the forward and both adjoint solves iterate, and agree with the
    dense LU; each box's matrix is the dense balanced matrix restricted to its unknowns."""
    from scatter.iterative import _boxes

    cyl = mixed_layout(120, seed=7)
    src = WORLD.line_source()
    dense = scatter.solve(cyl, src, WORLD.frequency, WORLD.medium, method="tmatrix")
    it = scatter.solve(cyl, src, WORLD.frequency, WORLD.medium, method="iterative", box=20)
    assert min(it.iterations["solve"], dense.orders.size) > 1
    assert _rel(it.coefficients, dense.coefficients) < 1e-8
    s_d, c_d, r_d = scatter.tscs_gradient(dense)
    s_i, c_i, r_i = scatter.tscs_gradient(it)
    assert _rel(c_i, c_d) < 1e-6 and _rel(r_i, r_d) < 1e-6 and it.iterations["adjoint 1"] > 1
    full = _from_lu(dense.system.lu)  # the dense balanced matrix, I - D T S D^-1
    for unknowns, lu in it.system.blocks:
        np.testing.assert_allclose(_from_lu(lu), full[np.ix_(unknowns, unknowns)], rtol=0, atol=1e-9)
    sizes = [len(b) for b in _boxes(np.column_stack([np.arange(500.0), np.zeros(500)]), 64)]
    assert max(sizes) <= 64 and sum(sizes) == 500  # a line of cylinders: boxes of the asked size
    assert len(sizes) == 8 and min(sizes) >= 62  # ceil(500 / 64) boxes, as equal as they can be
    grid = np.stack(np.meshgrid(np.arange(18.0), np.arange(18.0)), -1).reshape(-1, 2)[:300]
    assert sorted(len(b) for b in _boxes(grid, 64)) == [60] * 5  # not 8 of 37: fewer, larger boxes


def test_coarse_level_cuts_iterations_and_is_the_dense_matrix_restricted_to_its_orders():
    """The two-level preconditioner (boxes of 16 and the coarse level of the strongly scattering
    orders) agrees with the dense LU (coefficients 1e-8, gradients 1e-6) in a fraction of the
    iterations of the boxes alone (measured: 6 against 74 for the solve); its matrix is the dense
    balanced matrix restricted to its unknowns, which are the orders ``|n| <= min(p, n_j)``."""
    cyl = mixed_layout(120, seed=7)
    args = (cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    dense = scatter.solve(*args, method="tmatrix")
    boxes = scatter.solve(*args, method="iterative", box=16, coarse=None)
    both = scatter.solve(*args, method="iterative", box=16)
    level = both.system.coarse
    assert boxes.system.coarse is None and level.order >= 1
    assert 4 * both.iterations["solve"] < boxes.iterations["solve"]
    assert _rel(both.coefficients, dense.coefficients) < 1e-8
    s_d, c_d, r_d = scatter.tscs_gradient(dense)
    s_i, c_i, r_i = scatter.tscs_gradient(both)
    assert _rel(c_i, c_d) < 1e-6 and _rel(r_i, r_d) < 1e-6 and 4 * both.iterations["adjoint 1"] < 74
    orders = np.concatenate([np.arange(-n, n + 1) for n in dense.orders])  # each compact unknown's order
    owner = np.repeat(np.arange(len(cyl)), 2 * dense.orders + 1)
    expected = np.flatnonzero(np.abs(orders) <= np.minimum(level.order, dense.orders[owner]))
    np.testing.assert_array_equal(np.sort(level.unknowns), expected)
    full = _from_lu(dense.system.lu)
    np.testing.assert_allclose(_from_lu(level.factor), full[np.ix_(level.unknowns, level.unknowns)], rtol=0, atol=1e-9)
    # orders below the coarse level's (0-5 against p = 2): those cylinders bring all their orders
    small = mixed_layout(30, seed=11)
    orders = np.tile([1, 2, 3, 4, 5, 0], 5)
    args = (small, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    dense = scatter.solve(*args, order=orders, method="tmatrix")
    it = scatter.solve(*args, order=orders, method="iterative", box=4, coarse=2)
    assert it.system.coarse.unknowns.size == int(np.sum(2 * np.minimum(orders, 2) + 1))
    assert _rel(it.coefficients, dense.coefficients) < 1e-8
    full = _from_lu(dense.system.lu)
    cu = it.system.coarse.unknowns
    np.testing.assert_allclose(_from_lu(it.system.coarse.factor), full[np.ix_(cu, cu)], rtol=0, atol=1e-9)


def test_coarse_order_holds_the_strongly_scattering_orders_within_its_size(monkeypatch):
    """Rigid r = 0.3 m at 1 kHz: |T_n| = 0.65, 0.32, 0.17, 0.012 (n = 0..3), so the automatic order is 2
    (|T_2| >= COARSE_T = 0.05 > |T_3|), factorized densely up to COARSE_MAX_UNKNOWNS and
    hierarchically beyond; a fixed order above the highest is the highest; anything else is named."""
    import scatter.iterative as iterative

    x = np.arange(5) * 1.0
    cyl = scatter.Cylinders(np.stack(np.meshgrid(x, x), -1).reshape(-1, 2), 0.3, "rigid")
    args = (cyl, scatter.PlaneWave(), 1000.0, scatter.Medium(1531.0, 1000.0))
    level = scatter.solve(*args, order=7, method="iterative", box=4).system.coarse
    assert level.order == 2 and level.unknowns.size == 25 * 5 and isinstance(level.factor, DenseLU)
    monkeypatch.setattr(
        iterative, "COARSE_MAX_UNKNOWNS", 25 * 3
    )  # beyond it: the same order, factorized hierarchically
    level = scatter.solve(*args, order=7, method="iterative", box=4).system.coarse
    assert level.order == 2 and isinstance(level.factor, HODLR)
    assert scatter.solve(*args, order=3, method="iterative", box=4, coarse=9).system.coarse.order == 3
    for bad in ("fine", -1, True, 1.5):
        with pytest.raises(ValueError, match=r"coarse must be 'auto', None or a non-negative order; got"):
            scatter.solve(*args, order=3, method="iterative", coarse=bad)


def test_coarse_translations_are_reciprocal():
    """Graf reciprocity, which the hierarchical coarse level uses to compress one block of each pair:
    ``S_ba = (Pi S_ab Pi)^T``, ``Pi`` reversing each cylinder's orders with the sign ``(-1)^n``
    (``h_{m-n}(c_l - c_j) = (-1)^{m-n} h_{n-m}(c_j - c_l)``); and the blocks are the rows and
    columns of the whole coarse matrix."""
    from scatter._translation_kernels import coarse_block, coarse_translations, pair_hankels

    cyl = mixed_layout(12, seed=5)
    k = 2 * np.pi * WORLD.frequency / WORLD.medium.sound_speed
    h01 = pair_hankels(cyl.centers, k)
    a, b, p = np.array([0, 3, 4, 7]), np.array([1, 2, 5, 6, 8, 9, 10]), 2
    w = 2 * p + 1
    sab = coarse_block(cyl.centers, h01[np.ix_(a, b)], k, p, a, b)
    sba = coarse_block(cyl.centers, h01[np.ix_(b, a)], k, p, b, a)
    flip = np.diag((-1.0) ** np.arange(-p, p + 1))[::-1]  # (Pi x)_n = (-1)^n x_{-n}, per cylinder
    pa, pb = np.kron(np.eye(a.size), flip), np.kron(np.eye(b.size), flip)
    np.testing.assert_allclose(sba, (pa @ sab @ pb).T, rtol=0, atol=1e-12 * np.abs(sab).max())
    whole = coarse_translations(cyl.centers, h01, k, p).T  # S_c
    rows = (a[:, None] * w + np.arange(w)).ravel()
    cols = (b[:, None] * w + np.arange(w)).ravel()
    np.testing.assert_array_equal(sab, whole[np.ix_(rows, cols)])


def test_hierarchical_coarse_level_is_the_inverse_of_the_dense_one(monkeypatch):
    """The HODLR factorization of the coarse level (leaves of 8 cylinders: four levels of
    compressed blocks) solves ``A_c`` and ``A_c^H`` as the dense LU does, within 10x its block
    tolerance (measured: 0.6x and 0.9x at 1e-4, 0.6x at 1e-6; cond A_c = 64), for one and several
    right-hand sides; with it the solver agrees with the dense one (coefficients 1e-8, gradients
    1e-6) in the iterations of the dense coarse level."""
    import scatter.iterative as iterative

    cyl = mixed_layout(120, seed=7)
    args = (cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    dense = scatter.solve(*args, method="tmatrix")
    exact = scatter.solve(*args, method="iterative", box=16)
    monkeypatch.setattr(iterative, "COARSE_MAX_UNKNOWNS", 10)
    monkeypatch.setattr(iterative, "COARSE_HODLR_LEAF", 8)
    hier = scatter.solve(*args, method="iterative", box=16)
    level = hier.system.coarse
    assert isinstance(level.factor, HODLR) and len(level.factor.ranks) == 4
    cu = level.unknowns
    a_c = _from_lu(dense.system.lu)[np.ix_(cu, cu)]
    rng = np.random.default_rng(2)
    b = rng.standard_normal((cu.size, 3)) + 1j * rng.standard_normal((cu.size, 3))
    for adjoint, mat in ((False, a_c), (True, a_c.conj().T)):
        x = np.linalg.solve(mat, b)
        assert _rel(level.factor.solve(b, adjoint), x) < 10 * iterative.COARSE_HODLR_TOL
        assert _rel(level.solve(b[:, 0], adjoint), x[:, 0]) < 10 * iterative.COARSE_HODLR_TOL
    assert abs(hier.iterations["solve"] - exact.iterations["solve"]) <= 1
    assert _rel(hier.coefficients, dense.coefficients) < 1e-8
    _, c_d, r_d = scatter.tscs_gradient(dense)
    _, c_h, r_h = scatter.tscs_gradient(hier)
    assert _rel(c_h, c_d) < 1e-6 and _rel(r_h, r_d) < 1e-6


def test_hodlr_names_its_bad_input():
    from scatter._hodlr import HODLR

    centers, counts = np.zeros((2, 2)), np.array([3, 3])
    kernel = lambda r, c: np.zeros((3 * len(r), 3 * len(c)))  # noqa: E731
    ones = np.ones(6)
    for tol in (0.0, 1.0, np.nan):
        with pytest.raises(ValueError, match="tolerance must lie in"):
            HODLR(centers, counts, kernel, ones, ones, tol=tol)
    with pytest.raises(ValueError, match="at least one cylinder"):
        HODLR(centers, counts, kernel, ones, ones, leaf=0)
    with pytest.raises(ValueError, match="orders -q..q"):
        HODLR(centers, np.array([3, 2]), kernel, ones[:5], ones[:5])
    with pytest.raises(ValueError, match=r"one value per unknown, \(6,\)"):
        HODLR(centers, counts, kernel, ones[:5], ones)
    with pytest.raises(ValueError, match="must have 6 rows"):
        HODLR(centers, counts, kernel, ones, ones).solve(np.ones(5))


def test_gmres_that_stops_short_names_its_tolerance_iterations_and_residual():
    cyl = mixed_layout(30, seed=1)
    with pytest.raises(GMRESError, match=r"rtol = 1e-11 .* relative residual .* after 2 iterations .* maxiter 1"):
        scatter.solve(
            cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium, method="iterative", restart=2, maxiter=1, box=1
        )
    with pytest.raises(ValueError, match=r"rtol must lie in \(0, 1\); got 0"):
        scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium, method="iterative", rtol=0)
    with pytest.raises(ValueError, match="GMRES maxiter must be a positive integer; got 0"):
        scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium, method="iterative", maxiter=0)
    for bad in ("multipole", ["fmm"]):  # a name that is no product, and no name at all
        with pytest.raises(ValueError, match=r"unknown product .*; valid products are \['auto', 'direct', 'fmm'\]"):
            scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium, method="iterative", product=bad)


def test_a_layout_too_large_for_the_dense_solver_names_its_memory_and_the_iterative_method(monkeypatch):
    from scatter.multiple import dense_bytes

    assert dense_bytes(1000, 15) / 2**30 == pytest.approx(10.5, rel=0.01)  # M = 1,000 at order 7: 3 x 3.4 GiB
    import scatter.multiple as multiple

    assert multiple.available_memory() > 0  # read from /proc/meminfo here
    monkeypatch.setattr(multiple, "available_memory", lambda: 4 * 2**20)
    cyl = mixed_layout(20, seed=2)
    with pytest.raises(MemoryError, match=r"M = 20 cylinders .* needs about .* GiB .* method='iterative'"):
        scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium, method="tmatrix")
    # the default method chooses GMRES where the dense solve does not fit
    assert scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium).method == "iterative"
    it = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium, method="iterative", box=1)
    assert it.iterations["solve"] > 0


def test_auto_method_takes_the_dense_solver_when_small_and_gmres_beyond(monkeypatch):
    """``method="auto"``: the dense LU below the threshold, GMRES above it or where the dense memory
    does not fit; the same answer either way (1e-8)."""
    import scatter.multiple as multiple
    import scatter.solvers as solvers

    cyl = mixed_layout(20, seed=3)
    args = (cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    small = scatter.solve(*args, method="auto")
    assert small.method == "tmatrix"
    monkeypatch.setattr(solvers, "AUTO_DENSE_UNKNOWNS", 10)
    large = scatter.solve(*args, method="auto")
    assert large.method == "iterative"
    assert _rel(large.coefficients, small.coefficients) < 1e-8
    monkeypatch.setattr(solvers, "AUTO_DENSE_UNKNOWNS", 10**6)
    monkeypatch.setattr(multiple, "available_memory", lambda: 4 * 2**20)
    assert scatter.solve(*args, method="auto").method == "iterative"
    monkeypatch.setattr(multiple, "available_memory", lambda: 2**40)
    with pytest.raises(ValueError, match=r"GMRES options \['box'\] .* chose the dense solver"):
        scatter.solve(*args, method="auto", box=8)


def test_auto_boxes_hold_about_a_fixed_number_of_unknowns():
    """``box="auto"``: about BOX_UNKNOWNS unknowns per box whatever the order (64 cylinders at order
    7, fewer at higher orders), the same answer as an explicit box; a box that is neither 'auto' nor
    a positive count is refused, naming what arrived."""
    from scatter.iterative import BOX_UNKNOWNS, _box_size

    assert _box_size("auto", np.full(10, 7)) == 64 == BOX_UNKNOWNS // 15
    assert _box_size("auto", np.full(10, 12)) == 38 and _box_size("auto", np.full(3, 200)) == 2
    cyl = mixed_layout(60, seed=4)
    args = (cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    auto = scatter.solve(*args, method="iterative")
    explicit = scatter.solve(*args, method="iterative", box=_box_size("auto", auto.orders))
    assert _rel(auto.coefficients, explicit.coefficients) < 1e-12
    for bad in ("big", 2.5, True):
        with pytest.raises(ValueError, match=r"box must be 'auto' or a positive number of cylinders; got"):
            scatter.solve(*args, method="iterative", box=bad)
    with pytest.raises(ValueError, match="GMRES box must be a positive integer; got 0"):
        scatter.solve(*args, method="iterative", box=0)


def test_a_progress_bar_counts_the_gmres_iterations_and_changes_nothing(capsys):
    """``progress=True`` draws each GMRES solve's iterations (on stderr) with its residual; the
    coefficients and the iteration counts are those of a silent solve."""
    cyl = mixed_layout(40, seed=3)
    args = (cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    quiet = scatter.solve(*args, method="iterative", progress=False)
    assert "GMRES" not in capsys.readouterr().err
    shown = scatter.solve(*args, method="iterative", progress=True)
    err = capsys.readouterr().err
    assert "GMRES solve (40 cylinders)" in err and "residual=" in err
    assert shown.iterations == quiet.iterations
    np.testing.assert_array_equal(shown.coefficients, quiet.coefficients)
