"""Type stubs of the compiled core ``uwbphase._core`` (Rust, pyo3).

Contract: docs/architecture.md. Arrays are numpy and 1-D unless said; the functions borrow
contiguous inputs without copying (non-contiguous ones are copied) and release the GIL while
they work. Every invalid argument raises ``uwbphase.errors.InputError`` (a ValueError;
"<name>: expected ..., got ..."); a wrong dtype or number of dimensions of an array argument
raises ``TypeError`` (or InputError for the CIR arguments, which accept two dtypes).

Checked against the binary by ``python -m mypy.stubtest uwbphase._core`` (``make check``).
The kernels exported only for the tests live in the private ``uwbphase._core._testing``.
The names with a leading underscore exist only here, for typing.
"""

from collections.abc import Mapping
from typing import Any, Final, TypedDict, final

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_C128 = npt.NDArray[np.complex128]
_I64 = npt.NDArray[np.int64]

__all__ = [
    "CAPTURE_FIELDS",
    "LiveReader",
    "RANGER_PARAMS",
    "ParticleFilter",
    "Ranger",
    "SPEED_OF_LIGHT_AIR_MPS",
    "WIRE_MAX_FRAME_LEN",
    "WireDecoder",
    "available_isas",
    "cfar_detect",
    "confidence",
    "find_los",
    "float_repr",
    "isa",
    "upsample",
    "wire_cobs_encode",
    "wire_encode_capture",
    "wire_encode_hello",
    "wire_encode_log_header",
    "wire_encode_status",
]

#: Speed of light in air, m/s: 299_792_458 / 1.0003.
SPEED_OF_LIGHT_AIR_MPS: Final[float]

class _CfarDetections(TypedDict):
    """Candidates of ``cfar_detect``, in increasing cell order (all arrays of length k)."""

    index: _I64
    position_bins: _F64
    value: _C128
    amplitude: _F64
    noise: _F64
    snr_db: _F64

class _Particles(TypedDict):
    """Copies of the particle state (n particles, k channel slots)."""

    d: _F64
    v: _F64
    prev_d: _F64  # shape (n, k), NaN where a slot has not been updated yet
    w: _F64

#: names of the values ``Ranger.process`` returns, in order (the keys of ``_BatchResult``)
CAPTURE_FIELDS: tuple[str, ...]
#: every key of the ``params`` dict of :class:`Ranger` (rust/py/ranger_params.rs)
RANGER_PARAMS: tuple[str, ...]

#: t_s, channel, los_position_bins, target_position_bins, detected, snr_db, coarse_distance_m,
#: phase_rad, dphi_rad, confidence, phase_used, distance_m, velocity_mps, std_m, ess, resampled
_CaptureResult = tuple[float | bool, ...]

class _BatchResult(TypedDict):
    """Output of ``Ranger.process_batch``: one entry per capture."""

    t_s: _F64
    channel: npt.NDArray[np.uint8]
    los_position_bins: _F64
    target_position_bins: _F64
    detected: npt.NDArray[np.bool_]
    snr_db: _F64
    coarse_distance_m: _F64
    phase_rad: _F64
    dphi_rad: _F64
    confidence: _F64
    phase_used: npt.NDArray[np.bool_]
    distance_m: _F64
    velocity_mps: _F64
    std_m: _F64
    ess: _F64
    resampled: npt.NDArray[np.bool_]

def isa() -> str:
    """The hot loops' instruction-set path in this process: "baseline", "avx2" or "avx512"
    (the best the CPU has, or UWBPHASE_ISA's; InputError if it names one this CPU lacks)."""

def available_isas() -> list[str]:
    """The instruction-set paths this CPU can run, most portable first."""

def float_repr(values: _F64) -> list[str]:
    """``[repr(float(x)) for x in values]``, in Rust (the track CSV's float cells)."""

def upsample(cir: npt.NDArray[np.complex128] | npt.NDArray[np.complex64], factor: int) -> _C128:
    """Natural cubic spline through the samples at 0..m-1, evaluated at k / factor.

    ``cir`` of shape (m,) or (n, m), m >= 2, finite; ``factor >= 1`` (1 returns the input).
    Returns shape ((m-1) factor + 1,) or (n, (m-1) factor + 1).
    """

def cfar_detect(
    upsampled: _C128,
    factor: int,
    guard_bins: int,
    reference_bins: int,
    threshold: float,
    smoothing: int,
) -> _CfarDetections:
    """Local maxima of the (smoothed) magnitude above ``threshold`` x CA-CFAR noise."""

def find_los(
    upsampled: _C128,
    factor: int,
    fp_index: float,
    before_bins: float,
    after_bins: float,
    relative_threshold: float,
) -> tuple[int, float]:
    """(cell, position_bins) of the LOS peak; ``fp_index`` NaN: first strong local maximum."""

def confidence(snr_db: _F64, slope_per_db: float, midpoint_db: float) -> _F64:
    """1 / (1 + exp(-slope (snr - midpoint))); NaN SNR gives NaN."""

