"""Stage C: the SNR-to-confidence sigmoid that gates phase updates."""

from __future__ import annotations

import numpy as np

from . import _core
from .arguments import as_float, as_float_array


def confidence(snr_db, slope_per_db: float = 0.3, midpoint_db: float = 5.0) -> np.ndarray:
    """w = 1 / (1 + exp(-k (SNR_dB - SNR0))); the paper: k = 0.3 / dB, SNR0 = 5 dB.

    With the paper's gate w >= 0.7 a phase update needs an SNR of about 7.8 dB.
    """
    snr = np.ascontiguousarray(np.atleast_1d(as_float_array("snr_db", snr_db)))
    slope, midpoint = as_float("slope_per_db", slope_per_db), as_float("midpoint_db", midpoint_db)
    out = _core.confidence(snr.ravel(), slope, midpoint)
    return out.reshape(np.shape(snr_db)) if np.ndim(snr_db) else out[0]


__all__ = ["confidence"]
