"""Cylindrical waves: recurrence against AMOS, Graf's addition theorem, gradient identities."""

import numpy as np
import pytest
from scipy import special

from scatter.bessel import bessel_j_orders, gradient_coefficients, hankel_orders, outgoing_waves, regular_waves

K = 4.104


def test_hankel_recurrence_matches_amos():
    z = np.array([0.3, 1.2, 4.1, 20.0, 123.0])
    n = np.arange(31)
    ref = special.hankel1(n[None, :], z[:, None])
    got = hankel_orders(z, 30)
    # relative to |H_n|: the recurrence carries Y_n's relative accuracy
    assert np.max(np.abs(got - ref) / np.abs(ref)) < 1e-12


@pytest.mark.parametrize("nmax", [0, 1, 5, 31, 90])
def test_backward_recurrence_matches_amos(nmax):
    """J_n by downward recurrence from the top two orders agrees with AMOS order by order: within
    1e-12 of the largest |J_n(z)| (measured: 2.8e-13 at z = 400, jv's own size), and to 1e-12 relative above the
    turning point where J_n decays (measured 1.9e-13); z = 0 and underflowing tops are AMOS's own."""
    z = np.concatenate([[0.0, 1e-9], np.geomspace(1e-6, 400.0, 997)])
    ref = special.jv(np.arange(nmax + 1)[None, :], z[:, None])
    got = bessel_j_orders(z, nmax)
    assert got.shape == (z.size, nmax + 1)
    scale = np.abs(ref).max(axis=1, keepdims=True)
    assert np.max(np.abs(got - ref) / scale) < 1e-12
    n = np.arange(nmax + 1)[None, :]
    decaying = (n > z[:, None] + 5) & (np.abs(ref) > 1e-270)
    if decaying.any():
        assert np.max(np.abs(got - ref)[decaying] / np.abs(ref)[decaying]) < 1e-12
    assert np.array_equal(got[0], ref[0])


def test_the_backward_recurrence_refuses_bad_orders_and_arguments():
    for nmax in (-1, 2.5):
        with pytest.raises(ValueError, match="non-negative integer"):
            bessel_j_orders(np.array([1.0]), nmax)
    for z in ([-0.1], [np.nan], [np.inf]):
        with pytest.raises(ValueError, match="finite and non-negative"):
            bessel_j_orders(np.array(z), 4)


@pytest.mark.parametrize("X,Y", [((3.0, 1.2), (0.4, -0.7)), ((-2.0, 0.5), (0.9, 1.1)), ((0.0, 2.2), (-1.5, 0.3))])
def test_graf_addition_theorem_against_direct_evaluation(X, Y):
    """h_m(X + Y) = sum_n h_{m-n}(X) j_n(Y) for |Y| < |X| (DLMF 10.23.7)."""
    X, Y = np.array(X), np.array(Y)
    n_terms, mmax = 160, 6  # |Y|/|X| up to 0.7: the tail falls like 0.7^n
    direct = outgoing_waves(X + Y, K, mmax)
    hX = outgoing_waves(X, K, n_terms + mmax)
    jY = regular_waves(Y, K, n_terms)
    n = np.arange(-n_terms, n_terms + 1)
    for m in range(-mmax, mmax + 1):
        terms = hX[m - n + n_terms + mmax] * jY[n + n_terms]
        # the series cancels: its round-off is a few ulps of its largest terms
        assert abs(terms.sum() - direct[m + mmax]) < 1e-14 * np.abs(terms).sum()


def test_jacobi_anger_regular_translation():
    """j_m(X + Y) = sum_n j_{m-n}(X) j_n(Y) for all X, Y (regular waves translate without limit)."""
    X, Y = np.array([2.0, -3.0]), np.array([4.0, 1.0])
    n_terms, mmax = 80, 4
    direct = regular_waves(X + Y, K, mmax)
    jX = regular_waves(X, K, n_terms + mmax)
    jY = regular_waves(Y, K, n_terms)
    n = np.arange(-n_terms, n_terms + 1)
    for m in range(-mmax, mmax + 1):
        series = np.sum(jX[m - n + n_terms + mmax] * jY[n + n_terms])
        assert abs(series - direct[m + mmax]) < 1e-12


@pytest.mark.parametrize("waves", [outgoing_waves, regular_waves])
def test_gradient_coefficients_against_finite_differences(waves):
    rng = np.random.default_rng(1)
    c = rng.normal(size=9) + 1j * rng.normal(size=9)
    x = np.array([1.3, -0.8])
    gx, gy = gradient_coefficients(c, K)

    def u(p, coeffs, n):
        return np.sum(waves(p, K, n) * coeffs)

    h = 1e-6
    fd = [(u(x + e, c, 4) - u(x - e, c, 4)) / (2 * h) for e in (np.array([h, 0]), np.array([0, h]))]
    assert abs(u(x, gx, 5) - fd[0]) < 1e-7 * abs(fd[0])
    assert abs(u(x, gy, 5) - fd[1]) < 1e-7 * abs(fd[1])
