"""Circular cylinders (the scatterers): kinds, materials, geometry checks."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence, Union

import numpy as np

from ._checks import centers_array, finite_array, frozen

__all__ = ["Cylinders", "KINDS"]

#: The boundary conditions a cylinder can impose.
#: ``penetrable``: a fluid interior (sound speed, density), continuity of pressure and normal velocity;
#: ``rigid``: zero normal velocity (Neumann); ``soft``: zero pressure (Dirichlet).
KINDS = ("penetrable", "rigid", "soft")

#: Relative tolerance under which a point on a cylinder's surface counts as outside it.
SURFACE_TOL = 1e-12


def kinds_and_materials(kind, m: int, sound_speed, density, noun: str):
    """The M kinds (a tuple) and the interior sound speeds and densities (M,) (NaN where not
    penetrable) of M scatterers, validated: one owner for cylinders and shapes (``noun`` names them).

    Raises:
        ValueError: for a wrong count, an unknown kind, or a penetrable one without a positive material.
    """
    kinds = (kind,) * m if isinstance(kind, str) else tuple(kind)
    if len(kinds) != m:
        raise ValueError(f"kind must be one string or {m} of them (one per {noun}); got {len(kinds)}")
    unknown = sorted({k for k in kinds if k not in KINDS}, key=str)
    if unknown:
        raise ValueError(f"unknown {noun} kind {unknown}; valid kinds are {list(KINDS)}")
    pen = np.array([k == "penetrable" for k in kinds])
    speeds = np.full(m, np.nan)
    dens = np.full(m, np.nan)
    if pen.any():
        if sound_speed is None or density is None:
            raise ValueError(
                f"penetrable {noun}s need their interior sound_speed (m/s) and density (kg/m^3); {noun}s "
                f"{np.flatnonzero(pen).tolist()} are penetrable. Pass e.g. sound_speed=1032.0, "
                "density=1000.0 (the scenario material; control.scenarios.WORLD.cylinders(...) builds them)"
            )
        c1 = _per_cylinder("sound_speed", sound_speed, m, "m/s")
        r1 = _per_cylinder("density", density, m, "kg/m^3")
        for name, arr, unit in (("sound_speed", c1, "m/s"), ("density", r1, "kg/m^3")):
            bad = np.flatnonzero(pen & (arr <= 0))
            if bad.size:
                raise ValueError(
                    f"interior {name} of penetrable {noun}s must be positive; {noun}s {bad.tolist()} "
                    f"have {arr[bad]} {unit}"
                )
        speeds[pen], dens[pen] = c1[pen], r1[pen]
    return kinds, speeds, dens


def _per_cylinder(name: str, value, m: int, unit: str) -> np.ndarray:
    arr = finite_array(name, value, f"(a scalar or {m} values in {unit})")
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.shape != (m,):
        raise ValueError(f"{name} must be a scalar or have shape ({m},) in {unit}; got shape {arr.shape}")
    return arr


class _ScattererSet:
    """What a set of scatterers with kinds and materials shares (:class:`Cylinders`,
    :class:`scatter.Shapes`): its size, the penetrable mask and the materials as a constructor takes
    them again (``moved``)."""

    def __len__(self) -> int:
        return self.centers.shape[0]

    @property
    def penetrable(self) -> np.ndarray:
        """(M,) bool mask of the penetrable scatterers."""
        return np.array([k == "penetrable" for k in self.kind])

    def _material(self, arr: np.ndarray):
        """An interior material (M,) as the constructor takes it: None without penetrable scatterers,
        else the penetrable ones' values (1 elsewhere, where it is ignored)."""
        return None if not self.penetrable.any() else np.where(self.penetrable, arr, 1.0)


