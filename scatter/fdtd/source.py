"""The scenario's time-domain source: a Gaussian line source with a raised-cosine ramp.

``q(x, t) = A g(x) ramp(t) cos(w t)`` drives ``p_tt = c0^2 Lap p + c0^2 q`` (docs/scenarios.md), with
``g`` the unit-mass Gaussian of width ``sigma`` and ``ramp`` rising as ``(1 - cos(pi t / T_r)) / 2`` over
``T_r`` = an integer number of periods. In first-order form the pressure equation receives
``c0^2 A g(x) Q(t)`` with ``Q(t) = int_0^t ramp(s) cos(w s) ds``; for an integer number of periods
``Q(T_r) = 0``, so ``Q = sin(w t) / w`` afterwards and no static pressure builds up.

Its frequency-domain twin is the line source of strength ``A exp(-(k0 sigma)^2 / 2)`` (the
Gaussian's 2D Fourier transform at ``k0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

__all__ = ["GaussianSource", "GaussianPulse", "ramp_integral", "pulse_integral"]

#: The Gaussian is sampled out to this many widths (exp(-18) ~ 1.5e-8 of its peak).
SUPPORT_WIDTHS = 6.0
#: A cylinder must keep this many widths clear of the source centre.
CLEARANCE_WIDTHS = 3.0


@nb.njit(cache=True)
def ramp_integral(t, w, tr):
    """``Q(t) = int_0^t ramp(s) cos(w s) ds`` for the raised-cosine ramp of duration ``tr``
    (an integer number of periods, so ``Q = sin(w t) / w`` after it)."""
    if t <= 0.0:
        return 0.0
    if t >= tr:
        return math.sin(w * t) / w
    a = math.pi / tr
    return math.sin(w * t) / (2 * w) - 0.25 * (math.sin((w - a) * t) / (w - a) + math.sin((w + a) * t) / (w + a))


@nb.njit(cache=True)
def pulse_integral(t, w, t0, tau):
    """``Q(t) = exp(-(t - t0)^2 / (2 tau^2)) sin(w (t - t0)) / w``: the time integral of the
    Gaussian-enveloped pulse ``q = Q'`` of :class:`GaussianPulse`."""
    s = t - t0
    return math.exp(-0.5 * (s / tau) ** 2) * math.sin(w * s) / w


@dataclass(frozen=True)
class GaussianSource:
    """Gaussian source at ``position`` (2,) m, width ``sigma`` m, amplitude ``A``, ramped over
    ``ramp_periods`` periods of ``frequency`` Hz."""

    position: tuple
    sigma: float
    amplitude: float
    frequency: float
    ramp_periods: int = 4

    def __post_init__(self):
        pos = tuple(float(v) for v in self.position)
        if len(pos) != 2 or not all(math.isfinite(v) for v in pos):
            raise ValueError(f"source position must be two finite coordinates in m; got {self.position!r}")
        object.__setattr__(self, "position", pos)
        for name in ("sigma", "frequency"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"source {name} must be positive and finite; got {v!r}")
        if not math.isfinite(self.amplitude):
            raise ValueError(f"source amplitude must be finite; got {self.amplitude!r}")
        if int(self.ramp_periods) != self.ramp_periods or self.ramp_periods < 1:
            raise ValueError(f"ramp_periods must be a positive integer (so that Q(T_r) = 0); got {self.ramp_periods!r}")

    @classmethod
    def from_line_source(cls, line_source, sigma: float, wavenumber: float, frequency: float, ramp_periods: int = 4):
        """The Gaussian whose frequency-domain twin is ``line_source`` (amplitude divided by the
        Gaussian's Fourier factor at ``wavenumber``)."""
        amp = complex(line_source.amplitude)
        if amp.imag != 0:
            raise ValueError(f"the time-domain source takes a real amplitude (a phase is a time shift); got {amp}")
        factor = math.exp(-0.5 * (wavenumber * sigma) ** 2)
        return cls(tuple(line_source.position), sigma, amp.real / factor, frequency, ramp_periods)

    @property
    def omega(self) -> float:
        return 2.0 * math.pi * self.frequency

    @property
    def ramp_time(self) -> float:
        return self.ramp_periods / self.frequency

    def fourier_factor(self, wavenumber: float) -> float:
        return math.exp(-0.5 * (wavenumber * self.sigma) ** 2)

    def line_strength(self, wavenumber: float) -> float:
        """Strength ``A exp(-(k sigma)^2 / 2)`` of the equivalent line source."""
        return self.amplitude * self.fourier_factor(wavenumber)

    def ramp(self, t):
        t = np.asarray(t, dtype=float)
        tr = self.ramp_time
        return np.where(t <= 0, 0.0, np.where(t >= tr, 1.0, 0.5 * (1.0 - np.cos(np.pi * t / tr))))

    def time_integral(self, t):
        """``Q(t) = int_0^t ramp(s) cos(w s) ds`` in closed form (s), for scalars or arrays of t."""
        t = np.asarray(t, dtype=float)
        out = np.array([ramp_integral(float(v), self.omega, self.ramp_time) for v in t.ravel()])
        return out.reshape(t.shape)

    @property
    def support_radius(self) -> float:
        return SUPPORT_WIDTHS * self.sigma

    @property
    def clearance(self) -> float:
        """Distance from the source centre that cylinder surfaces must keep."""
        return CLEARANCE_WIDTHS * self.sigma

    def patch(self, grid):
        """The sampled Gaussian on the grid: ``(j0, i0, g)`` with ``g`` (ny, nx) in 1/m^2 covering
        rows ``j0..j0+ny`` and columns ``i0..i0+nx``, renormalized to unit discrete mass."""
        x = grid.centers
        i0 = max(0, grid.index_of(self.position[0] - self.support_radius))
        i1 = min(grid.n, grid.index_of(self.position[0] + self.support_radius) + 1)
        j0 = max(0, grid.index_of(self.position[1] - self.support_radius))
        j1 = min(grid.n, grid.index_of(self.position[1] + self.support_radius) + 1)
        gx = np.exp(-0.5 * ((x[i0:i1] - self.position[0]) / self.sigma) ** 2)
        gy = np.exp(-0.5 * ((x[j0:j1] - self.position[1]) / self.sigma) ** 2)
        g = np.outer(gy, gx)
        g /= g.sum() * grid.dx**2
        return j0, i0, g


