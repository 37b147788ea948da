"""Smooth closed boundaries beyond circles: the curves a shaped scatterer's cross-section can take.

A :class:`Curve` is a closed, smooth, counterclockwise parametrization ``x(t)``, ``t in [0, 2 pi)``,
in the scatterer's own frame (metres, its reference point at the origin), with the first two
derivatives ``x'(t)``, ``x''(t)`` that the boundary integral of :mod:`scatter.boundary_integral`
needs. Built in:

- :class:`CircleCurve` ``x = a (cos t, sin t)`` (the circle as a generic curve: the test that the
  boundary integral reproduces the analytic T-matrix of :mod:`scatter.tmatrix`);
- :class:`Ellipse` ``x = (a cos t, b sin t)``;
- :class:`Superellipse` (a rounded rectangle) in polar form ``r(t) = (cos^p t / a^p + sin^p t /
  b^p)^(-1/p)``, ``p`` an even integer so that ``r`` is analytic;
- :class:`Star` ``r(t) = r0 (1 + e cos(n t))``;
- :class:`Kite` ``x = s (cos t + c cos 2t - c, h sin t)`` (Colton & Kress, *Inverse Acoustic and
  Electromagnetic Scattering Theory*, 4th ed. 2019, section 3.6, with ``c = 0.65, h = 1.5``);
- :class:`CShape`, a slit (split-ring) resonator: the superellipse ``(u, v)`` of exponent ``p``
  mapped to annular coordinates ``theta = beta u``, ``rho = R + (w / 2) v`` (a ring of mean radius
  ``R`` and thickness ``w`` over ``|theta| <= beta``, its ends rounded, the slit facing ``-x``);
- :class:`FourierCurve`, any user curve given as a periodic function or as dense samples, kept as
  its trigonometric interpolant (derivatives exact for it).

Every curve is checked on construction: finite, closed, regular (``|x'| > 0``), simple (no
self-intersection, by shapely on a dense polygon) and oriented counterclockwise (a clockwise one is
reversed, ``t -> -t``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ._checks import finite_array, frozen, positive_scalar

__all__ = [
    "Curve",
    "CircleCurve",
    "Ellipse",
    "Superellipse",
    "Star",
    "Kite",
    "CShape",
    "FourierCurve",
    "CURVES",
    "curve_polygon",
]

#: Points of the polygon on which simplicity, area, reach and overlaps are checked.
POLYGON_POINTS = 2048


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _polar(r, dr, ddr, t):
    """``x = r (cos t, sin t)`` and its first two derivatives from ``r, r', r''``."""
    c, s = np.cos(t), np.sin(t)
    x = np.stack([r * c, r * s], -1)
    dx = np.stack([dr * c - r * s, dr * s + r * c], -1)
    ddx = np.stack([ddr * c - 2 * dr * s - r * c, ddr * s + 2 * dr * c - r * s], -1)
    return x, dx, ddx


def _superellipse_radius(t, a, b, p):
    """``r = g^(-1/p)``, ``g = cos^p/a^p + sin^p/b^p``, and ``r'``, ``r''`` (``p`` even)."""
    c, s = np.cos(t), np.sin(t)
    g = c**p / a**p + s**p / b**p
    dg = p * (-(c ** (p - 1)) * s / a**p + s ** (p - 1) * c / b**p)
    ddg = p * (((p - 1) * c ** (p - 2) * s**2 - c**p) / a**p + ((p - 1) * s ** (p - 2) * c**2 - s**p) / b**p)
    q = -1.0 / p
    r = g**q
    dr = q * g ** (q - 1) * dg
    ddr = q * ((q - 1) * g ** (q - 2) * dg**2 + g ** (q - 1) * ddg)
    return r, dr, ddr


