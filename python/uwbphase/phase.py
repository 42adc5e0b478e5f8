"""Stage B in numpy: wrapping and the LOS-referenced phase.

The phase of a path of length L is -2 pi L / lambda plus the oscillators' offset and drift,
which every tap of one capture shares. Referencing the target tap to the LOS tap,
phi = angle(h_target * conj(h_LOS)), cancels them (the residual CFO term 2 pi df dtau is
below 0.01 rad for taps 20 ns apart at 50 kHz).
"""

from __future__ import annotations

import numpy as np


def wrap_rad(phase_rad):
    """Wrap to (-pi, pi]: pi - ((pi - x) mod 2 pi)."""
    return np.pi - np.mod(np.pi - np.asarray(phase_rad, dtype=np.float64), 2.0 * np.pi)


def los_referenced_phase_rad(target_value, los_value) -> np.ndarray:
    """phi = angle(h_target * conj(h_LOS))."""
    return np.angle(np.asarray(target_value) * np.conj(np.asarray(los_value)))


def phase_change_rad(phase_rad) -> np.ndarray:
    """dphi_i = wrap(phi_i - phi_{i-1}) for one channel's consecutive captures (length n-1)."""
    return wrap_rad(np.diff(np.asarray(phase_rad, dtype=np.float64)))


__all__ = ["wrap_rad", "los_referenced_phase_rad", "phase_change_rad"]
