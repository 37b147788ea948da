"""Analytic gradients of scattered energy and cross-section by the adjoint method.

For an objective ``J(b, p)`` of the scattered coefficients ``b`` (and explicitly of the parameters
``p``: centres, radii), with ``(I - T S) b = T a``, differentiating the Foldy-Lax equations gives

    db = (I - T S)^-1 [ dT e + T (da + dS b) ],        e = a + S b.

With ``dJ = 2 Re[g^H db] + dJ_explicit`` and the adjoint ``lam`` solving ``(I - T S)^H lam = g``
(one more triangular solve with the stored LU, no refactorization):

    dJ/dp = 2 Re[ lam^H (dT/dp e + T (da/dp + dS/dp b)) ] + dJ_explicit/dp.

Per parameter kind (``mu_{jn} = conj(lam_{jn}) T_{jn}``):

- radius ``a_j``: ``2 Re sum_n conj(lam_{jn}) dT_{jn}/da_j e_{jn}`` (``dT/da`` from Bessel identities,
  :mod:`scatter.tmatrix`);
- centre ``c_j``, incident term: ``2 Re sum_n mu_{jn} grad_c a_{jn}``;
- centre ``c_j``, translation term: with ``C_{jl,q} = sum_n mu_{jn} b_{l,n+q}`` and
  ``G_{jl} = sum_q C_{jl,q} grad h_q(c_j - c_l)``: ``2 Re sum_{l != j} (G_{jl} - G_{lj})``;
  ``grad h_q = ((k/2)(h_{q-1} - h_{q+1}), (ik/2)(h_{q-1} + h_{q+1}))`` (:mod:`scatter.bessel`).

Reference for the adjoint formulation of multiple scattering: Amirkulova & Norris, *J. Acoust.
Soc. Am.* 140 (2016) and Amirkulova et al. (2020), cited by the paper.
"""

from __future__ import annotations

import numpy as np

from ._checks import finite_array, points_array
from .bessel import gradient_coefficients
from .farfield import far_field_factors
from .solution import Solution
from .solvers import solve
from .system import System

__all__ = ["tscs_and_gradient", "tscs_gradient", "gradient_from_projections"]


def _parameter_gradients(system: System, lam: np.ndarray, extra_mu=None) -> tuple[np.ndarray, np.ndarray]:
    """``2 Re[lam^H d(rhs)/dp]`` for all centres (M, 2) and radii (M,); ``extra_mu`` (M, width) adds
    ``2 Re[mu (da + dS b)]`` (an objective's own dependence on the exciting coefficients, ``conj(dJ /
    d conj(e))``)."""
    tm, k, nmax = system.tm, system.k, system.nmax
    d_radii = 2.0 * np.real(np.sum(lam.conj() * tm.dt_da * system.exciting, axis=1))

    if tm.blocks is None:
        mu = lam.conj() * tm.t  # (M, width)
    else:  # mu_{jm} = sum_n conj(lam_{jn}) T_{j,nm}: lam^H T for full (shape) T-matrices
        mu = np.einsum("jn,jnm->jm", lam.conj(), tm.blocks)
    if extra_mu is not None:
        mu = mu + extra_mu
    da = system.source.coefficient_gradients(system.cylinders.centers, k, nmax)  # (M, width, 2)
    d_centers = 2.0 * np.real(np.einsum("jn,jnd->jd", mu, da))

    if len(system.cylinders) > 1:  # the translation term, the solver's own (stored waves, or a product on the fly)
        d_centers += 2.0 * np.real(system.translation_gradient(mu))
    if tm.blocks is not None:  # shapes: the rotation angles in place of radii
        return d_centers, _angle_gradients(system, lam)
    return d_centers, d_radii


def _angle_gradients(system: System, lam: np.ndarray) -> np.ndarray:
    """``2 Re[lam_j^H dT_j/dalpha_j e_j]`` (M,) for shapes rotated by ``alpha_j``: ``T_nm(alpha) =
    e^{-i (n - m) alpha} T_nm(0)`` (:func:`scatter.boundary_integral.rotated`) gives ``dT_nm / dalpha
    = i (m - n) T_nm`` exactly."""
    nmax = system.nmax
    q = np.arange(-nmax, nmax + 1)
    dt = 1j * (q[None, :] - q[:, None]) * system.tm.blocks
    return 2.0 * np.real(np.einsum("jn,jnm,jm->j", lam.conj(), dt, system.exciting))


