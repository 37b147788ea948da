"""E_focus over any axis-aligned rectangle of Omega: the default quadrant bit for bit as before, cut
cells by their area fraction, additivity, the T-matrix's region energy, and a rectangle outside Omega."""

import numba as nb
import numpy as np
import pytest
from fdtd_helpers import grid, simulation
from helpers import layout

import scatter
from control.scenarios import WORLD
from scatter.fdtd import FDTDSolution
from scatter.fdtd.driver import cylinder_boxes
from scatter.fdtd.kernels import flush_denormals, restore_denormals
from scatter.region import Rectangle

# a small domain (80 x 80 cells, dx = 0.15 m) whose wave has crossed Omega after STEPS steps
SMALL = dict(points_per_wavelength=10.0, half_width=6.0, position=(-4.0, 0.0))
H = SMALL["half_width"]
STEPS = 400


def _cylinders():
    """A rigid cylinder (order blending) across the y axis and a penetrable one across the x axis."""
    return scatter.Cylinders(
        [[0.4, 1.5], [3.0, -0.3]],
        [0.8, 1.0],
        ["rigid", "penetrable"],
        sound_speed=WORLD.cylinder_sound_speed,
        density=WORLD.cylinder_density,
    )


def _run(focus=None):
    """The small set-up over STEPS steps, 60 of them with the cylinders moving (band rebuilds), the last
    one static (so its energy is that of the fields the run leaves)."""
    sim = simulation(_cylinders(), **SMALL, focus=focus)
    e = [sim.run(STEPS - 61), sim.run(60, velocities=[[20.0, 10.0], [-10.0, 20.0]]), sim.run(1)]
    return sim, np.concatenate([x.focus for x in e])


# -- the formula of the code before the focus rectangle, for the bitwise check ------------------------
@nb.njit(fastmath=True)
def _quadrant_rows_before(p, pinc, npml, rows):
    """Focus row sums as the pressure kernel computed them before rectangles (its loop as it was,
    denormals flushed as there)."""
    csr = flush_denormals()
    n = p.shape[0]
    lo, hi = npml, n - npml
    half = lo + (hi - lo) // 2
    m = hi - lo
    for j in range(n):
        s_fo = np.float32(0.0)
        if half <= j < hi:
            pr, q = p[j, lo:hi], pinc[j - lo]
            c = half - lo
            for i in range(c, m):
                d = pr[i] - q[i]
                s_fo += d * d
        rows[j] = s_fo
    restore_denormals(csr)


@nb.njit
def _quadrant_energy_before(p, pinc, npml, n_omega, boxes, phi, dx):
    """E_focus of the step as the time loop computed it before rectangles: the row sums, less the
    quadrant's cut-cell correction (``materials.energy_correction`` as it was), times dA."""
    rows = np.zeros(p.shape[0])
    _quadrant_rows_before(p, pinc, npml, rows)
    fo = rows.sum()
    half = n_omega // 2
    dfo = 0.0
    for b in range(boxes.shape[0]):
        for j in range(max(boxes[b, 0], npml), min(boxes[b, 1], npml + n_omega)):
            for i in range(max(boxes[b, 2], npml), min(boxes[b, 3], npml + n_omega)):
                seen = False
                for e in range(b):
                    if boxes[e, 0] <= j < boxes[e, 1] and boxes[e, 2] <= i < boxes[e, 3]:
                        seen = True
                        break
                miss = 1.0 - phi[j, i]
                if seen or miss <= 0.0:
                    continue
                d = p[j, i] - pinc[j - npml, i - npml]
                if j - npml >= half and i - npml >= half:
                    dfo += miss * d * d
    return max(fo - dfo, 0.0) * (dx * dx)


def _energy_before(sim):
    g, a = sim.grid, sim._arrays
    boxes = cylinder_boxes(a.cx, a.cy, a.r, g.origin, g.dx)
    frame = np.ascontiguousarray(sim.incident.frame(sim.step_index))
    return _quadrant_energy_before(sim.p, frame, g.n_pml, g.n_omega, boxes, sim.phi, g.dx)


