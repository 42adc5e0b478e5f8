"""Type stubs of the compiled core ``uwbphase._core`` (Rust, pyo3).

Contract: docs/architecture.md. Arrays are numpy and 1-D unless said; the functions borrow
contiguous inputs without copying (non-contiguous ones are copied) and release the GIL while
they work. Every invalid argument raises ``ValueError`` ("<name>: expected ..., got ...");
a wrong dtype or number of dimensions raises ``TypeError`` (or ``ValueError`` for the CIR
arguments, which accept two dtypes).
"""

from typing import Final, TypedDict

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
C128 = npt.NDArray[np.complex128]
I64 = npt.NDArray[np.int64]

#: Speed of light in air, m/s: 299_792_458 / 1.0003.
SPEED_OF_LIGHT_AIR_MPS: Final[float]

class CfarDetections(TypedDict):
    """Candidates of ``cfar_detect``, in increasing cell order (all arrays of length k)."""

    index: I64
    position_bins: F64
    value: C128
    amplitude: F64
    noise: F64
    snr_db: F64

class Particles(TypedDict):
    """Copies of the particle state (n particles, k channel slots)."""

    d: F64
    v: F64
    prev_d: F64  # shape (n, k), NaN where a slot has not been updated yet
    w: F64

#: names of the values ``Ranger.process`` returns, in order (the keys of ``BatchResult``)
CAPTURE_FIELDS: tuple[str, ...]

#: t_s, channel, los_position_bins, target_position_bins, detected, snr_db, coarse_distance_m,
#: phase_rad, dphi_rad, confidence, phase_used, distance_m, velocity_mps, std_m, ess, resampled
CaptureResult = tuple[float | bool, ...]

class BatchResult(TypedDict):
    """Output of ``Ranger.process_batch``: one entry per capture."""

    t_s: F64
    channel: npt.NDArray[np.uint8]
    los_position_bins: F64
    target_position_bins: F64
    detected: npt.NDArray[np.bool_]
    snr_db: F64
    coarse_distance_m: F64
    phase_rad: F64
    dphi_rad: F64
    confidence: F64
    phase_used: npt.NDArray[np.bool_]
    distance_m: F64
    velocity_mps: F64
    std_m: F64
    ess: F64
    resampled: npt.NDArray[np.bool_]

def float_repr(values: F64) -> list[str]:
    """``[repr(float(x)) for x in values]``, in Rust (the track CSV's float cells)."""

def upsample(cir: npt.NDArray[np.complex128] | npt.NDArray[np.complex64], factor: int) -> C128:
    """Natural cubic spline through the samples at 0..m-1, evaluated at k / factor.

    ``cir`` of shape (m,) or (n, m), m >= 2, finite; ``factor >= 1`` (1 returns the input).
    Returns shape ((m-1) factor + 1,) or (n, (m-1) factor + 1).
    """

def cfar_noise(magnitude: F64, guard_cells: int, reference_cells: int) -> F64:
    """Mean over [k-G-R, k-G-1] and [k+G+1, k+G+R], clipped; +inf where no cell exists."""

def cfar_detect(
    upsampled: C128,
    factor: int,
    guard_bins: int,
    reference_bins: int,
    threshold: float,
    smoothing: int,
) -> CfarDetections:
    """Local maxima of the (smoothed) magnitude above ``threshold`` x CA-CFAR noise."""

def find_los(
    upsampled: C128,
    factor: int,
    fp_index: float,
    before_bins: float,
    after_bins: float,
    relative_threshold: float,
) -> tuple[int, float]:
    """(cell, position_bins) of the LOS peak; ``fp_index`` NaN: first strong local maximum."""

def bistatic_path_m(
    distance_m: F64, tx_position_m: npt.ArrayLike, rx_position_m: npt.ArrayLike
) -> F64:
    """Mirror-image path L(d) = sqrt((2d - tx_x - rx_x)^2 + b^2); positions of length 3."""

def distance_from_path_m(
    path_m: F64, tx_position_m: npt.ArrayLike, rx_position_m: npt.ArrayLike
) -> F64:
    """Inverse d(L) = (tx_x + rx_x + sqrt(max(L^2 - b^2, 0))) / 2."""

def confidence(snr_db: F64, slope_per_db: float, midpoint_db: float) -> F64:
    """1 / (1 + exp(-slope (snr - midpoint))); NaN SNR gives NaN."""

