"""Rectangular regions of the plane and a quadrature of the boundary of their fluid part.

The energies of docs/scenarios.md integrate over ``D = R minus the discs``, with ``R`` the domain Omega
or the focus quadrant Q. Green's identity turns those area integrals into integrals over ``dD``
(:mod:`scatter.energy`), which this module discretizes: the sides of ``R`` outside every disc and
the arcs of every circle inside ``R``, each piece split at the crossings of circles and sides and
integrated by composite Gauss-Legendre panels (full circles by the trapezoidal rule, spectrally
accurate for periodic integrands). Normals point out of ``D``: out of the rectangle on its sides,
towards the centre on a circle (the disc is a hole of ``D``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ._checks import finite_array
from .cylinders import Cylinders

__all__ = ["Rectangle", "BoundaryQuadrature", "fluid_boundary"]


@dataclass(frozen=True)
class Rectangle:
    """The axis-aligned rectangle ``[x_min, x_max] x [y_min, y_max]`` in metres."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def __post_init__(self):
        v = finite_array("rectangle bounds", [self.x_min, self.x_max, self.y_min, self.y_max], "(4 values in m)")
        if not (v[0] < v[1] and v[2] < v[3]):
            raise ValueError(
                f"a rectangle needs x_min < x_max and y_min < y_max; got x in [{v[0]}, {v[1]}], y in [{v[2]}, {v[3]}] m"
            )
        for name, val in zip(("x_min", "x_max", "y_min", "y_max"), v):
            object.__setattr__(self, name, float(val))

    @classmethod
    def square(cls, half_width: float) -> "Rectangle":
        """``[-h, h]^2``."""
        return cls(-half_width, half_width, -half_width, half_width)

    def contains(self, points) -> np.ndarray:
        """Mask (P,) of points (P, 2) in the closed rectangle."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        return (p[:, 0] >= self.x_min) & (p[:, 0] <= self.x_max) & (p[:, 1] >= self.y_min) & (p[:, 1] <= self.y_max)

    __call__ = contains  # a Rectangle is also a region mask for the area rule (scatter._area_rule)

    def sides(self):
        """The four sides as (start (2,), end (2,), outward normal (2,)), counter-clockwise."""
        a, b, c, d = self.x_min, self.x_max, self.y_min, self.y_max
        return [
            ((a, c), (b, c), (0.0, -1.0)),
            ((b, c), (b, d), (1.0, 0.0)),
            ((b, d), (a, d), (0.0, 1.0)),
            ((a, d), (a, c), (-1.0, 0.0)),
        ]


@dataclass(frozen=True)
class BoundaryQuadrature:
    """Nodes of ``dD``: ``points`` (Q, 2) m, outward ``normals`` (Q, 2), ``weights`` (Q,) m (arc length),
    ``owner`` (Q,) int: the cylinder whose circle a node lies on, -1 on the rectangle's sides."""

    points: np.ndarray
    normals: np.ndarray
    weights: np.ndarray
    owner: np.ndarray

    def __len__(self):
        return len(self.weights)


