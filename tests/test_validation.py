"""Bad input is refused with a ValueError that says, in physics words, what is wrong."""

import numpy as np
import pytest
from helpers import layout

import scatter
from control.scenarios import WORLD
from scatter import _area_rule


def test_overlapping_and_touching_cylinders_are_named():
    with pytest.raises(ValueError, match=r"overlap or touch: 0 and 1"):
        layout([[0, 0], [1.5, 0]], [1.0, 1.0])
    with pytest.raises(ValueError, match=r"1 and 2"):
        layout([[0, 0], [5, 0], [7, 0]], [1.0, 1.0, 1.0])  # exactly touching


def test_the_overlap_check_names_the_pairs_a_pass_over_all_pairs_finds():
    """The k-d tree's candidate pairs (within twice the largest radius) hold every overlapping pair:
    random dense layouts with mixed radii name the same first pairs, and the same count, as the
    brute-force pass over all pairs; a layout without overlaps passes."""
    rng = np.random.default_rng(0)
    for trial in range(20):
        m = 60
        centers = rng.uniform(0, 12, (m, 2))
        radii = rng.uniform(0.05, 0.8, m)
        i, j = np.triu_indices(m, 1)
        bad = np.flatnonzero(np.hypot(*(centers[i] - centers[j]).T) <= radii[i] + radii[j])
        if bad.size == 0:
            scatter.Cylinders(centers, radii, "rigid")
            continue
        first = ", ".join(f"{i[b]} and {j[b]} " for b in bad[:5])
        with pytest.raises(ValueError) as err:
            scatter.Cylinders(centers, radii, "rigid")
        message = str(err.value)
        named = [f"{i[b]} and {j[b]} " for b in bad[:5]]
        assert all(n in message for n in named), (first, message)
        if bad.size > 5:
            assert f"and {bad.size - 5} more pairs" in message


@pytest.mark.parametrize("radii", [[1.0, 0.0], [1.0, -0.5]])
def test_non_positive_radii(radii):
    with pytest.raises(ValueError, match=r"radii must be positive; cylinders \[1\]"):
        layout([[0, 0], [5, 0]], radii)


def test_non_finite_values():
    with pytest.raises(ValueError, match="centers must be finite"):
        layout([[0, np.nan], [5, 0]], [1.0, 1.0])
    with pytest.raises(ValueError, match="frequency must be finite"):
        scatter.solve(layout([[0, 0]], [1.0]), scatter.PlaneWave(), np.inf, WORLD.medium)
    with pytest.raises(ValueError, match="amplitude must be finite"):
        scatter.LineSource([0, 0], amplitude=np.nan)
    with pytest.raises(ValueError, match="position must be finite"):
        scatter.LineSource([np.inf, 0])


def test_non_positive_speeds_and_densities():
    with pytest.raises(ValueError, match="sound_speed must be positive"):
        scatter.Medium(0.0, 1000.0)
    with pytest.raises(ValueError, match="density must be positive"):
        scatter.Medium(1500.0, -1.0)
    with pytest.raises(ValueError, match=r"interior sound_speed .* cylinders \[0\]"):
        scatter.Cylinders([[0, 0]], [1.0], "penetrable", sound_speed=-3.0, density=1000.0)


def test_unknown_kind_lists_the_valid_ones():
    with pytest.raises(
        ValueError, match=r"unknown cylinder kind \['elastic'\]; valid kinds are \['penetrable', 'rigid', 'soft'\]"
    ):
        scatter.Cylinders([[0, 0]], [1.0], "elastic")


def test_penetrable_needs_its_material():
    with pytest.raises(ValueError, match="need their interior sound_speed"):
        scatter.Cylinders([[0, 0]], [1.0], "penetrable")


def test_line_source_inside_a_cylinder():
    cyl = layout([[0, 0], [4, 0]], [1.0, 1.0])
    with pytest.raises(ValueError, match="lies inside or on cylinder 1"):
        scatter.solve(cyl, scatter.LineSource([4.2, 0.1]), 1000.0, WORLD.medium)


def test_scattered_field_inside_a_cylinder_is_refused():
    cyl = layout([[0, 0], [4, 0]], [1.0, 1.0])
    sol = scatter.solve(cyl, scatter.PlaneWave(), 1000.0, WORLD.medium)
    with pytest.raises(ValueError, match="inside cylinder 1"):
        sol.scattered(np.array([[10.0, 0.0], [4.5, 0.0]]))
    sol.scattered(np.array([[5.0, 0.0]]))  # on the surface is fine
    with pytest.raises(ValueError, match="inside cylinder 0"):
        _area_rule.energy_and_gradient(cyl, scatter.PlaneWave(), 1000.0, WORLD.medium, np.array([[0.1, 0.1]]))


@pytest.mark.parametrize("f", [0.0, -10.0])
def test_frequency_must_be_positive(f):
    with pytest.raises(ValueError, match="frequency must be positive"):
        scatter.solve(layout([[0, 0]], [1.0]), scatter.PlaneWave(), f, WORLD.medium)