def pf_predict(d: F64, v: F64, dt_s: float, eps_d: F64, eps_v: F64) -> tuple[F64, F64]:
    """(d + v dt + eps_d, v + eps_v); the noise is already scaled; ``dt_s >= 0``."""

def pf_log_likelihood_range(d: F64, z_m: F64, weights: F64, range_std_m: float, dof: float) -> F64:
    """log sum_k pi_k f(z_k - d; sigma), pi_k = weights_k / sum(weights) (log domain).

    ``f`` Student-t with ``dof`` degrees of freedom, ``dof = 0``: Gaussian (the paper). At most
    16 candidates; finite ``z_m``; ``weights`` finite, >= 0, positive sum; empty ``z_m``: zeros.
    """

def pf_log_likelihood_phase(
    d: F64,
    prev_d: F64,
    dphi_rad: float,
    wavelength_m: float,
    phase_std_rad: float,
    tx_position_m: npt.ArrayLike,
    rx_position_m: npt.ArrayLike,
) -> F64:
    """Wrapped Gaussian of dphi - dphi_pred, dphi_pred = -2 pi (L(d) - L(prev_d)) / lambda.

    0 where ``prev_d`` is NaN; ``dphi_rad`` NaN: zeros.
    """

def pf_normalize(log_w: F64) -> tuple[F64, float]:
    """(w, ESS): w = exp(log_w - logsumexp(log_w)), ESS = 1 / sum(w^2) in [1, n].

    Relative log weights below -700 give exactly 0. NaN, +inf or all -inf: ValueError.
    """

def pf_systematic_resample(w: F64, u0: float) -> I64:
    """Index of pointer j = first i with n cumsum(w)[i] - u0 > j (last if short).

    That is cumsum(w)[i] > (u0 + j) / n with the pointer scale moved onto the weights.
    """

class ParticleFilter:
    """Particle filter over (d, v) with per-channel-slot previous distance.

    Xoshiro256++ seeded from ``seed`` (0 <= seed < 2**64): the same seed and call sequence
    give bit-identical particles with the same build.
    """

    def __init__(
        self,
        n_particles: int,
        wavelengths_m: list[float],
        tx_position_m: npt.ArrayLike,
        rx_position_m: npt.ArrayLike,
        *,
        range_std_m: float,
        phase_std_rad: float,
        process_std_m: float,
        process_std_mps: float,
        init_std_m: float,
        init_std_mps: float,
        ess_threshold: float,
        process_noise_ref_dt_s: float,
        range_dof: float,
        offset_std_m: float,
        seed: int,
    ) -> None: ...
    def initialize(self, distance_m: float, velocity_mps: float = 0.0) -> None:
        """d ~ N(distance, init_std_m^2), v ~ N(velocity, init_std_mps^2), equal weights."""
    def predict(self, dt_s: float) -> None:
        """Constant-velocity step with noise scaled by sqrt(dt / process_noise_ref_dt_s),
        then (offset_std_m > 0) the same offset delta added to d and every prev_d."""
    def update(
        self,
        slot: int,
        ranges_m: float | F64,
        dphi_rad: float,
        range_weights: F64 | None = None,
    ) -> float:
        """Weight by the range term and the phase change; returns the ESS.

        ``ranges_m``: one range (NaN: no range term) or up to 16 candidates (empty: none),
        mixed with ``range_weights`` (None: equal); ``dphi_rad`` NaN: no phase term.
        """
    def resample_if_needed(self) -> bool:
        """Systematic resampling when ESS < ess_threshold * n; returns whether it did."""
    def estimate(self) -> tuple[float, float, float]:
        """(mean_d_m, mean_v_mps, std_d_m) of the weighted particles (NaN before init)."""
    @property
    def ess(self) -> float:
        """Current effective sample size (NaN before ``initialize``)."""
    @property
    def initialized(self) -> bool: ...
    def particles(self) -> Particles: ...

