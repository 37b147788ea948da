"""Incident fields: a line source and a plane wave, with their multipole expansions about a centre.

Both give the incident field about a cylinder centre ``c`` as a regular expansion
``u_inc(x) = sum_n a_n j_n(x - c)`` (see :mod:`scatter.bessel` for ``j_n``, ``h_n``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from scipy import special

from ._checks import finite_array
from .bessel import outgoing_waves
from .cylinders import Cylinders

__all__ = ["Source", "LineSource", "PlaneWave"]


@runtime_checkable
class Source(Protocol):
    """What the solvers ask of an incident field (``LineSource`` and ``PlaneWave`` are two; any object
    with these methods is a source, e.g. a superposition of line sources).

    - ``check_outside(cylinders)``: raise ``ValueError`` if the field is singular inside a cylinder;
    - ``singular_points()``: (S, 2) m, where the field is singular (none for a plane wave): the
      truncation rule keeps each cylinder's expansion convergent up to the nearest one;
    - ``field(points (P, 2), k) -> (P,)`` and ``gradient(points, k) -> (P, 2)``, complex, Pa and Pa/m;
    - ``coefficients(centers (M, 2), k, nmax) -> (M, 2 nmax + 1)``: the regular expansion
      ``u_inc = sum_n a_n J_n(k r) e^{i n theta}`` about each centre, and
      ``coefficient_gradients(...) -> (M, 2, 2 nmax + 1)`` their derivatives with respect to the centre.
    """

    def check_outside(self, cylinders: Cylinders) -> None: ...

    def singular_points(self) -> np.ndarray: ...

    def field(self, points: np.ndarray, k: float) -> np.ndarray: ...

    def gradient(self, points: np.ndarray, k: float) -> np.ndarray: ...

    def coefficients(self, centers: np.ndarray, k: float, nmax: int) -> np.ndarray: ...

    def coefficient_gradients(self, centers: np.ndarray, k: float, nmax: int) -> np.ndarray: ...


def _amplitude(value) -> complex:
    try:
        a = complex(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"amplitude must be a (complex) number; got {value!r}") from exc
    if not np.isfinite(a):
        raise ValueError(f"amplitude must be finite; got {a}")
    return a


@dataclass(frozen=True, eq=False)
class LineSource:
    """A time-harmonic line source at ``position`` (2,) m.

    Field ``P_inc(x) = amplitude * (i/4) H_0^(1)(k |x - xs|)``, the solution of
    ``(Lap + k^2) P = -amplitude * delta(x - xs)`` that radiates outwards.
    """

    position: np.ndarray
    amplitude: complex = 1.0

    def __post_init__(self) -> None:
        pos = finite_array("position", self.position, "of shape (2,) in m")
        if pos.shape != (2,):
            raise ValueError(f"a line source position has shape (2,) in m; got shape {pos.shape}")
        pos.setflags(write=False)
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "amplitude", _amplitude(self.amplitude))

    def __repr__(self) -> str:
        return f"LineSource(position={self.position.tolist()}, amplitude={self.amplitude})"

    def singular_points(self) -> np.ndarray:
        """(1, 2) m: the source's position."""
        return self.position[None, :]

    def check_outside(self, cylinders: Cylinders) -> None:
        """Raise ``ValueError`` if the source lies inside or on a cylinder (its expansion needs |xs - c| > a)."""
        d = np.linalg.norm(cylinders.centers - self.position, axis=1)
        bad = np.flatnonzero(d <= cylinders.radii)
        if bad.size:
            j = bad[0]
            raise ValueError(
                f"the line source at {self.position.tolist()} m lies inside or on cylinder {j} (centre "
                f"{cylinders.centers[j].tolist()} m, radius {cylinders.radii[j]} m, distance {d[j]:.6g} m); "
                "move the source or the cylinder so that the source is in the fluid"
            )

    def field(self, points: np.ndarray, k: float) -> np.ndarray:
        """``P_inc`` at points (P, 2) m; complex (P,). At the source itself (a logarithmic
        singularity) the value is NaN, so that field maps through it stay plottable."""
        r = np.linalg.norm(points - self.position, axis=1)
        with np.errstate(invalid="ignore"):
            out = self.amplitude * 0.25j * special.hankel1(0, k * r)
        return np.where(r == 0, np.nan + 0j, out)

    def gradient(self, points: np.ndarray, k: float) -> np.ndarray:
        """``grad P_inc`` at points (P, 2) m; complex (P, 2), NaN at the source itself."""
        v = points - self.position
        r = np.linalg.norm(v, axis=1)
        safe = np.where(r == 0, 1.0, r)
        radial = self.amplitude * 0.25j * (-k) * special.hankel1(1, k * safe)
        return np.where((r == 0)[:, None], np.nan + 0j, radial[:, None] * v / safe[:, None])

    def coefficients(self, centers: np.ndarray, k: float, nmax: int) -> np.ndarray:
        """Regular-wave coefficients about each centre: ``a_n = A (i/4) h_{-n}(c - xs)`` (Graf, DLMF 10.23.7).

        Args:
            centers: (M, 2) m, each farther from the source than the expansion is used.
            k: wavenumber, rad/m.
            nmax: orders ``-nmax..nmax``.

        Returns:
            complex (M, 2 nmax + 1).
        """
        h = outgoing_waves(centers - self.position, k, nmax)
        return self.amplitude * 0.25j * h[:, ::-1]

    def coefficient_gradients(self, centers: np.ndarray, k: float, nmax: int) -> np.ndarray:
        """Derivatives of :meth:`coefficients` with respect to the centre, complex (M, 2 nmax + 1, 2)."""
        hr = outgoing_waves(centers - self.position, k, nmax + 1)[:, ::-1]
        # hr[:, i] = h_{-n+1}, hr[:, i + 2] = h_{-n-1} for n = i - nmax.
        lo, hi = hr[:, :-2], hr[:, 2:]
        scale = self.amplitude * 0.25j
        return scale * np.stack([0.5 * k * (hi - lo), 0.5j * k * (hi + lo)], axis=-1)


