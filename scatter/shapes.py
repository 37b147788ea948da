"""Shaped scatterers: smooth curves (:mod:`scatter.curves`) placed, rotated, with a kind and a material.

A :class:`Shapes` is to arbitrary cross-sections what :class:`scatter.Cylinders` is to circles; a
:class:`scatter.curves.CircleCurve` among them is solved with the circle's closed-form T-matrix, any
other curve with the boundary integral of :mod:`scatter.boundary_integral`. Shapes must not overlap
or touch (checked on their true boundaries, by shapely). The T-matrix method re-expands each
scatterer's outgoing field about its neighbours by Graf's theorem, valid only where the
*circumscribed* circles (radius :attr:`Shapes.radii`, the curve's reach about the shape's reference
point) are apart: :func:`scatter.solve` refuses layouts whose circumscribed circles overlap (the
FDTD takes them); within a circumscribed circle the fields come from the shape's layer potentials
(:mod:`scatter.layer_potential`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence, Union

import numpy as np

from ._checks import centers_array, frozen
from .curves import CircleCurve, Curve, curve_polygon
from .cylinders import Cylinders, _per_cylinder, _ScattererSet, kinds_and_materials

__all__ = ["Shapes"]


@dataclass(frozen=True, eq=False)
class Shapes(_ScattererSet):
    """M non-overlapping shaped scatterers.

    Args:
        curves: one :class:`scatter.curves.Curve` for all, or M of them (each in its own frame).
        centers: (M, 2) positions of each curve's origin, in m.
        angles: (M,) counterclockwise rotations in rad (scalar: one for all; default 0).
        kind: one of :data:`scatter.KINDS`, or M of them.
        sound_speed, density: interior material of penetrable shapes (m/s, kg/m^3; scalar or (M,)).

    Raises:
        ValueError: for mismatched lengths, a curve that is not a :class:`scatter.curves.Curve`, an
            unknown kind, a penetrable shape without its material, or shapes that overlap or touch
            (named, with the pair).
    """

    curves: Union[Curve, Sequence[Curve]]
    centers: np.ndarray
    angles: Union[float, np.ndarray] = 0.0
    kind: Union[str, Sequence[str]] = "penetrable"
    sound_speed: Union[float, np.ndarray, None] = None
    density: Union[float, np.ndarray, None] = None

    def __post_init__(self) -> None:
        centers = centers_array(self.centers)
        m = centers.shape[0]
        curves = (self.curves,) * m if isinstance(self.curves, Curve) else tuple(self.curves)
        if len(curves) != m:
            raise ValueError(f"curves must be one Curve or {m} of them (one per shape); got {len(curves)}")
        bad = [i for i, c in enumerate(curves) if not isinstance(c, Curve)]
        if bad:
            raise ValueError(
                f"curves must be scatter.curves.Curve objects (Ellipse, Star, CShape, FourierCurve, ...); shape "
                f"{bad[0]} got {type(curves[bad[0]]).__name__}"
            )
        angles = _per_cylinder("angles", self.angles, m, "rad")
        kinds, speeds, dens = kinds_and_materials(self.kind, m, self.sound_speed, self.density, "shape")
        object.__setattr__(self, "curves", curves)
        object.__setattr__(self, "centers", frozen(centers))
        object.__setattr__(self, "angles", frozen(angles))
        object.__setattr__(self, "kind", kinds)
        object.__setattr__(self, "sound_speed", frozen(speeds))
        object.__setattr__(self, "density", frozen(dens))
        object.__setattr__(self, "radii", frozen(np.array([c.reach for c in curves])))
        object.__setattr__(self, "_circular", frozen(np.array([isinstance(c, CircleCurve) for c in curves])))
        self._check_no_overlap()

    def __repr__(self) -> str:
        return (
            f"Shapes(curves={list(self.curves)}, centers={self.centers.tolist()}, angles={self.angles.tolist()}, "
            f"kind={list(self.kind)})"
        )

    @property
    def circular(self) -> np.ndarray:
        """(M,) bool: the shapes that are circles centred on their reference point."""
        return self._circular

    def polygons(self) -> list:
        """The placed, rotated boundaries as shapely polygons (dense, :data:`scatter.curves.POLYGON_POINTS`)."""
        return [curve_polygon(c, x, a) for c, x, a in zip(self.curves, self.centers, self.angles)]

    def bounding(self) -> Cylinders:
        """The circumscribed circles (radius :attr:`radii` about each centre) as :class:`scatter.Cylinders`
        of the same kinds and materials (what the truncation rules and the balancing read).

        Raises:
            ValueError: where two circumscribed circles overlap: the T-matrix method's re-expansion
                of one shape's field about another does not converge there.
        """
        try:
            return Cylinders(
                self.centers,
                self.radii,
                list(self.kind),
                sound_speed=self._material(self.sound_speed),
                density=self._material(self.density),
            )
        except ValueError as exc:
            if "overlap" not in str(exc):
                raise
            raise ValueError(
                "the circumscribed circles of these shapes overlap ("
                + str(exc).split(": ", 1)[1].split(". ")[0]
                + "): "
                "the T-matrix method re-expands each shape's field about its neighbours (Graf's theorem), which "
                "converges only where the circumscribed circles are apart. Move the shapes apart or rotate them, or "
                "solve with method='fdtd'"
            ) from None

    def interior(self, j: int, medium, k: float) -> tuple[float, float, float] | None:
        """``(k1, rho0, rho1)`` of penetrable shape ``j`` in ``medium`` at the background wavenumber
        ``k`` (rad/m), as :func:`scatter.boundary_integral.shape_t_matrix` takes it; None otherwise."""
        if self.kind[j] != "penetrable":
            return None
        return (k * medium.sound_speed / self.sound_speed[j], medium.density, self.density[j])

    def moved(self, centers=None, angles=None) -> "Shapes":
        """The same shapes at ``centers`` (M, 2) m and ``angles`` (M,) rad (validated again)."""
        return replace(
            self,
            centers=self.centers if centers is None else centers,
            angles=self.angles if angles is None else angles,
            sound_speed=self._material(self.sound_speed),
            density=self._material(self.density),
        )

    def containing(self, points: np.ndarray) -> np.ndarray:
        """Index of the shape strictly containing each point of (P, 2) (its true boundary, on the dense
        polygon), or -1."""
        import shapely

        pts = np.asarray(points, dtype=float)
        idx = np.full(len(pts), -1)
        for j, poly in enumerate(self.polygons()):
            near = np.linalg.norm(pts - self.centers[j], axis=1) < self.radii[j]
            if near.any():
                hit = shapely.contains_xy(poly, pts[near, 0], pts[near, 1])
                sel = np.flatnonzero(near)[hit]
                idx[sel] = j
        return idx

    def require_outside(self, points: np.ndarray, what: str) -> None:
        """Raise ``ValueError`` if any of ``points`` (P, 2) lies inside a shape's circumscribed circle
        (where the outgoing expansions of the T-matrix method do not converge)."""
        pts = np.asarray(points, dtype=float)
        d = np.linalg.norm(pts[:, None, :] - self.centers[None, :, :], axis=-1)
        inside = d < self.radii[None, :] * (1.0 - 1e-12)
        bad = np.flatnonzero(inside.any(axis=1))
        if bad.size:
            i = bad[0]
            j = int(np.argmax(inside[i]))
            raise ValueError(
                f"{what} must lie outside every shape's circumscribed circle (where the T-matrix expansions "
                f"converge); {bad.size} point(s) are inside, e.g. point {i} at {pts[i].tolist()} m is within "
                f"{self.radii[j]:.4g} m of shape {j} ({self.curves[j]!r} at {self.centers[j].tolist()} m)"
            )

    def _check_no_overlap(self) -> None:
        m = len(self)
        if m < 2:
            return
        d = np.linalg.norm(self.centers[:, None, :] - self.centers[None, :, :], axis=-1)
        close = np.argwhere(np.triu(d <= self.radii[:, None] + self.radii[None, :], 1))
        if close.size == 0:
            return
        polys = self.polygons()
        for i, j in close:
            if polys[i].intersects(polys[j]):
                raise ValueError(
                    f"shapes must not overlap or touch: shapes {i} ({self.curves[i]!r} at {self.centers[i].tolist()} m, "
                    f"angle {self.angles[i]:.4g} rad) and {j} ({self.curves[j]!r} at {self.centers[j].tolist()} m, "
                    f"angle {self.angles[j]:.4g} rad) intersect. Move them apart or rotate them"
                )
