"""Broadband solves: one layout over an array of frequencies, in parallel worker processes.

The time-harmonic problem is solved independently at each frequency ``f`` (``k = 2 pi f / c0``);
what a sweep shares is the problem itself, checked once, and one truncation: each cylinder's order
is the largest that :func:`scatter.truncation.default_orders` asks for at any frequency of the
sweep (or the ``order`` given), so every frequency is solved to at least the asked accuracy with
one set of unknowns and the spectra are smooth in ``f`` (no jumps where an automatic order would
change between neighbouring frequencies).

With ``n_jobs > 1`` frequencies are spread over joblib worker processes, each with one BLAS and one
Numba thread (two thread pools on one core slow each other); with ``n_jobs = 1`` they are solved in
this process with its own threads. A ``measure`` runs where the solve ran, on the
:class:`scatter.Solution`, so only its (small) result travels back, not the factorization.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import finite_array
from .cylinders import Cylinders
from .medium import Medium
from .solvers import SOLVERS, resolve_orders, solve
from .system import check_problem
from .truncation import DEFAULT_TOL, check_tol

__all__ = ["Spectrum", "check_frequencies", "fourier_synthesis", "sweep_orders", "sweep", "tscs_spectrum"]


def check_frequencies(frequencies) -> np.ndarray:
    """Frequencies as a finite, positive (F,) float array in Hz (a scalar counts as one)."""
    f = finite_array("frequencies", frequencies, "(Hz)")
    f = np.atleast_1d(f)
    if f.ndim != 1 or f.size == 0:
        raise ValueError(f"frequencies must be a non-empty 1D array in Hz; got shape {f.shape}")
    bad = np.flatnonzero(f <= 0)
    if bad.size:
        raise ValueError(
            f"frequencies must be positive (Hz); got {f[bad].tolist()} at indices {bad.tolist()}: a time-harmonic "
            "wave has a positive frequency (a static field, f = 0, is not a scattering problem)"
        )
    return f


def sweep_orders(cylinders: Cylinders, source, frequencies, medium: Medium, order=None, order_tol=DEFAULT_TOL):
    """The one truncation (M,) of a sweep: ``order`` as given, or per cylinder the largest automatic
    order over the frequencies (the rule needs more orders as ``k a`` grows, so in practice the top
    frequency's); for :class:`scatter.Shapes` the a-priori orders of :func:`scatter.solve` (each
    shape's own T-matrix profile, :func:`scatter.solvers.resolve_orders`) without its a-posteriori
    check, which costs a few solves (a sweep or a design evaluates many layouts: pass ``order=`` the
    checked orders of ``scatter.solve(layout).orders`` where close shapes need them)."""
    f = check_frequencies(frequencies)
    if order is not None:
        return resolve_orders(cylinders, source, medium.wavenumber(f[0]), order, medium=medium)
    tol = check_tol(order_tol)
    return np.max(
        [resolve_orders(cylinders, source, medium.wavenumber(v), None, tol, medium=medium, checked=False) for v in f],
        axis=0,
    )


def _solve_and_measure(cylinders, source, frequency, medium, orders, method, options, measure):
    sol = solve(cylinders, source, frequency, medium, order=orders, method=method, **options)
    return measure(sol)


def _in_worker(*args):
    """One frequency in a worker process: one BLAS thread (its Numba threads are set at its start)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return _solve_and_measure(*args)


def sweep(
    cylinders: Cylinders,
    source,
    frequencies,
    medium: Medium,
    measure=None,
    order=None,
    *,
    method: str = "auto",
    n_jobs: int = 1,
    order_tol: float = DEFAULT_TOL,
    progress: bool = False,
    **options,
) -> list:
    """``measure(solve(cylinders, source, f, medium))`` for each frequency ``f`` (Hz), in order.

    Args:
        cylinders, source, medium: the problem, as :func:`scatter.solve`.
        frequencies: (F,) positive Hz.
        measure: a function of a :class:`scatter.Solution` run where the solve ran (with
            ``n_jobs > 1`` it must pickle: a module-level function or a ``functools.partial`` of one);
            ``None`` returns the solutions themselves (each holds its factorization: memory grows with F).
        order: as :func:`scatter.solve`; ``None`` takes :func:`sweep_orders` (the same for all frequencies).
        method: a key of :data:`scatter.SOLVERS` (a frequency-domain method).
        n_jobs: worker processes (joblib); 1 solves in this process.
        progress: a progress bar over the frequencies.
        **options: passed to the solver (``rtol``, ``box``, ... for ``"iterative"``).

    Returns:
        list of F results.
    """
    if not isinstance(method, str) or method not in SOLVERS:
        raise ValueError(
            f"a sweep takes a frequency-domain method; got {method!r}; valid methods are {sorted(SOLVERS)}"
        )
    if int(n_jobs) != n_jobs or n_jobs < 1:
        raise ValueError(f"n_jobs must be a positive number of worker processes; got {n_jobs!r}")
    f = check_frequencies(frequencies)
    check_problem(cylinders, source, medium)
    orders = sweep_orders(cylinders, source, f, medium, order, order_tol)
    measure = _identity if measure is None else measure
    if not callable(measure):
        raise ValueError(f"measure must be a function of a scatter.Solution; got {type(measure).__name__}")
    items = [float(v) for v in f]
    if progress:
        from tqdm.auto import tqdm

        items = tqdm(items, desc="frequencies", unit="f")
    if n_jobs == 1:
        return [_solve_and_measure(cylinders, source, v, medium, orders, method, options, measure) for v in items]
    from joblib import Parallel, delayed

    from common.threads import numba_threads_for_workers

    with numba_threads_for_workers(1):  # workers start with one Numba thread: pools would contend
        return Parallel(n_jobs=int(n_jobs))(
            delayed(_in_worker)(cylinders, source, v, medium, orders, method, options, measure) for v in items
        )


def _identity(solution):
    return solution


def _tscs_only(solution) -> tuple:
    return (solution.tscs(), None, None)


def _tscs_with_gradient(solution) -> tuple:
    from .gradients import tscs_gradient

    return tscs_gradient(solution)


@dataclass(frozen=True)
class Spectrum:
    """The total scattering cross-section of one layout over frequency.

    Attributes:
        frequencies: (F,) Hz.
        tscs: (F,) m, ``sigma(f) = (4/k) b^H R b`` (:meth:`scatter.Solution.tscs`).
        d_centers: (F, M, 2) ``d sigma / d c_j`` (m/m), or None.
        d_radii: (F, M) ``d sigma / d a_j`` (for :class:`scatter.Shapes`, ``d sigma / d alpha_j``, the rotation angles), or None.
        orders: (M,) the truncation used at every frequency.
    """

    frequencies: np.ndarray
    tscs: np.ndarray
    d_centers: np.ndarray | None
    d_radii: np.ndarray | None
    orders: np.ndarray

    def band_mean(self, weights=None):
        """``sum_f w_f sigma(f)`` with weights summing to 1 (uniform by default), and its gradient
        ``(d_centers (M, 2), d_radii (M,))`` when the spectrum holds one (else None, None)."""
        w = np.full(len(self.frequencies), 1.0 / len(self.frequencies)) if weights is None else np.asarray(weights)
        if w.shape != self.frequencies.shape:
            raise ValueError(f"weights must have shape {self.frequencies.shape}, one per frequency; got {w.shape}")
        value = float(w @ self.tscs)
        if self.d_centers is None:
            return value, None, None
        return value, np.tensordot(w, self.d_centers, axes=1), w @ self.d_radii


def tscs_spectrum(
    cylinders: Cylinders,
    source,
    frequencies,
    medium: Medium,
    order=None,
    *,
    gradient: bool = False,
    method: str = "auto",
    n_jobs: int = 1,
    order_tol: float = DEFAULT_TOL,
    progress: bool = False,
    **options,
) -> Spectrum:
    """TSCS (and, with ``gradient``, its adjoint gradient) at each frequency: :func:`sweep` of
    :func:`scatter.tscs_gradient`. Arguments as :func:`sweep`."""
    f = check_frequencies(frequencies)
    orders = sweep_orders(cylinders, source, f, medium, order, order_tol)
    measure = _tscs_with_gradient if gradient else _tscs_only
    rows = sweep(
        cylinders, source, f, medium, measure, orders, method=method, n_jobs=n_jobs, progress=progress, **options
    )
    sigma = np.array([r[0] for r in rows])
    if not gradient:
        return Spectrum(f, sigma, None, None, orders)
    return Spectrum(f, sigma, np.array([r[1] for r in rows]), np.array([r[2] for r in rows]), orders)


def fourier_synthesis(frequencies, responses, source_spectrum, times) -> np.ndarray:
    """Time signal of a real broadband source from frequency-domain responses.

    For a source ``q(t)`` with spectrum ``q^(W) = int q(t) e^{i W t} dt`` and ``P_W(x)`` the response
    to ``e^{-i W t}`` forcing (the ``exp(-i w t)`` convention of :mod:`scatter`), linearity and
    ``P_{-W} = conj(P_W)`` give

        p(x, t) = (1 / pi) Re int_0^inf q^(W) P_W(x) e^{-i W t} dW,

    here by the trapezoid rule over the sampled frequencies. With a uniform step ``df`` the sum
    aliases the signal with its copies shifted by multiples of ``1 / df`` (exactly periodic when the
    frequencies are multiples of ``df``): sample finely enough that the response has died out
    within ``1 / df``, and over the band where ``q^`` is not negligible (e.g.
    :meth:`scatter.fdtd.GaussianPulse.band`).

    Args:
        frequencies: (F,) increasing, Hz.
        responses: (F, P) complex responses at P points (or (F,) for one).
        source_spectrum: (F,) complex ``q^(2 pi f)``, s.
        times: (T,) s.

    Returns:
        (T, P) real (or (T,) for one point).
    """
    f = check_frequencies(frequencies)
    if f.size < 2 or (np.diff(f) <= 0).any():
        raise ValueError("fourier_synthesis needs at least 2 increasing frequencies to integrate over")
    resp = np.asarray(responses, dtype=complex)
    single = resp.ndim == 1
    resp = resp[:, None] if single else resp
    if resp.ndim != 2:
        raise ValueError(f"responses must be (F,) or (F, P): one row per frequency; got shape {resp.shape}")
    q = np.asarray(source_spectrum, dtype=complex)
    if resp.shape[0] != f.size or q.shape != f.shape:
        raise ValueError(
            f"responses ({resp.shape}) and source_spectrum ({q.shape}) must have one row per frequency ({f.size})"
        )
    t = finite_array("times", times, "(s)").ravel()
    w = 2 * np.pi * f
    dw = np.diff(w)
    weights = np.zeros_like(w)  # trapezoid rule
    weights[:-1] += 0.5 * dw
    weights[1:] += 0.5 * dw
    kernel = np.exp(-1j * np.outer(t, w)) * (weights * q)[None, :]  # (T, F)
    out = np.real(kernel @ resp) / np.pi
    return out[:, 0] if single else out
