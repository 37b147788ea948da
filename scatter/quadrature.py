"""Quadrature of the fluid part of the square domain Omega: the energy integrals of docs/scenarios.md.

``integral_{Omega minus discs} f dA`` for a field ``f`` smooth in the fluid (``|P_sc|^2``): each
cylinder gets a collar ``a_j < rho < a_j + collar`` with a polar rule (Gauss-Legendre in the radius,
trapezoidal in the angle: spectrally accurate for smooth f); the rest of Omega takes the midpoint
rule on a square grid whose cells are weighted by their exact area outside the collars
(:func:`scatter.fdtd.geometry.rect_fraction`), second order because ``f`` is smooth across the
collar's outer circle (a cell whose centre the collar covers is sampled on the collar's outer
circle). The weights depend continuously on the layout.
"""

from __future__ import annotations

import numpy as np

from .cylinders import Cylinders

__all__ = ["fluid_quadrature", "fluid_energy"]


def fluid_quadrature(
    cylinders: Cylinders,
    half_width: float,
    spacing: float,
    *,
    collar: float = 0.3,
    n_radial: int = 16,
    n_angular: int = 256,
    region=None,
):
    """Points (P, 2) m and weights (P,) m^2 for integrals over the fluid part of ``[-h, h]^2``.

    Args:
        cylinders: the layout, inside Omega.
        half_width: ``h`` in m.
        spacing: grid spacing in m (lambda / 30 gives ~1e-5 relative accuracy on ``|P_sc|^2``).
        collar: largest collar thickness in m; each collar is thinned to 0.45 of its cylinder's
            gap to the nearest neighbour and to Omega's edge, so collars never overlap.
        n_radial, n_angular: polar rule sizes per collar.
        region: optional mask function of points (P, 2) -> bool, e.g. the focus quadrant.
    """
    from .fdtd.geometry import rect_fraction

    c, a = cylinders.centers, cylinders.radii
    edge = half_width - np.max(np.abs(c) + a[:, None], axis=1)
    if np.any(edge <= 0):
        raise ValueError(
            f"cylinders {np.flatnonzero(edge <= 0).tolist()} reach outside Omega = [-{half_width}, {half_width}]^2 m"
        )
    gaps = np.linalg.norm(c[:, None] - c[None], axis=-1) - a[:, None] - a[None, :] + np.eye(len(a)) * 1e9
    thick = np.minimum(collar, 0.45 * np.minimum(gaps.min(axis=1), edge))
    outer = a + thick
    n = int(np.ceil(2 * half_width / spacing))
    h = 2 * half_width / n
    x = -half_width + (np.arange(n) + 0.5) * h
    pts = np.stack(np.meshgrid(x, x), -1).reshape(-1, 2)
    covered = np.zeros(len(pts))  # the collar discs are disjoint: their fractions add
    for cj, rj in zip(c, outer):
        for i in np.flatnonzero(np.max(np.abs(pts - cj), axis=1) < rj + h):
            covered[i] += rect_fraction(
                pts[i, 0] - h / 2, pts[i, 0] + h / 2, pts[i, 1] - h / 2, pts[i, 1] + h / 2, cj[0], cj[1], rj
            )
    weight = h * h * np.clip(1.0 - covered, 0.0, 1.0)
    keep = weight > 1e-15 * h * h
    pts, weight = pts[keep], weight[keep]
    for cj, rj in zip(c, outer):
        # a cell cut by a thin collar may have its centre inside the collar (even the cylinder):
        # sample its uncovered part on the collar's outer circle instead
        rel = pts - cj
        dist = np.linalg.norm(rel, axis=1)
        inner = dist < rj
        pts[inner] = cj + rel[inner] * (rj / np.maximum(dist[inner], 1e-300))[:, None]
    points, weights = [pts], [weight]
    xg, wg = np.polynomial.legendre.leggauss(n_radial)
    th = 2 * np.pi * np.arange(n_angular) / n_angular
    ring = np.stack([np.cos(th), np.sin(th)], -1)
    for cj, aj, tj in zip(c, a, thick):
        rho = aj + tj * (xg + 1) / 2
        points.append((cj + rho[None, :, None] * ring[:, None, :]).reshape(-1, 2))
        weights.append(np.tile((tj / 2) * wg * rho * (2 * np.pi / n_angular), n_angular))
    points, weights = np.concatenate(points), np.concatenate(weights)
    if region is not None:
        weights = weights * np.asarray(region(points), dtype=float)
    return points, weights


def fluid_energy(solution, half_width: float, spacing: float, region=None, **options) -> float:
    """``(1/2) integral |P_sc|^2 dA`` over the fluid part of ``[-h, h]^2`` (or of ``region`` in it)
    from any solution with ``.cylinders`` and ``.scattered(points)``, in Pa^2 m^2."""
    points, weights = fluid_quadrature(solution.cylinders, half_width, spacing, region=region, **options)
    return float(0.5 * np.sum(weights * np.abs(solution.scattered(points)) ** 2))