def _plain_cells(sim):
    """``phi (p - p_inc)^2`` of Omega's cells, float64 (n_omega, n_omega)."""
    o = sim.grid.omega
    return (sim.pressure() - sim.incident.frame(sim.step_index)).astype(np.float64) ** 2 * sim.phi[o, o]


def _reference(sim, rect):
    """``sum fy_j fx_i phi (p - p_inc)^2 dA`` in numpy, the fractions from the rectangle and the faces;
    returns it with ``fx`` and ``fy``."""
    g = sim.grid
    faces = -g.half_width + np.arange(g.n_omega + 1) * g.dx

    def fractions(lo, hi):
        return np.clip(np.minimum(hi, faces[1:]) - np.maximum(lo, faces[:-1]), 0.0, None) / g.dx

    fx, fy = fractions(rect.x_min, rect.x_max), fractions(rect.y_min, rect.y_max)
    return float(np.sum(fy[:, None] * fx[None, :] * _plain_cells(sim)) * g.dx**2), fx, fy


def test_default_focus_is_the_quadrant_bit_for_bit_as_before():
    """focus=None is the quadrant x > 0, y > 0, and its E_focus is, bit for bit, what the code before
    focus rectangles computed: its loop and correction re-run on the fields after every step (static
    cylinders: a moving run's fields after the step are no longer those its energies saw)."""
    sim = simulation(_cylinders(), **SMALL)
    assert sim.focus == Rectangle(0.0, H, 0.0, H)
    assert set(np.unique(sim._focus_args.fx)) == {0.0, 1.0} == set(np.unique(sim._focus_args.fy))
    now, then = np.array([(sim.run(1).focus[0], _energy_before(sim)) for _ in range(STEPS)]).T
    assert then[-1] > 0 and np.array_equal(now, then)
    # the quadrant given explicitly is the default, bit for bit, moving cylinders included
    _, default = _run()
    _, explicit = _run(Rectangle(0.0, H, 0.0, H))
    assert default[-1] > 0 and np.array_equal(default, explicit)


def test_cells_count_with_their_area_fraction():
    """A rectangle on cell faces is the plain cell sum (weights exactly 0 or 1); one cut mid-cell,
    across both cylinders, is ``sum fy fx phi (p - p_inc)^2 dA`` to float32 round-off."""
    g = grid(SMALL["points_per_wavelength"], H)
    on_faces = Rectangle(-H + 9 * g.dx, -H + 57 * g.dx, -H + 23 * g.dx, -H + 71 * g.dx)
    for lo, hi in ((on_faces.x_min, on_faces.x_max), (on_faces.y_min, on_faces.y_max)):
        assert set(np.unique(g.cell_fractions(lo, hi))) == {0.0, 1.0}
    sim, e = _run(on_faces)
    assert e[-1] > 0
    assert e[-1] == pytest.approx(np.sum(_plain_cells(sim)[23:71, 9:57]) * g.dx**2, rel=2e-6)

    cut = Rectangle(-1.23, 3.56, -2.71, 1.93)  # its top edge cuts the rigid cylinder, its right one the penetrable
    sim, e = _run(cut)
    ref, fx, fy = _reference(sim, cut)
    for w in (fx, fy):
        assert ((w > 1e-9) & (w < 1 - 1e-9)).sum() == 2  # two cut cells per axis
    assert g.cell_fractions(cut.x_min, cut.x_max) == pytest.approx(fx, abs=1e-12)
    assert g.cell_fractions(cut.y_min, cut.y_max) == pytest.approx(fy, abs=1e-12)
    assert fx.sum() * g.dx == pytest.approx(cut.x_max - cut.x_min, rel=1e-12)
    assert e[-1] > 0 and e[-1] == pytest.approx(ref, rel=2e-6)


