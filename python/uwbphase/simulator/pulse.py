"""The band-limited pulse of a DW3000 CIR and the colouring of the receiver noise.

The DW3000 builds its CIR by correlating the received preamble with the known sequence, so a
single propagation path shows up as the (real-valued) autocorrelation of the transmitted pulse,
band-limited to about 499.2 MHz. We model it as a Gaussian-windowed sinc in units of CIR bins
``x = t / Ts``:

    p(x) = sinc(B Ts x) * exp(-x^2 / (2 sigma_w^2)),   sinc(u) = sin(pi u) / (pi u)

With ``B = 499.2 MHz`` and ``Ts = 1 / (2 * 499.2 MHz)``, ``B Ts = 0.5``: zero crossings at
+-2 bins, a main lobe about 2 bins wide at half amplitude (FWHM ~ 2.2 bins) and sidelobes damped
by the window (``sigma_w = 2`` bins by default). ``p(0) = 1``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PULSE_SUPPORT_BINS", "pulse", "noise_colouring_kernel"]

#: |x| beyond which the pulse is taken as exactly zero, bins (the window is < 1e-6 there).
PULSE_SUPPORT_BINS = 10.0


def pulse(
    x_bins: np.ndarray, bandwidth_times_period: float = 0.5, window_sigma_bins: float = 2.0
) -> np.ndarray:
    """Pulse amplitude ``p(x)`` at offsets ``x_bins`` (float array, any shape), real, ``p(0) = 1``.

    ``bandwidth_times_period`` is ``B * Ts`` (0.5 for the DW3000: 499.2 MHz sampled at
    998.4 MS/s); ``window_sigma_bins`` the standard deviation of the Gaussian window in bins.
    """
    x = np.asarray(x_bins, dtype=np.float64)
    # p(x) = sinc(B Ts x) exp(-x^2 / (2 sigma_w^2)), zero outside the support
    out = np.sinc(bandwidth_times_period * x) * np.exp(-0.5 * (x / window_sigma_bins) ** 2)
    out[np.abs(x) > PULSE_SUPPORT_BINS] = 0.0
    return out


def noise_colouring_kernel(
    bandwidth_times_period: float = 0.5, window_sigma_bins: float = 2.0, half_length: int = 4
) -> np.ndarray:
    """FIR kernel ``k[j] = p(j) / sqrt(sum p(j)^2)``, ``j = -half_length..half_length``.

    White receiver noise passes the same ~499.2 MHz filter as the signal, so the noise in the CIR
    is correlated between neighbouring bins (correlation ~ p(1) ~ 0.6). Convolving unit-variance
    white noise with ``k`` keeps the per-bin variance at 1: ``sum k^2 = 1``.
    """
    j = np.arange(-half_length, half_length + 1, dtype=np.float64)
    k = pulse(j, bandwidth_times_period, window_sigma_bins)
    return k / np.sqrt(np.sum(k**2))
