"""Physical constants and the UWB channel table."""

from __future__ import annotations

import math

from .arguments import as_float
from .errors import InputError

#: Speed of light in vacuum, m/s.
SPEED_OF_LIGHT_VACUUM_MPS = 299_792_458.0
#: Speed of light in air (refractive index 1.0003), m/s: the propagation speed used everywhere.
SPEED_OF_LIGHT_AIR_MPS = SPEED_OF_LIGHT_VACUUM_MPS / 1.0003

#: DW1000/DW3000 CIR sample period, s: 1 / (2 * 499.2 MHz) ~ 1.0016 ns (~30 cm of path).
DW_CIR_SAMPLE_PERIOD_S = 1.0 / (2.0 * 499.2e6)

#: IEEE 802.15.4 HRP UWB channel centre frequencies, Hz.
CHANNEL_CENTER_FREQUENCY_HZ: dict[int, float] = {
    1: 3494.4e6,
    2: 3993.6e6,
    3: 4492.8e6,
    4: 3993.6e6,
    5: 6489.6e6,
    7: 6489.6e6,
    9: 7987.2e6,
}


def wavelength_m(center_frequency_hz: float) -> float:
    """Carrier wavelength in air: lambda = c_air / f_c (ch 5: 46.18 mm, ch 9: 37.52 mm)."""
    f_hz = as_float("center_frequency_hz", center_frequency_hz)
    if not (math.isfinite(f_hz) and f_hz > 0):
        raise InputError(f"center_frequency_hz: expected a finite number > 0, got {f_hz!r}")
    return SPEED_OF_LIGHT_AIR_MPS / f_hz