@final
class ParticleFilter:
    """Particle filter over (d, v) with per-channel-slot previous distance.

    Xoshiro256++ seeded from ``seed`` (0 <= seed < 2**64): the same seed and call sequence
    give bit-identical particles with the same build.
    """

    def __new__(
        cls,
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
    ) -> ParticleFilter: ...
    def initialize(self, distance_m: float, velocity_mps: float = 0.0) -> None:
        """d ~ N(distance, init_std_m^2), v ~ N(velocity, init_std_mps^2), equal weights."""
    def predict(self, dt_s: float) -> None:
        """Constant-velocity step with noise scaled by sqrt(dt / process_noise_ref_dt_s),
        then (offset_std_m > 0) the same offset delta added to d and every prev_d."""
    def update(
        self,
        slot: int,
        ranges_m: float | _F64,
        dphi_rad: float,
        range_weights: _F64 | None = None,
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
    def particles(self) -> _Particles: ...

@final
class Ranger:
    """Stages A-D over captures of several channels (state per channel; one filter)."""

    def __new__(
        cls,
        channels: list[int],
        center_frequencies_hz: list[float],
        tx_position_m: npt.ArrayLike,
        rx_position_m: npt.ArrayLike,
        cir_sample_period_s: float,
        stages: str,
        params: Mapping[str, float | int | bool | list[float]],
        *,
        seed: int,
    ) -> Ranger:
        """``stages`` one of "A", "AD", "ABD", "ABCD"; ``max_distance_m`` NaN: no limit;
        ``range_candidates`` in [1, 16]; ``phase_continuity_bins`` inf: off;
        ``target_normal`` the target plane's normal (radar frame, finite, non-zero; None: +x)."""
    def process(
        self,
        cir: npt.NDArray[np.complex64] | npt.NDArray[np.complex128],
        fp_index: float,
        channel: int,
        t_s: float,
    ) -> _CaptureResult:
        """One capture (``fp_index`` NaN: search the LOS without it); its values in
        ``CAPTURE_FIELDS`` order."""
    def process_batch(
        self,
        cir: npt.NDArray[np.complex64] | npt.NDArray[np.complex128],
        fp_index: _F64,
        channel: npt.NDArray[np.uint8],
        t_s: _F64,
    ) -> _BatchResult:
        """n captures (``cir`` of shape (n, m)) in Rust with the GIL released.

        Channels not in ``channels``, non-finite times or (with a filter) decreasing times
        raise ValueError before any capture is processed.
        """

# ---------------------------------------------------------------------------------------------
# Wire format v1 (rust/wire/, rust/py/wire.rs; docs/wire-format.md)
# ---------------------------------------------------------------------------------------------

WIRE_MAX_FRAME_LEN: int

@final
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
    def feed_captures(
        self, data: bytes, arrival_s: float = ...
    ) -> tuple[list[tuple[Any, ...]], list[dict[str, Any]]]:
        """Like ``feed``, but a tuple per capture in ``uwbphase.sources.Capture``'s field order
        (``cir`` a complex64 array of its own) instead of columns."""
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

@final
class LiveReader:
    """A live byte stream's reader thread (POSIX: rust/live/), its trackers (one per device id,
    copies of ``ranger``) and compiled sinks (python/uwbphase/live/compiled.py).

    ``take`` returns ``(estimates, captures, events, bytes, link, sent)``: a tuple per estimate
    (``CAPTURE_FIELDS``, stages, device id, arrival time), the captures' tuples (when
    ``keep_cir``) or None, event dicts as ``WireDecoder``'s, the stream's bytes (when
    ``keep_bytes``), the link ("open", "lost", "stopped") and the host time each estimate left
    the compiled sinks (None without any).
    """

    def __new__(
        cls,
        ranger: Ranger,
        stages: str,
        *,
        queue_size: int,
        keep_bytes: bool,
        keep_cir: bool,
    ) -> LiveReader: ...
    def attach(self, fd: int) -> None:
        """Starts reading (a duplicate of) ``fd``; the decoder goes on from the last link."""
    def record_to(self, fd: int, header_prefix: str, at_boundary: bool) -> None:
        """The capture log on (a duplicate of) ``fd``, appended to as the bytes are read."""
    def mark_log(self) -> None:
        """Marks the host time in the capture log (after a reconnect)."""
    @property
    def record_error(self) -> int | None: ...
    def stop_recording(self) -> None: ...
    def add_sink(self, kind: str, fd: int, columns: list[str]) -> int:
        """A compiled sink: "csv" (a row per estimate) or "udp" (a JSON datagram each)."""
    def sink_errors(self) -> list[tuple[int, int]]:
        """(sink index, errno) of each failure since the last call."""
    def close_sinks(self) -> None: ...
    def take(
        self, timeout_s: float, gather_s: float = ...
    ) -> tuple[
        list[tuple[Any, ...]],
        list[tuple[Any, ...]] | None,
        list[dict[str, Any]],
        bytes,
        str,
        list[float] | None,
    ]: ...
    def stop(self) -> None:
        """Stops the reader thread (within 50 ms); what it queued is still taken."""
    def counters(self) -> dict[str, int]: ...
    @property
    def dropped(self) -> int: ...
    @property
    def queue_len(self) -> int: ...
    @property
    def rejected(self) -> int: ...
    @property
    def keep_cir(self) -> bool: ...
    @keep_cir.setter
    def keep_cir(self, keep: bool) -> None: ...
    @property
    def devices(self) -> list[int]: ...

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
