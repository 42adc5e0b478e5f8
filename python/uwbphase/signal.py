"""Stage A (and the LOS reference of B): validated wrappers of the compiled kernels.

Python normalises inputs (contiguous arrays, dtype, shape, finiteness) and raises InputError
with expected vs actual; the Rust core does the work with the GIL released.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _core
from .arguments import as_float, as_int
from .errors import InputError


@dataclass(frozen=True)
class Detections:
    """CFAR candidates of one CIR, in increasing cell index (arrays of one length k)."""

    index: np.ndarray  # int64: cell of the upsampled CIR
    position_bins: np.ndarray  # float64: parabola-refined position, CIR samples
    value: np.ndarray  # complex128: the upsampled CIR at the cell
    amplitude: np.ndarray  # float64: |value| (smoothed magnitude when smoothing > 1)
    noise: np.ndarray  # float64: the CA-CFAR noise level at the cell
    snr_db: np.ndarray  # float64: 20 log10(amplitude / noise)


def _complex_array(x, name: str, ndim: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(x)
    if arr.ndim not in ndim:
        raise InputError(
            f"{name}: expected {' or '.join(f'{d}-D' for d in ndim)}, got shape {arr.shape}"
        )
    if not (np.issubdtype(arr.dtype, np.complexfloating) or np.issubdtype(arr.dtype, np.number)):
        raise InputError(f"{name}: expected a numeric (complex) array, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.complex128)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: holds non-finite values")
    return arr


def upsample(cir, factor: int = 4) -> np.ndarray:
    """Natural cubic spline upsampling of one CIR (m,) or of rows (n, m) -> (..., (m-1)*factor+1).

    Real and imaginary parts are interpolated independently through the knots 0..m-1 and
    evaluated on their span only (no extrapolation); equal to scipy's
    ``CubicSpline(bc_type="natural")`` to 1e-9 relative.
    """
    arr = _complex_array(cir, "cir", (1, 2))
    if arr.shape[-1] < 2:
        raise InputError(f"cir: expected at least 2 samples, got {arr.shape[-1]}")
    if not isinstance(factor, (int, np.integer)) or factor < 1:
        raise InputError(f"factor: expected an integer >= 1, got {factor!r}")
    return _core.upsample(arr, as_int("factor", factor))


def cfar_detect(
    upsampled,
    factor: int = 4,
    guard_bins: int = 1,
    reference_bins: int = 6,
    threshold: float = 1.7,
    smoothing: int = 1,
) -> Detections:
    """Every CA-CFAR candidate of one upsampled CIR (docs/architecture.md, "A. CA-CFAR")."""
    arr = _complex_array(upsampled, "upsampled", (1,))
    out = _core.cfar_detect(
        arr,
        as_int("factor", factor),
        as_int("guard_bins", guard_bins),
        as_int("reference_bins", reference_bins),
        as_float("threshold", threshold),
        as_int("smoothing", smoothing),
    )
    return Detections(**out)


def find_los(
    upsampled,
    factor: int = 4,
    fp_index: float = math.nan,
    before_bins: float = 2.0,
    after_bins: float = 4.0,
    relative_threshold: float = 0.5,
) -> tuple[int, float]:
    """(cell, position_bins) of the LOS peak: near fp_index if given, else the first strong peak."""
    arr = _complex_array(upsampled, "upsampled", (1,))
    return _core.find_los(
        arr,
        as_int("factor", factor),
        as_float("fp_index", fp_index),
        as_float("before_bins", before_bins),
        as_float("after_bins", after_bins),
        as_float("relative_threshold", relative_threshold),
    )


__all__ = ["Detections", "upsample", "cfar_detect", "find_los"]