class Ranger:
    """Stages A-D over captures of several channels (state per channel; one filter)."""

    def __init__(
        self,
        channels: list[int],
        center_frequencies_hz: list[float],
        tx_position_m: npt.ArrayLike,
        rx_position_m: npt.ArrayLike,
        cir_sample_period_s: float,
        stages: str,
        *,
        upsample_factor: int,
        cfar_guard_bins: int,
        cfar_reference_bins: int,
        cfar_threshold: float,
        cfar_smoothing: int,
        los_before_bins: float,
        los_after_bins: float,
        los_relative_threshold: float,
        los_exclusion_bins: float,
        max_distance_m: float,
        confidence_slope_per_db: list[float],
        confidence_midpoint_db: list[float],
        confidence_threshold: float,
        n_particles: int,
        range_std_m: float,
        phase_std_rad: float,
        process_std_m: float,
        process_std_mps: float,
        init_std_m: float,
        init_std_mps: float,
        ess_threshold: float,
        process_noise_ref_dt_s: float,
        range_dof: float,
        range_candidates: int,
        offset_std_m: float,
        init_window_s: float,
        phase_association_gate_m: float,
        phase_continuity_bins: float,
        seed: int,
    ) -> None:
        """``stages`` one of "A", "AD", "ABD", "ABCD"; ``max_distance_m`` NaN: no limit;
        ``range_candidates`` in [1, 16]; ``phase_continuity_bins`` inf: off."""
    def process(
        self,
        cir: npt.NDArray[np.complex64] | npt.NDArray[np.complex128],
        fp_index: float,
        channel: int,
        t_s: float,
    ) -> CaptureResult:
        """One capture (``fp_index`` NaN: search the LOS without it); its values in
        ``CAPTURE_FIELDS`` order."""
    def process_batch(
        self,
        cir: npt.NDArray[np.complex64] | npt.NDArray[np.complex128],
        fp_index: F64,
        channel: npt.NDArray[np.uint8],
        t_s: F64,
    ) -> BatchResult:
        """n captures (``cir`` of shape (n, m)) in Rust with the GIL released.

        Channels not in ``channels``, non-finite times or (with a filter) decreasing times
        raise ValueError before any capture is processed.
        """

# ---------------------------------------------------------------------------------------------
# Wire format v1 (rust/wire/, rust/py/wire.rs; docs/wire-format.md)
# ---------------------------------------------------------------------------------------------

from typing import Any  # noqa: E402  (kept with the section it serves)

WIRE_MAX_FRAME_LEN: int

class WireDecoder:
    """Streaming decoder of wire format v1: stream bytes or datagrams in, captures out.

    ``feed``, ``feed_datagram`` and ``finish`` return ``(columns, events)``: columns is a dict
    of equal-length arrays (``seq``, ``device_id``, ``channel``, ``flags``, ``sample_format``,
    ``rx_timestamp``, ``t_s``, ``fp_index``, ``first_path_index``, ``window_start``,
    ``n_samples``, ``preamble_symbols``, ``arrival_s``, ``offsets``) plus ``samples``, the
    complex64 samples of every capture back to back (capture k's are
    ``samples[offsets[k] : offsets[k] + n_samples[k]]``); events is a list of dicts with a
    ``kind`` of "hello", "status", "log_header" or "version".
    """

    def __init__(self) -> None: ...
    def feed(
        self, data: bytes, arrival_s: float = ...
    ) -> tuple[dict[str, npt.NDArray[Any]], list[dict[str, Any]]]:
        """Stream bytes (COBS frames ended by 0x00) that arrived at host time ``arrival_s``."""
    def feed_datagram(
        self, data: bytes, arrival_s: float = ...
    ) -> tuple[dict[str, npt.NDArray[Any]], list[dict[str, Any]]]:
        """One datagram: one unencoded frame."""
    def finish(self) -> tuple[dict[str, npt.NDArray[Any]], list[dict[str, Any]]]:
        """The stream ended: its unterminated tail decoded or counted as truncated."""
    def counters(self) -> dict[str, int]:
        """Every fault kind and what was delivered, by name (docs/wire-format.md)."""
    @property
    def pending_bytes(self) -> int: ...
    def decode_passes(self, data: bytes, repeat: int) -> int:
        """Decodes ``data`` ``repeat`` times (fresh decoder each); frames per pass (bench)."""

def wire_encode_capture(
    seq: int,
    samples: npt.NDArray[np.complex64],
    *,
    device_id: int,
    channel: int,
    sample_format: int,
    flags: int,
    rx_timestamp: int,
    first_path_index: int,
    window_start: int,
    preamble_symbols: int,
) -> bytes:
    """One capture frame, unencoded; integer formats take integer-valued samples in range."""

def wire_encode_hello(seq: int, device_id: int, chip_id: int, firmware: str) -> bytes: ...
def wire_encode_status(
    seq: int, device_id: int, captures_read: int, captures_dropped: int, rx_errors: int
) -> bytes: ...
def wire_encode_log_header(seq: int, json: str) -> bytes: ...
def wire_cobs_encode(frame: bytes) -> bytes:
    """COBS encoding of ``frame`` followed by the 0x00 delimiter."""