@functools.lru_cache(maxsize=64)
def _legendre(nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [-1, 1], computed once per order (read-only)."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    x.flags.writeable = w.flags.writeable = False
    return x, w


def _gauss_panels(lo: float, hi: float, panel: float, nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes and weights on [lo, hi], panels no longer than ``panel``."""
    n_panels = max(1, int(math.ceil((hi - lo) / panel)))
    x, w = _legendre(nodes)
    edges = np.linspace(lo, hi, n_panels + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    return (mid[:, None] + half[:, None] * x[None]).ravel(), (half[:, None] * w[None]).ravel()


def fluid_boundary(
    rect: Rectangle, cylinders: Cylinders, wavenumber: float, *, refine: float = 1.0, nodes: int = 16
) -> BoundaryQuadrature:
    """Quadrature of the boundary of ``D = rect minus the discs of cylinders``.

    Sides are split where circles cross them and the parts inside a disc dropped; each circle is
    split where it crosses the sides and the arcs outside ``rect`` dropped.

    Args:
        rect: the rectangle ``R``.
        cylinders: disjoint discs (any may cross or lie outside ``R``).
        wavenumber: ``k`` in rad/m; panels on the sides are ``lambda / (2 refine)`` long (16 Gauss
            nodes each: ~1e-13 relative accuracy on the energy).
        refine: scales every node count (convergence checks).
        nodes: Gauss-Legendre nodes per panel.
    """
    k = float(wavenumber)
    panel = (math.pi / k) / refine
    centers, radii = cylinders.centers, cylinders.radii
    pts, nrm, wts, own = [], [], [], []

    def inside_disc(p):
        return (np.linalg.norm(p[None] - centers, axis=1) < radii).any()

    for start, end, normal in rect.sides():
        p0, p1 = np.array(start), np.array(end)
        length = float(np.linalg.norm(p1 - p0))
        t = (p1 - p0) / length
        cuts = [0.0, length]
        for c, a in zip(centers, radii):
            f = p0 - c
            b, cc = float(t @ f), float(f @ f - a * a)
            disc = b * b - cc
            if disc > 0:
                cuts += [s for s in (-b - math.sqrt(disc), -b + math.sqrt(disc)) if 0 < s < length]
        cuts = np.unique(cuts)
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            if hi - lo < 1e-14 or inside_disc(p0 + 0.5 * (lo + hi) * t):
                continue
            s, w = _gauss_panels(lo, hi, panel, nodes)
            pts.append(p0 + s[:, None] * t)
            nrm.append(np.broadcast_to(normal, (len(s), 2)))
            wts.append(w)
            own.append(np.full(len(s), -1))

    for j, (c, a) in enumerate(zip(centers, radii)):
        cuts = []
        for x0 in (rect.x_min, rect.x_max):
            q = (x0 - c[0]) / a
            if abs(q) < 1:
                cuts += [math.acos(q), -math.acos(q)]
        for y0 in (rect.y_min, rect.y_max):
            q = (y0 - c[1]) / a
            if abs(q) < 1:
                cuts += [math.asin(q), math.pi - math.asin(q)]
        order_nodes = 4 * (int(cylinders.radii[j] * k) + 12)  # angular bandwidth grows with k a
        if not cuts:
            if not rect.contains(c + a * np.array([1.0, 0.0]))[0]:
                continue
            n = int(math.ceil(max(64, order_nodes, 2 * math.pi * a / panel * nodes / 4) * refine))
            th = 2 * math.pi * (np.arange(n) + 0.5) / n
            w = np.full(n, 2 * math.pi * a / n)
        else:
            cuts = np.sort(np.mod(cuts, 2 * math.pi))
            edges = np.concatenate([cuts, [cuts[0] + 2 * math.pi]])
            th_parts, w_parts = [], []
            arc_panel = min(panel / a, 2 * math.pi * nodes / (order_nodes * refine))
            for lo, hi in zip(edges[:-1], edges[1:]):
                mid = 0.5 * (lo + hi)
                if hi - lo < 1e-14 or not rect.contains(c + a * np.array([math.cos(mid), math.sin(mid)]))[0]:
                    continue
                s, w = _gauss_panels(lo, hi, arc_panel, nodes)
                th_parts.append(s)
                w_parts.append(a * w)
            if not th_parts:
                continue
            th, w = np.concatenate(th_parts), np.concatenate(w_parts)
        radial = np.stack([np.cos(th), np.sin(th)], axis=1)
        pts.append(c + a * radial)
        nrm.append(-radial)
        wts.append(w)
        own.append(np.full(len(th), j))

    if not pts:
        raise ValueError(f"the fluid part of {rect} is empty: the cylinders cover it")
    return BoundaryQuadrature(
        np.concatenate(pts), np.concatenate(nrm).astype(float), np.concatenate(wts), np.concatenate(own)
    )