@dataclass(frozen=True, eq=False)
class Cylinders(_ScattererSet):
    """A set of M non-overlapping circular cylinders in a fluid.

    Args:
        centers: (M, 2) centre coordinates in m.
        radii: (M,) radii in m, positive.
        kind: one of :data:`KINDS`, or a sequence of M of them.
        sound_speed: interior sound speed of penetrable cylinders in m/s, scalar or (M,)
            (ignored, stored as NaN, for rigid and soft ones).
        density: interior density of penetrable cylinders in kg/m^3, scalar or (M,).

    Raises:
        ValueError: for shapes that do not match, non-finite values, non-positive radii, an unknown
            kind, a penetrable cylinder without its material, or cylinders that overlap or touch.
    """

    centers: np.ndarray
    radii: np.ndarray
    kind: Union[str, Sequence[str]] = "penetrable"
    sound_speed: Union[float, np.ndarray, None] = None
    density: Union[float, np.ndarray, None] = None

    def __post_init__(self) -> None:
        centers = centers_array(self.centers)
        m = centers.shape[0]
        radii = _per_cylinder("radii", self.radii, m, "m")
        if (radii <= 0).any():
            bad = np.flatnonzero(radii <= 0)
            raise ValueError(f"cylinder radii must be positive; cylinders {bad.tolist()} have radii {radii[bad]} m")

        kinds, speeds, dens = kinds_and_materials(self.kind, m, self.sound_speed, self.density, "cylinder")
        _check_no_overlap(centers, radii)
        object.__setattr__(self, "centers", frozen(centers))
        object.__setattr__(self, "radii", frozen(radii))
        object.__setattr__(self, "kind", kinds)
        object.__setattr__(self, "sound_speed", frozen(speeds))
        object.__setattr__(self, "density", frozen(dens))

    def __repr__(self) -> str:
        return (
            f"Cylinders(centers={self.centers.tolist()}, radii={self.radii.tolist()}, kind={list(self.kind)}, "
            f"sound_speed={self.sound_speed.tolist()}, density={self.density.tolist()})"
        )

    def moved(self, centers=None, radii=None) -> "Cylinders":
        """The same cylinders (kinds, materials) at ``centers`` (M, 2) m and with ``radii`` (M,) m,
        either defaulting to the current ones; validated again, once."""
        return replace(
            self,
            centers=self.centers if centers is None else centers,
            radii=self.radii if radii is None else radii,
            sound_speed=self._material(self.sound_speed),
            density=self._material(self.density),
        )

    def with_centers(self, centers) -> "Cylinders":
        """The same cylinders moved to ``centers`` (M, 2) m (validated again)."""
        return self.moved(centers=centers)

    def with_radii(self, radii) -> "Cylinders":
        """The same cylinders with ``radii`` (M,) m (validated again)."""
        return self.moved(radii=radii)

    def containing(self, points: np.ndarray) -> np.ndarray:
        """Index of the cylinder strictly containing each point of (P, 2), or -1 (surface counts as outside)."""
        d = np.linalg.norm(points[:, None, :] - self.centers[None, :, :], axis=-1)
        inside = d < self.radii * (1.0 - SURFACE_TOL)
        idx = np.where(inside.any(axis=1), inside.argmax(axis=1), -1)
        return idx

    def require_outside(self, points: np.ndarray, what: str) -> None:
        """Raise ``ValueError`` if any of ``points`` (P, 2) lies strictly inside a cylinder."""
        idx = self.containing(points)
        bad = np.flatnonzero(idx >= 0)
        if bad.size:
            i = bad[0]
            raise ValueError(
                f"{what} must lie outside every cylinder; {bad.size} point(s) are inside, e.g. point {i} at "
                f"{points[i].tolist()} m is inside cylinder {idx[i]} (centre {self.centers[idx[i]].tolist()} m, "
                f"radius {self.radii[idx[i]]} m)"
            )


def _check_no_overlap(centers: np.ndarray, radii: np.ndarray) -> None:
    """Refuse pairs with ``|c_i - c_j| <= r_i + r_j``, named in the order of the pairs ``(i < j)``
    row by row; the candidates come from a k-d tree (each cylinder's partners within twice its own
    radius), so the check costs ``O(M log M)`` for a layout of similar radii (the pass over all
    ``M^2 / 2`` pairs it replaces held 20 GB at M = 30,000)."""
    from scipy.spatial import cKDTree

    m = len(radii)
    if m < 2:
        return
    # from each cylinder, the partners no larger than itself within twice its radius: every
    # overlapping pair has r_i + r_j <= 2 max(r_i, r_j), and one large cylinder adds only its own
    near = cKDTree(centers).query_ball_point(centers, 2.0 * radii * (1 + 1e-9) + 1e-300, return_sorted=False)
    counts = np.fromiter((len(n) for n in near), dtype=np.int64, count=m)
    if counts.sum() == m:  # each cylinder found only itself
        return
    first = np.repeat(np.arange(m), counts)
    second = np.concatenate([np.asarray(n, dtype=np.int64) for n in near])
    keep = (first != second) & (radii[second] <= radii[first])
    pairs = np.unique(np.sort(np.stack([first[keep], second[keep]], axis=1), axis=1), axis=0)
    if pairs.size == 0:
        return
    i, j = pairs[:, 0], pairs[:, 1]
    dist = np.linalg.norm(centers[i] - centers[j], axis=1)
    gap = dist - radii[i] - radii[j]
    bad = np.flatnonzero(gap <= 0)
    if bad.size:
        shown = ", ".join(
            f"{i[b]} and {j[b]} (centre distance {dist[b]:.6g} m <= r{i[b]} + r{j[b]} = {radii[i[b]] + radii[j[b]]:.6g} m)"
            for b in bad[:5]
        )
        more = f" and {bad.size - 5} more pairs" if bad.size > 5 else ""
        raise ValueError(
            f"cylinders must not overlap or touch: {shown}{more}. Move them apart or shrink them so that "
            "|c_i - c_j| > r_i + r_j"
        )