def test_energies_of_rectangles_that_tile_a_third_add_up():
    """Split mid-cell across x (through the penetrable cylinder): the parts add up to the whole."""
    whole = Rectangle(-2.37, 4.81, -3.3, 2.9)
    left, right = Rectangle(-2.37, 3.13, -3.3, 2.9), Rectangle(3.13, 4.81, -3.3, 2.9)
    (_, a), (_, b), (_, c) = (_run(r) for r in (left, right, whole))
    assert c[-1] > 0
    np.testing.assert_allclose(a + b, c, rtol=1e-6, atol=1e-7 * c.max())


def test_focus_weights_of_the_steady_solution():
    """FDTDSolution.energy(rect) weights the cut cells as E_focus does; on cell faces it is the mask."""
    g = grid(SMALL["points_per_wavelength"], H)
    rng = np.random.default_rng(0)
    shape = (g.n_omega, g.n_omega)
    total, inc = rng.standard_normal((2,) + shape) + 1j * rng.standard_normal((2,) + shape)
    phi = rng.uniform(0.5, 1.0, shape)
    cyl = layout([[0.0, 0.0]], [1.0])
    fd = FDTDSolution(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium, g, total, inc, phi, [0.0], 0)
    cut = Rectangle(-1.23, 3.56, -2.71, 1.93)
    fx, fy = g.cell_fractions(cut.x_min, cut.x_max), g.cell_fractions(cut.y_min, cut.y_max)
    want = 0.5 * np.sum(fy[:, None] * fx[None, :] * phi * np.abs(total - inc) ** 2) * g.dx**2
    assert fd.energy(cut) == pytest.approx(want, rel=1e-12)
    quadrant = Rectangle(0.0, H, 0.0, H)
    assert fd.energy(quadrant) == pytest.approx(fd.energy(lambda p: (p[:, 0] > 0) & (p[:, 1] > 0)), rel=1e-12)


RECTANGLES = {
    "across a cylinder": Rectangle(0.37, 9.5, -4.1, 1.9),
    "upper band": Rectangle(-8.0, 8.0, 8.0, 15.0),
}


@pytest.mark.parametrize("name", list(RECTANGLES))
def test_time_mean_focus_energy_matches_the_tmatrix(name):
    """E_focus(t) over a rectangle that is not the quadrant, averaged over the steady window
    0.10-0.20 s, against (1/2) int |P_sc|^2 over the rectangle's fluid part from the T-matrix
    (scatter.region_energy): < 2 %, the limit of the E_sc cross-check (test_fdtd_crossval)."""
    rect = RECTANGLES[name]
    cyl = layout([[0.5, 1.2], [2.8, -1.9]], [1.0, 0.7])
    sim = simulation(cyl, focus=rect)
    g = grid()
    e = sim.run(g.steps(WORLD.steady_window[1]))
    window = (e.times >= WORLD.steady_window[0]) & (e.times <= WORLD.steady_window[1])
    tm = scatter.solve(cyl, WORLD.line_source(), WORLD.frequency, WORLD.medium)
    assert e.focus[window].mean() == pytest.approx(scatter.region_energy(tm, rect), rel=0.02)


def test_focus_outside_omega_is_refused():
    """Omega = [-15, 15]^2 m: a rectangle reaching beyond it is refused, naming the limit."""
    with pytest.raises(ValueError, match=r"reaches outside Omega = \[-15, 15\]\^2 m \(x_max = 16 m beyond \|15\| m\)"):
        simulation(None, with_incident=False, focus=Rectangle(0.0, 16.0, -15.0, 0.0))
    with pytest.raises(ValueError, match=r"y_min = -20 m, y_max = -16 m beyond \|15\| m.*clip the rectangle"):
        simulation(None, with_incident=False, focus=Rectangle(0.0, 5.0, -20.0, -16.0))
    with pytest.raises(TypeError, match="focus must be a scatter.region.Rectangle"):
        simulation(None, with_incident=False, focus=(0.0, 5.0, 0.0, 5.0))
    # Omega's own edges are fine (the brief's rectangles)
    for rect in (Rectangle(0, 15, -15, 0), Rectangle(8, 15, -4, 4), Rectangle(-8, 8, 8, 15)):
        assert simulation(None, with_incident=False, focus=rect).focus == rect