@dataclass(frozen=True, eq=False)
class PlaneWave:
    """A plane wave travelling at ``angle`` (rad) from the x axis: ``P_inc = amplitude exp(i k (cos a x + sin a y))``."""

    angle: float = 0.0
    amplitude: complex = 1.0

    def __post_init__(self) -> None:
        a = finite_array("angle", self.angle, "(a scalar in rad)")
        if a.ndim != 0:
            raise ValueError(f"angle must be a scalar in rad; got shape {a.shape}")
        object.__setattr__(self, "angle", float(a))
        object.__setattr__(self, "amplitude", _amplitude(self.amplitude))

    @property
    def direction(self) -> np.ndarray:
        """Unit propagation direction (2,)."""
        return np.array([np.cos(self.angle), np.sin(self.angle)])

    def singular_points(self) -> np.ndarray:
        """(0, 2): a plane wave is regular everywhere."""
        return np.zeros((0, 2))

    def check_outside(self, cylinders: Cylinders) -> None:
        """A plane wave has no position; nothing to check."""

    def field(self, points: np.ndarray, k: float) -> np.ndarray:
        """``P_inc`` at points (P, 2) m; complex (P,)."""
        return self.amplitude * np.exp(1j * k * (points @ self.direction))

    def gradient(self, points: np.ndarray, k: float) -> np.ndarray:
        """``grad P_inc`` at points (P, 2); complex (P, 2)."""
        return (1j * k * self.field(points, k))[:, None] * self.direction

    def coefficients(self, centers: np.ndarray, k: float, nmax: int) -> np.ndarray:
        """Jacobi-Anger (DLMF 10.12.3): ``a_n = A exp(i k d.c) i^n exp(-i n angle)``; complex (M, 2 nmax + 1)."""
        n = np.arange(-nmax, nmax + 1)
        phase = self.amplitude * np.exp(1j * k * (centers @ self.direction))
        return phase[:, None] * (1j**n * np.exp(-1j * n * self.angle))[None, :]

    def coefficient_gradients(self, centers: np.ndarray, k: float, nmax: int) -> np.ndarray:
        """Derivatives of :meth:`coefficients` with respect to the centre, complex (M, 2 nmax + 1, 2)."""
        a = self.coefficients(centers, k, nmax)
        return a[..., None] * (1j * k * self.direction)
