"""The homogeneous background fluid."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._checks import positive_scalar

__all__ = ["Medium"]


@dataclass(frozen=True)
class Medium:
    """A lossless fluid: sound speed ``c`` in m/s and density ``rho`` in kg/m^3.

    Pressure obeys the Helmholtz equation ``(Lap + k^2) P = -delta`` with ``k = omega / c``
    (time dependence ``exp(-i omega t)``); the particle velocity is ``v = grad P / (i omega rho)``.
    """

    sound_speed: float
    density: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "sound_speed", positive_scalar("sound_speed", self.sound_speed, "m/s"))
        object.__setattr__(self, "density", positive_scalar("density", self.density, "kg/m^3"))

    def wavenumber(self, frequency: float) -> float:
        """``k = 2 pi f / c`` in rad/m for a frequency in Hz (which must be positive)."""
        f = positive_scalar("frequency", frequency, "Hz")
        return 2.0 * math.pi * f / self.sound_speed

    @property
    def impedance(self) -> float:
        """Characteristic impedance ``rho c`` in Pa s/m (rayl)."""
        return self.density * self.sound_speed