@dataclass(frozen=True)
class Curve(ABC):
    """A closed smooth counterclockwise curve ``x(t)``, ``t in [0, 2 pi)``, in its own frame (m).

    Subclasses give :meth:`_frame`; the checks of the module docstring run once, on construction.
    """

    _reversed: bool = field(default=False, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._validate()
        pts = self.points(np.linspace(0.0, 2 * np.pi, POLYGON_POINTS, endpoint=False))
        if _signed_area(pts) < 0:
            object.__setattr__(self, "_reversed", True)

    def _validate(self) -> None:
        """Subclasses check their parameters here (before the geometric checks)."""

    @abstractmethod
    def _frame(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``x(t), x'(t), x''(t)``, each (N, 2), in the curve's own parametrization."""

    @property
    def name(self) -> str:
        return type(self).__name__

    def frame(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points ``x(t)`` (N, 2) m and the derivatives ``x'(t)``, ``x''(t)`` (m per radian, per
        radian squared) of the counterclockwise parametrization at parameters ``t`` (N,)."""
        t = np.asarray(t, dtype=float)
        if not self._reversed:
            return self._frame(t)
        x, dx, ddx = self._frame(-t)
        return x, -dx, ddx

    def points(self, t) -> np.ndarray:
        """``x(t)`` (N, 2) in m."""
        return self.frame(t)[0]

    def polygon(self, n: int = POLYGON_POINTS) -> np.ndarray:
        """``n`` points (n, 2) m at equal parameter steps, counterclockwise, the first not repeated."""
        return self.points(np.linspace(0.0, 2 * np.pi, n, endpoint=False))

    @property
    def reach(self) -> float:
        """The circumradius about the origin, ``max |x(t)|`` in m: the dense polygon's largest
        vertex refined by a bounded search between its neighbours (to ~1e-15 relative), then raised
        by 1e-12 relative so that it bounds the true curve: the radius outside which the curve's
        outgoing expansion converges."""
        from scipy.optimize import minimize_scalar

        t = np.linspace(0.0, 2 * np.pi, POLYGON_POINTS, endpoint=False)
        r = np.linalg.norm(self.points(t), axis=1)
        i = int(np.argmax(r))
        h = 2 * np.pi / POLYGON_POINTS
        res = minimize_scalar(
            lambda u: -float(np.linalg.norm(self.points(np.array([u]))[0])),
            bounds=(t[i] - h, t[i] + h),
            method="bounded",
            options=dict(xatol=1e-13),
        )
        return float(max(r[i], -res.fun) * (1.0 + 1e-12))

    @property
    def area(self) -> float:
        """Enclosed area in m^2 (shoelace formula on the dense polygon)."""
        return _signed_area(self.polygon())

    def placed(self, center, angle: float = 0.0, n: int = POLYGON_POINTS) -> np.ndarray:
        """The polygon (n, 2) of the curve rotated by ``angle`` (rad, counterclockwise) and moved to
        ``center`` (2,) m."""
        return self.polygon(n) @ _rotation(angle).T + np.asarray(center, dtype=float)

    def _check_geometry(self) -> None:
        t = np.linspace(0.0, 2 * np.pi, POLYGON_POINTS, endpoint=False)
        x, dx, _ = self._frame(t)
        if not (np.isfinite(x).all() and np.isfinite(dx).all()):
            raise ValueError(f"{self!r}: the boundary is not finite everywhere; check its parameters")
        speed = np.linalg.norm(dx, axis=1)
        size = np.linalg.norm(x, axis=1).max()
        if speed.min() <= 1e-9 * max(size, 1e-300):
            raise ValueError(
                f"{self!r}: the parametrization stops (|x'(t)| = 0 near t = {t[np.argmin(speed)]:.4g} rad); "
                "a boundary must move at every parameter (a regular curve)"
            )
        from shapely.geometry import LinearRing

        if not LinearRing(x).is_simple:
            raise ValueError(
                f"{self!r}: the boundary intersects itself; a scatterer's cross-section must be a simple "
                "closed curve (change the parameters, e.g. a smaller star amplitude or a wider slit)"
            )


def _signed_area(pts: np.ndarray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def curve_polygon(curve: Curve, center, angle: float, n: int = POLYGON_POINTS):
    """A shapely polygon of ``curve`` placed at ``center`` and rotated by ``angle`` (overlap tests)."""
    from shapely.geometry import Polygon

    return Polygon(curve.placed(center, angle, n))


def _positive(name: str, value, unit: str = "m") -> float:
    return positive_scalar(name, value, unit)


@dataclass(frozen=True)
class CircleCurve(Curve):
    """The circle of radius ``radius`` (m) as a generic curve."""

    radius: float = 1.0

    def _validate(self) -> None:
        object.__setattr__(self, "radius", _positive("radius", self.radius))
        self._check_geometry()

    @property
    def reach(self) -> float:
        """The radius itself (exactly: the closed-form T-matrix is evaluated on it)."""
        return float(self.radius)

    def _frame(self, t):
        a = self.radius
        return _polar(np.full_like(t, a), np.zeros_like(t), np.zeros_like(t), t)


@dataclass(frozen=True)
class Ellipse(Curve):
    """``x = (a cos t, b sin t)``: semi-axes ``a`` along x and ``b`` along y, in m."""

    a: float = 1.0
    b: float = 0.5

    def _validate(self) -> None:
        object.__setattr__(self, "a", _positive("a", self.a))
        object.__setattr__(self, "b", _positive("b", self.b))
        self._check_geometry()

    def _frame(self, t):
        c, s = np.cos(t), np.sin(t)
        a, b = self.a, self.b
        return (
            np.stack([a * c, b * s], -1),
            np.stack([-a * s, b * c], -1),
            np.stack([-a * c, -b * s], -1),
        )


@dataclass(frozen=True)
class Superellipse(Curve):
    """The rounded rectangle ``|x/a|^p + |y/b|^p = 1`` (``p`` an even integer >= 2; 2 is the ellipse,
    larger is squarer), parametrized by the polar angle: ``r(t) = (cos^p t/a^p + sin^p t/b^p)^(-1/p)``."""

    a: float = 1.0
    b: float = 1.0
    p: int = 4

    def _validate(self) -> None:
        object.__setattr__(self, "a", _positive("a", self.a))
        object.__setattr__(self, "b", _positive("b", self.b))
        if int(self.p) != self.p or self.p < 2 or int(self.p) % 2:
            raise ValueError(
                f"Superellipse exponent p must be an even integer >= 2 (so that the boundary is analytic); got {self.p!r}"
            )
        object.__setattr__(self, "p", int(self.p))
        self._check_geometry()

    def _frame(self, t):
        return _polar(*_superellipse_radius(t, self.a, self.b, self.p), t)


@dataclass(frozen=True)
class Star(Curve):
    """``r(t) = r0 (1 + e cos(n t))``: ``n`` lobes of relative amplitude ``0 <= e < 1`` on a circle of
    radius ``r0`` (m)."""

    r0: float = 1.0
    e: float = 0.2
    n: int = 5

    def _validate(self) -> None:
        object.__setattr__(self, "r0", _positive("r0", self.r0))
        if not (0.0 <= float(self.e) < 1.0):
            raise ValueError(f"Star amplitude e must lie in [0, 1) so that r(t) > 0; got {self.e!r}")
        if int(self.n) != self.n or self.n < 1:
            raise ValueError(f"Star lobe count n must be a positive integer; got {self.n!r}")
        object.__setattr__(self, "n", int(self.n))
        self._check_geometry()

    def _frame(self, t):
        r0, e, n = self.r0, self.e, self.n
        return _polar(r0 * (1 + e * np.cos(n * t)), -r0 * e * n * np.sin(n * t), -r0 * e * n * n * np.cos(n * t), t)


@dataclass(frozen=True)
class Kite(Curve):
    """``x = s (cos t + c cos 2t - c, h sin t)``, the kite of Colton & Kress (``c = 0.65``,
    ``h = 1.5``), scaled by ``s`` (m)."""

    s: float = 1.0
    c: float = 0.65
    h: float = 1.5

    def _validate(self) -> None:
        object.__setattr__(self, "s", _positive("s", self.s))
        object.__setattr__(self, "h", _positive("h", self.h, "(a ratio)"))
        object.__setattr__(self, "c", float(finite_array("c", self.c, "(a ratio)")))
        self._check_geometry()

    def _frame(self, t):
        s, c, h = self.s, self.c, self.h
        ct, st, c2, s2 = np.cos(t), np.sin(t), np.cos(2 * t), np.sin(2 * t)
        return (
            s * np.stack([ct + c * c2 - c, h * st], -1),
            s * np.stack([-st - 2 * c * s2, h * ct], -1),
            s * np.stack([-ct - 4 * c * c2, -h * st], -1),
        )


@dataclass(frozen=True)
class CShape(Curve):
    """A slit (split-ring) resonator: a ring of mean radius ``radius`` and thickness ``thickness``
    (m) over the polar angles ``|theta| <= half_angle`` (rad, < pi), its ends rounded.

    The boundary is the superellipse ``(u, v) = r_p(t) (cos t, sin t)`` of exponent ``p`` (an even
    integer; unit semi-axes) in annular coordinates ``theta = half_angle u``, ``rho = radius +
    (thickness / 2) v``: analytic; its thickness ``thickness (1 - |u|^p)^(1/p)`` tapers towards
    the rounded ends (for p = 4: 2 % thinner at half the arc, 7 % at 70 %). The slit, of angular
    width ``2 (pi - half_angle)``, faces ``-x``; the cavity's centre is the origin.
    """

    radius: float = 1.0
    thickness: float = 0.3
    half_angle: float = 0.8 * math.pi
    p: int = 4

    def _validate(self) -> None:
        object.__setattr__(self, "radius", _positive("radius", self.radius))
        object.__setattr__(self, "thickness", _positive("thickness", self.thickness))
        if self.thickness >= 2 * self.radius:
            raise ValueError(
                f"CShape thickness {self.thickness} m must be below twice the mean radius ({2 * self.radius} m) "
                "so that the ring keeps a cavity"
            )
        if not (0.0 < float(self.half_angle) < math.pi):
            raise ValueError(f"CShape half_angle must lie in (0, pi) rad (pi closes the slit); got {self.half_angle!r}")
        if int(self.p) != self.p or self.p < 2 or int(self.p) % 2:
            raise ValueError(f"CShape exponent p must be an even integer >= 2; got {self.p!r}")
        object.__setattr__(self, "p", int(self.p))
        self._check_geometry()

    @property
    def slit_width(self) -> float:
        """The narrowest gap between the two rounded ends, in m (on the dense polygon): between the
        points of the two ends (polar angles within ``thickness / radius`` of ``+-half_angle``)."""
        pts = self.polygon()
        ang = np.arctan2(pts[:, 1], pts[:, 0])
        tip = np.abs(ang) > self.half_angle - self.thickness / self.radius  # the two ends
        upper, lower = pts[tip & (ang > 0)], pts[tip & (ang < 0)]
        return float(np.linalg.norm(upper[:, None, :] - lower[None, :, :], axis=-1).min())

    def _frame(self, t):
        r, dr, ddr = _superellipse_radius(t, 1.0, 1.0, self.p)
        (u, v), (du, dv), (ddu, ddv) = (a.T for a in _polar(r, dr, ddr, t))
        beta, half = self.half_angle, 0.5 * self.thickness
        th, dth, ddth = beta * u, beta * du, beta * ddu
        rho, drho, ddrho = self.radius + half * v, half * dv, half * ddv
        c, s = np.cos(th), np.sin(th)
        x = np.stack([rho * c, rho * s], -1)
        dx = np.stack([drho * c - rho * dth * s, drho * s + rho * dth * c], -1)
        ddx = np.stack(
            [
                ddrho * c - 2 * drho * dth * s - rho * ddth * s - rho * dth**2 * c,
                ddrho * s + 2 * drho * dth * c + rho * ddth * c - rho * dth**2 * s,
            ],
            -1,
        )
        return x, dx, ddx


@dataclass(frozen=True, eq=False)
class FourierCurve(Curve):
    """Any smooth closed curve, as the trigonometric interpolant of ``samples`` (N, 2) m taken at
    ``t_j = 2 pi j / N`` (the first point not repeated at the end).

    Build one with :meth:`from_function` (a periodic ``f(t) -> (N, 2)``) or :meth:`from_points`.
    Its derivatives are those of the interpolant (exact for it); the interpolant is trusted only
    where its Fourier coefficients have decayed (the last third of the band below ``1e-10`` of the
    largest), else the curve is refused as under-sampled or not smooth.
    """

    samples: np.ndarray = None  # type: ignore[assignment]
    label: str = "FourierCurve"

    def _validate(self) -> None:
        pts = finite_array("samples", self.samples, "of shape (N, 2) in m")
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 16:
            raise ValueError(f"curve samples must have shape (N, 2) with N >= 16, in m; got shape {pts.shape}")
        if np.linalg.norm(pts[0] - pts[-1]) < 1e-12 * np.abs(pts).max():
            pts = pts[:-1]  # the first point repeated at the end: drop it
        n = pts.shape[0]
        coef = np.fft.fft(pts[:, 0] + 1j * pts[:, 1]) / n
        freqs = np.fft.fftfreq(n, 1.0 / n)
        tail = np.abs(coef[np.abs(freqs) > n / 3]).max(initial=0.0)
        if tail > 1e-10 * np.abs(coef[freqs != 0]).max():
            raise ValueError(
                f"{self.label}: the {n} samples do not resolve a smooth closed curve (Fourier coefficients above "
                f"n/3 reach {tail:.2g} m): sample it more densely, or check that it is closed (x(2 pi) = x(0)) "
                "and smooth"
            )
        object.__setattr__(self, "samples", frozen(pts))
        object.__setattr__(self, "_coef", coef)
        object.__setattr__(self, "_freqs", freqs)
        self._check_geometry()

    def __repr__(self) -> str:
        return f"{self.label}({self.samples.shape[0]} samples)"

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, FourierCurve)
            and self.samples.shape == other.samples.shape
            and bool(np.array_equal(self.samples, other.samples))
        )

    def __hash__(self) -> int:
        return hash(self.samples.tobytes())  # what equality compares (the label is a name, not a shape)

    @property
    def name(self) -> str:
        return self.label

    @classmethod
    def from_function(cls, f: Callable[[np.ndarray], np.ndarray], samples: int = 512, label: str | None = None):
        """The curve ``f(t)`` (a callable ``(N,) -> (N, 2)`` in m, periodic with period ``2 pi``).

        Raises:
            ValueError: where ``f(2 pi)`` differs from ``f(0)`` (not closed), or the curve is not
                resolved by ``samples`` points.
        """
        ends = np.asarray(f(np.array([0.0, 2 * np.pi])), dtype=float)
        if ends.shape != (2, 2):
            raise ValueError(f"the curve function must map (N,) parameters to (N, 2) points; got shape {ends.shape}")
        size = max(np.abs(ends).max(), 1e-300)
        if np.linalg.norm(ends[0] - ends[1]) > 1e-9 * size:
            raise ValueError(
                f"the curve is not closed: f(0) = {ends[0].tolist()} m but f(2 pi) = {ends[1].tolist()} m; a "
                "boundary must be periodic in t with period 2 pi"
            )
        t = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
        return cls(samples=np.asarray(f(t), dtype=float), label=label or "FourierCurve")

    @classmethod
    def from_points(cls, points, label: str | None = None):
        """The curve through ``points`` (N, 2) m, taken as equally spaced in the parameter."""
        return cls(samples=points, label=label or "FourierCurve")

    def _frame(self, t):
        phase = np.exp(1j * np.outer(t, self._freqs))
        z = phase @ self._coef
        dz = phase @ (1j * self._freqs * self._coef)
        ddz = phase @ (-(self._freqs**2) * self._coef)

        def xy(w):
            return np.stack([w.real, w.imag], -1)

        return xy(z), xy(dz), xy(ddz)


#: The built-in curves by name.
CURVES = {
    "circle": CircleCurve,
    "ellipse": Ellipse,
    "superellipse": Superellipse,
    "star": Star,
    "kite": Kite,
    "c": CShape,
}