def test_other_bad_arguments():
    cyl = layout([[0, 0], [4, 0]], [1.0, 1.0])
    with pytest.raises(
        ValueError, match=r"unknown method 'bem'; valid methods are \['auto', 'fdtd', 'iterative', 'tmatrix'"
    ):
        scatter.solve(cyl, scatter.PlaneWave(), 1000.0, WORLD.medium, method="bem")
    with pytest.raises(ValueError, match=r"unknown method \['tmatrix'\]; valid methods are"):
        scatter.solve(cyl, scatter.PlaneWave(), 1000.0, WORLD.medium, method=["tmatrix"])
    with pytest.raises(
        ValueError, match=r"frequency-domain method; got 'bem'; valid methods are \['auto', 'iterative'"
    ):
        scatter.sweep(cyl, scatter.PlaneWave(), [1000.0], WORLD.medium, method="bem")
    with pytest.raises(ValueError, match="order must be None, a non-negative integer or 2"):
        scatter.solve(cyl, scatter.PlaneWave(), 1000.0, WORLD.medium, order=[3, 4, 5])
    with pytest.raises(ValueError, match="order must be"):
        scatter.solve(cyl, scatter.PlaneWave(), 1000.0, WORLD.medium, order=2.5)
    with pytest.raises(ValueError, match="weights must have shape"):
        _area_rule.energy_and_gradient(cyl, scatter.PlaneWave(), 1000.0, WORLD.medium, np.array([[9.0, 0]]), [1.0, 2.0])
    with pytest.raises(ValueError, match=r"points must have shape \(P, 2\)"):
        scatter.solve(cyl, scatter.PlaneWave(), 1000.0, WORLD.medium).total(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="source must provide the scatter.Source protocol"):
        scatter.solve(cyl, (0.0, 1.0), 1000.0, WORLD.medium)


def test_every_solver_builds_a_system_of_the_declared_interface():
    """Each builder of ``scatter.SOLVERS`` returns a ``scatter.system.System`` (what ``Solution``, the
    gradients and the energies read), and the same coefficients; the time-domain method is no entry."""
    from scatter.system import System

    cyl = layout([[0, 0], [4, 0]], [1.0, 0.5])
    solutions = {
        name: scatter.solve(cyl, scatter.PlaneWave(), 300.0, WORLD.medium, order=4, method=name)
        for name in scatter.SOLVERS
    }
    assert set(solutions) == {"tmatrix", "iterative", "auto"} and "fdtd" not in scatter.SOLVERS
    for name, sol in solutions.items():
        assert isinstance(sol.system, System) and sol.method == sol.system.method
        np.testing.assert_allclose(sol.coefficients, solutions["tmatrix"].coefficients, rtol=0, atol=1e-9)
    with pytest.raises(TypeError, match="abstract"):
        System(problem=solutions["tmatrix"].system.problem)


def test_field_at_the_line_source_is_nan_not_an_error():
    src = scatter.LineSource([1.0, 2.0])
    p = src.field(np.array([[1.0, 2.0], [2.0, 2.0]]), 4.0)
    assert np.isnan(p[0]) and np.isfinite(p[1])
    assert np.isnan(src.gradient(np.array([[1.0, 2.0]]), 4.0)).all()


class _TwoLineSources:
    """A superposition of two line sources, written against the scatter.Source protocol only."""

    def __init__(self, a, b):
        self.a, self.b = a, b

    def singular_points(self):
        return np.vstack([self.a.singular_points(), self.b.singular_points()])

    def check_outside(self, cylinders):
        self.a.check_outside(cylinders)
        self.b.check_outside(cylinders)

    def field(self, points, k):
        return self.a.field(points, k) + self.b.field(points, k)

    def gradient(self, points, k):
        return self.a.gradient(points, k) + self.b.gradient(points, k)

    def coefficients(self, centers, k, nmax):
        return self.a.coefficients(centers, k, nmax) + self.b.coefficients(centers, k, nmax)

    def coefficient_gradients(self, centers, k, nmax):
        return self.a.coefficient_gradients(centers, k, nmax) + self.b.coefficient_gradients(centers, k, nmax)


def test_any_source_of_the_protocol_is_solved_and_superposes():
    """The scattering problem is linear: the field scattered from two line sources at once (a source
    written against the protocol alone) is the sum of the two fields, at the same truncation; an
    object without the protocol's methods is refused with the methods named."""
    import scatter

    cyl = WORLD.cylinders([[0.0, 0.0], [2.5, 0.5]], [0.6, 0.4])
    a, b = scatter.LineSource([-4.0, 0.3]), scatter.LineSource([1.0, 3.0], amplitude=0.5j)
    both = _TwoLineSources(a, b)
    assert isinstance(both, scatter.Source)
    order = 12
    s_ab = scatter.solve(cyl, both, 1000.0, scatter.Medium(1531.0, 1000.0), order=order)
    s_a = scatter.solve(cyl, a, 1000.0, scatter.Medium(1531.0, 1000.0), order=order)
    s_b = scatter.solve(cyl, b, 1000.0, scatter.Medium(1531.0, 1000.0), order=order)
    assert np.allclose(s_ab.coefficients, s_a.coefficients + s_b.coefficients, rtol=1e-10, atol=1e-14)
    with pytest.raises(ValueError, match="scatter.Source protocol .*singular_points"):
        scatter.solve(cyl, object(), 1000.0, scatter.Medium(1531.0, 1000.0))