def _weights(points, weights) -> tuple[np.ndarray, np.ndarray]:
    pts = points_array(points)
    w = np.ones(len(pts)) if weights is None else finite_array("weights", weights, "of shape (P,)")
    if w.shape != (len(pts),):
        raise ValueError(f"weights must have shape ({len(pts)},) to match points; got {w.shape}")
    return pts, w


def gradient_from_projections(system: System, g_ext: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gradient ``(d_centers (M, 2), d_radii (M,))`` (for shapes ``d_angles`` (M,) in place of the radii)
    of a real objective ``J`` of the scattered field
    ``u``, given its projections ``g_{jn} = dJ/d conj(b_{jn})`` onto the outgoing waves of orders
    ``-(nmax+1)..nmax+1`` (M, 2 nmax + 3): e.g. ``sum_p w_p u(x_p) conj(h_n(x_p - c_j))`` for
    ``J = sum_p w_p |u(x_p)|^2``. One adjoint solve, plus the explicit dependence of ``h_n(x - c_j)``
    on ``c_j`` (``d/dc_j = -grad_x``, expanded by :func:`scatter.bessel.gradient_coefficients`)."""
    lam = system.adjoint(np.where(system.active, g_ext[:, 1:-1], 0.0))
    d_centers, d_radii = _parameter_gradients(system, lam)
    gx, gy = gradient_coefficients(system.scattered, system.k)
    d_centers[:, 0] -= 2.0 * np.real(np.sum(gx * g_ext.conj(), axis=1))
    d_centers[:, 1] -= 2.0 * np.real(np.sum(gy * g_ext.conj(), axis=1))
    return d_centers, d_radii


def tscs_gradient(solution: Solution):
    """``(sigma, d_dcenters (M, 2), d_dradii (M,))`` for a solved layout, reusing its factorization
    (for :class:`scatter.Shapes`, ``d_dangles`` (M,) in m/rad in place of the radii). See
    :func:`tscs_and_gradient`."""
    system: System = solution.system
    k = system.k
    # E[t, j, n] = phase[t, j] modal[t, n], never formed (O(Q M N) memory for thousands of cylinders)
    angles, phase, modal, _ = far_field_factors(system.cylinders.centers, k, system.nmax)
    fj = phase * (modal @ system.scattered.T)  # each cylinder's share of f(theta_t)
    f = fj.sum(axis=1)
    scale = 4.0 / (k * len(f))
    sigma = float(scale * np.sum(np.abs(f) ** 2))
    g = (phase.conj() * f[:, None]).T @ modal.conj()  # sum_t conj(E[t, j, n]) f_t
    lam = system.adjoint(np.where(system.active, scale * g, 0.0))
    d_centers, d_radii = _parameter_gradients(system, lam)
    # explicit: dE/dc_j = -i k xhat E
    xhat = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    d_centers += 2.0 * scale * np.real(np.einsum("t,tj,td->jd", f.conj(), -1j * k * fj, xhat))
    return sigma, d_centers, d_radii


def tscs_and_gradient(cylinders, source, frequency, medium, order=None, *, method: str = "auto", **options):
    """Total scattering cross-section ``sigma = (4/k) b^H R b`` (m) and its analytic gradient.

    The layout is solved by :func:`scatter.solve` with ``order``, ``method`` (default ``"auto"``:
    dense or GMRES by size) and its ``options`` (``order_tol``, GMRES's settings).

    Returns:
        ``(sigma, d_dcenters (M, 2), d_dradii (M,))`` in m and m/m; for :class:`scatter.Shapes` the
        third is ``d_dangles`` (M,), the derivative in each shape's rotation angle (m/rad).
    """
    return tscs_gradient(solve(cylinders, source, frequency, medium, order=order, method=method, **options))