@dataclass(frozen=True)
class GaussianPulse(GaussianSource):
    """A broadband pulse from the same Gaussian patch: ``Q(t) = exp(-s^2 / (2 tau^2)) sin(w s) / w``,
    ``s = t - t0``, so the source ``q = Q'`` is a carrier of ``frequency`` under a Gaussian envelope of
    standard deviation ``tau = cycles / frequency``, centred at ``t0 = delay_widths tau`` (its start,
    ``Q(0)``, is ``exp(-delay_widths^2 / 2)`` of the peak: 1.5e-8 at the default 6).

    Its spectrum, ``q^(W) = int q(t) e^{i W t} dt`` (integration by parts, ``q^ = -i W Q^``, and the
    Gaussian's Fourier transform), is

        q^(W) = (W tau sqrt(2 pi) / (2 w)) e^{i W t0} [exp(-(W - w)^2 tau^2 / 2) - exp(-(W + w)^2 tau^2 / 2)],

    zero at ``W = 0`` (no net injected mass: no static pressure is left behind). Being broadband, it
    must run without the single-frequency dispersion correction (``Simulation(...,
    dispersion_correction=False)``), on a grid fine enough for its top frequency (about ``(1 + 4 /
    (2 pi cycles)) frequency``).
    """

    cycles: float = 1.0
    delay_widths: float = 6.0

    def __post_init__(self):
        super().__post_init__()
        for name in ("cycles", "delay_widths"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"pulse {name} must be positive and finite; got {v!r}")

    @property
    def duration(self) -> float:
        """The envelope's standard deviation ``tau`` in s."""
        return self.cycles / self.frequency

    @property
    def delay(self) -> float:
        """The envelope's centre ``t0`` in s."""
        return self.delay_widths * self.duration

    @property
    def ramp_time(self) -> float:
        return 0.0

    def ramp(self, t):
        raise ValueError("a pulse has no ramp: its envelope is Gaussian (see GaussianPulse.time_integral)")

    def time_integral(self, t):
        """``Q(t)`` (s), for scalars or arrays of t."""
        t = np.asarray(t, dtype=float)
        s = t - self.delay
        return np.exp(-0.5 * (s / self.duration) ** 2) * np.sin(self.omega * s) / self.omega

    def spectrum(self, angular_frequencies) -> np.ndarray:
        """``q^(W)`` (s) at angular frequencies ``W`` (rad/s), the closed form of the class docstring."""
        w_ = np.asarray(angular_frequencies, dtype=float)
        tau, w = self.duration, self.omega
        env = np.exp(-0.5 * ((w_ - w) * tau) ** 2) - np.exp(-0.5 * ((w_ + w) * tau) ** 2)
        return w_ * tau * math.sqrt(2 * math.pi) / (2 * w) * np.exp(1j * w_ * self.delay) * env

    @classmethod
    def from_line_source(cls, *args, **kwargs):
        raise ValueError(
            "a pulse has no single frequency-domain twin: the Gaussian patch's line strength "
            "A exp(-(k sigma)^2 / 2) differs at each frequency of its band (apply it per frequency)"
        )

    def band(self, widths: float = 5.0) -> tuple[float, float]:
        """The frequencies (Hz) outside which ``|q^|`` stays below ``exp(-widths^2 / 2)`` of its peak
        (found on |q^| itself, whose factor ``W`` puts the peak slightly above the carrier)."""
        sigma_f = 1.0 / (2 * math.pi * self.duration)
        f = np.linspace(0.0, self.frequency + 2.0 * widths * sigma_f, 20001)
        mag = np.abs(self.spectrum(2 * math.pi * f))
        above = np.flatnonzero(mag >= math.exp(-0.5 * widths**2) * mag.max())
        return max(float(f[above[0]]), 1e-3 * self.frequency), float(f[above[-1]])
