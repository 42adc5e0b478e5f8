"""The ranging pipeline: a streaming Ranger for real time, and track() over a whole recording.

Both run the same compiled per-capture step (rust/pipeline.rs): A (upsample, CFAR, highest-SNR
reflection, bistatic geometry), B (LOS-referenced phase, differenced per channel), C (SNR
sigmoid gating of the phase term) and D (particle filter across interleaved channels).
``track`` streams a recording chunk by chunk through one Ranger, so for the same seed it
gives exactly what feeding the captures one at a time to ``Ranger.process`` gives.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import _core
from .arguments import as_int
from .channels import _channel_number, select_channels
from .config import STAGES, PipelineConfig
from .errors import ConcurrentUseError, InputError, RecordingFormatError
from .io import Recording, RecordingReader, open_recording
from .io.recording import _check_header

#: the core's per-capture outputs, in the order they are written to a track CSV
TRACK_COLUMNS = (
    "t_s",
    "distance_m",
    "velocity_mps",
    "channel",
    "coarse_distance_m",
    "std_m",
    "snr_db",
    "confidence",
    "detected",
    "phase_used",
    "dphi_rad",
    "los_position_bins",
    "target_position_bins",
    "state",
)


class TrackState(IntEnum):
    """Health of the track after a capture (the ``state`` field and column)."""

    ACQUIRING = 0  #: no estimate: collecting captures for a fit (the first, or after a loss)
    TRACKING = 1  #: following a reflection that keeps being detected
    COASTING = 2  #: no usable measurement for a moment: the estimate is a prediction
    #: the capture at which the reflection was declared lost (or time jumped): no estimate;
    #: the next captures are acquiring until re-acquired (lost, acquiring, tracking)
    LOST = 3


ProgressCallback = Callable[[int, int], None]


def _resolve_seed(seed: int | None) -> int:
    """A seed makes a run exactly repeatable; None draws one from the OS (reported in Track)."""
    if seed is None:
        return int(np.random.SeedSequence().entropy % (2**63))
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected an integer >= 0 or None, got {seed!r}")
    return int(seed)


class Estimate(NamedTuple):
    """The pipeline's output for one capture; NaN where a value does not exist.

    A named tuple (immutable, cheap to build at 125 captures/s), fields in the core's order
    (``_core.CAPTURE_FIELDS``) and then ``stages``; ``est._asdict()`` gives a dict.
    """

    t_s: float
    channel: int
    los_position_bins: float
    target_position_bins: float
    detected: bool
    snr_db: float
    coarse_distance_m: float
    phase_rad: float
    dphi_rad: float
    confidence: float
    phase_used: bool
    distance_m: float
    velocity_mps: float
    std_m: float
    ess: float
    resampled: bool
    #: track state: 0 acquiring, 1 tracking, 2 coasting, 3 lost (:class:`TrackState`)
    state: int
    stages: str

    @property
    def contributed(self) -> str:
        """Stages that shaped this estimate: A (coarse range), B (phase), C (gate), D (filter)."""
        out = "A" if math.isfinite(self.coarse_distance_m) else ""
        if self.phase_used:
            out += "B"
        if "C" in self.stages:
            out += "C"
        if "D" in self.stages and math.isfinite(self.distance_m):
            out += "D"
        return out


class Ranger:
    """Streaming ranger: one capture in, the current estimate out (real-time use).

    A Ranger holds the filter state of one capture stream: use it from one thread at a time.
    A call made while another thread is inside ``process``/``process_batch`` raises
    :class:`~uwbphase.errors.ConcurrentUseError` (the state is left as the running call
    leaves it). Separate streams, separate Rangers.

    >>> ranger = Ranger({5: 6489.6e6, 9: 7987.2e6}, tx, rx, 1.0016e-9)      # doctest: +SKIP
    >>> est = ranger.process(cir, fp_index, channel=5, t_s=0.008)            # doctest: +SKIP
    """

    def __init__(
        self,
        channels: Mapping[int, float],
        tx_position_m,
        rx_position_m,
        cir_sample_period_s: float,
        config: PipelineConfig | None = None,
        *,
        stages: str | None = None,
        seed: int | None = 0,
        target_normal=None,
    ) -> None:
        self.config = config or PipelineConfig()
        self.stages = stages or self.config.stages
        if self.stages not in STAGES:
            raise InputError(f"stages: expected one of {', '.join(STAGES)}, got {self.stages!r}")
        if not isinstance(channels, Mapping) or not channels:
            raise InputError(
                f"channels: expected a mapping channel -> center_frequency_hz, got {channels!r}"
            )
        self.channels = {_channel_number(c): float(f) for c, f in channels.items()}
        numbers = list(self.channels)
        self.seed = _resolve_seed(seed)
        tx = np.ascontiguousarray(tx_position_m, dtype=np.float64)
        rx = np.ascontiguousarray(rx_position_m, dtype=np.float64)
        if tx.shape != (3,) or rx.shape != (3,):
            raise InputError(f"tx/rx positions: expected shape (3,), got {tx.shape}, {rx.shape}")
        # the target plane's normal: the config's [radar] target_normal when it names one (the
        # user's statement for this run wins), else ``target_normal`` (a recording's attribute),
        # else +x (the core checks that it is finite and non-zero)
        if target_normal is not None:
            try:
                target_normal = np.asarray(target_normal, dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(
                    f"target_normal: expected 3 numbers, got {target_normal!r}"
                ) from None
            if target_normal.shape != (3,):
                raise InputError(f"target_normal: expected shape (3,), got {target_normal.shape}")
        self.target_normal = self.config.radar.target_normal_for(target_normal)
        kwargs = self.config.core_kwargs(numbers)
        kwargs["target_normal"] = list(self.target_normal)
        try:
            # the recording format's physical bounds (|coordinates| <= 100 m, a CIR sample
            # period of 0.05-20 ns): beyond them the core's coarse ranges are all infinite
            _check_header("Ranger", cir_sample_period_s, tx, rx)
        except RecordingFormatError as e:
            raise InputError(str(e)) from None
        try:
            self._core = _core.Ranger(
                numbers,
                [self.channels[c] for c in numbers],
                tx,
                rx,
                float(cir_sample_period_s),
                self.stages,
                kwargs,
                seed=self.seed,
            )
        except ValueError as e:
            # the core's checks (frequencies, sample period, finite positions) as InputError
            raise InputError(f"Ranger: {e}") from None

    @classmethod
    def for_recording(
        cls,
        recording,
        config: PipelineConfig | None = None,
        *,
        stages: str | None = None,
        channels: Sequence[int] | None = None,
        seed: int | None = 0,
    ) -> Ranger:
        """A Ranger set up with a recording's (or RecordingReader's) radar geometry: antenna
        positions and, unless the config's ``[radar] target_normal`` names one, the recording's
        ``target_normal`` (+x without either)."""
        return cls(
            select_channels(recording, channels),
            recording.tx_position_m,
            recording.rx_position_m,
            recording.cir_sample_period_s,
            config,
            stages=stages,
            seed=seed,
            target_normal=getattr(recording, "target_normal", None),
        )

    def process(self, cir, fp_index: float, channel: int, t_s: float) -> Estimate:
        """Run one capture through the pipeline and return the current estimate.

        The core checks the CIR (1-D, >= 2 finite samples), the time and the channel; its
        errors are raised as InputError.
        """
        if type(channel) is not int:  # (fast paths: an exact int, a numpy integer)
            channel = int(channel) if isinstance(channel, np.integer) else _channel_number(channel)
        if channel not in self.channels:
            raise InputError(f"channel {channel} is not one of {sorted(self.channels)}")
        try:
            if not (type(cir) is np.ndarray and cir.dtype in _CIR_DTYPES):
                cir = np.asarray(cir, dtype=np.complex128)
            out = self._core.process(cir, float(fp_index), channel, float(t_s))
        except (ValueError, TypeError) as e:
            raise InputError(f"Ranger.process: {e}") from None
        except RuntimeError as e:
            raise _concurrent_use(e) from None
        return Estimate(*out, self.stages)

    def process_batch(self, cir, fp_index, channel, t_s) -> dict[str, np.ndarray]:
        """Many captures in one call (GIL released); continues the streaming state.

        The CIRs keep their precision (complex64 or complex128, as ``process`` takes them).
        """
        cir = np.asarray(cir)
        if cir.dtype not in _CIR_DTYPES:
            if cir.dtype.kind not in "biufc":
                raise InputError(f"cir: expected a complex array, got dtype {cir.dtype}")
            cir = cir.astype(np.complex128)
        n = cir.shape[0] if cir.ndim == 2 else -1
        if cir.ndim != 2 or cir.shape[1] < 2:
            raise InputError(f"cir: expected shape (n, m >= 2), got {cir.shape}")
        fp = np.ascontiguousarray(fp_index, dtype=np.float64)
        channel = np.asarray(channel)
        unknown = sorted(set(np.unique(channel).tolist()) - set(self.channels))
        if unknown:
            # (before the uint8 cast, which would wrap 261 onto channel 5)
            raise InputError(f"channels {unknown} are not among {sorted(self.channels)}")
        ch = np.ascontiguousarray(channel, dtype=np.uint8)
        t = np.ascontiguousarray(t_s, dtype=np.float64)
        if fp.shape != (n,) or ch.shape != (n,) or t.shape != (n,):
            raise InputError(
                f"fp_index, channel and t_s must have shape ({n},), "
                f"got {fp.shape}, {ch.shape}, {t.shape}"
            )
        try:
            return self._core.process_batch(cir, fp, ch, t)
        except RuntimeError as e:
            raise _concurrent_use(e) from None


def _concurrent_use(exc: RuntimeError) -> Exception:
    """pyo3's "Already borrowed" (a second thread entered a Ranger that is running, with the
    GIL released) as a ConcurrentUseError; any other RuntimeError unchanged."""
    if "borrow" not in str(exc).lower():
        return exc
    return ConcurrentUseError(
        "Ranger: used by two threads at once; a Ranger holds the state of one capture stream "
        "and is not shared between threads (give each thread its own Ranger)"
    )


_CIR_DTYPES = (np.dtype(np.complex64), np.dtype(np.complex128))


@dataclass(frozen=True)
class Track:
    """A distance track: one row per processed capture."""

    t_s: np.ndarray
    distance_m: np.ndarray
    velocity_mps: np.ndarray
    channel: np.ndarray
    coarse_distance_m: np.ndarray
    snr_db: np.ndarray
    confidence: np.ndarray
    phase_used: np.ndarray
    detected: np.ndarray
    std_m: np.ndarray
    dphi_rad: np.ndarray
    los_position_bins: np.ndarray
    target_position_bins: np.ndarray
    state: np.ndarray
    stages: str
    method: str = "pipeline"
    seed: int | None = None
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t_s.size)

    def columns(self) -> dict[str, np.ndarray]:
        """Columns in CSV order: t_s, distance_m, velocity_mps first (spec), then the rest."""
        return {name: getattr(self, name) for name in TRACK_COLUMNS}


def _iter_chunks(source, chunk_size: int) -> Iterator[tuple[np.ndarray, ...]]:
    if isinstance(source, Recording):
        for start in range(0, source.n_captures, chunk_size):
            sl = slice(start, start + chunk_size)
            yield source.t_s[sl], source.channel[sl], source.cir[sl], source.fp_index[sl]
    else:
        for chunk in source.iter_chunks(chunk_size):
            yield chunk.t_s, chunk.channel, chunk.cir, chunk.fp_index


def track(
    source: Recording | RecordingReader | str | os.PathLike,
    config: PipelineConfig | None = None,
    *,
    stages: str | None = None,
    method: str = "pipeline",
    channels: Sequence[int] | None = None,
    seed: int | None = 0,
    progress: ProgressCallback | None = None,
    chunk_size: int = 4096,
) -> Track:
    """Run the pipeline (or the Giurea et al. baseline) over a recording.

    ``source`` is a Recording, an open RecordingReader or a path to a recording file (files are
    streamed chunk by chunk, so memory does not grow with the recording's length). Captures of
    unselected channels are skipped.
    ``progress(done, total)`` is called after each chunk.
    """
    cfg = config or PipelineConfig()
    if as_int("chunk_size", chunk_size) < 1:
        raise InputError(f"chunk_size: expected an integer >= 1, got {chunk_size!r}")
    if method not in ("pipeline", "giurea"):
        raise InputError(f"method: expected 'pipeline' or 'giurea', got {method!r}")
    if isinstance(source, Recording):
        # an in-memory recording gets the reader's checks (shapes, dtypes, channels, fp_index)
        source.validate("<recording>")
    if isinstance(source, (Recording, RecordingReader)):
        return _track(source, cfg, stages, method, channels, seed, progress, chunk_size)
    with open_recording(Path(source)) as reader:
        return _track(reader, cfg, stages, method, channels, seed, progress, chunk_size)


def _track(source, cfg, stages, method, channels, seed, progress, chunk_size) -> Track:
    """track() on an open source: a Recording or a RecordingReader (metadata and chunks)."""
    if method == "giurea":
        from .extras import require

        require("eval", "track(method='giurea')")
        from .baselines.giurea import GiureaDetector

        engine = GiureaDetector.for_recording(source, cfg, channels=channels)
        used_stages, used_seed = "A", None
    else:
        engine = Ranger.for_recording(source, cfg, stages=stages, channels=channels, seed=seed)
        used_stages, used_seed = engine.stages, engine.seed
    selected = np.array(sorted(engine.channels), dtype=np.uint8)
    total = int(source.n_captures)
    done = 0
    parts: list[dict[str, np.ndarray]] = []
    for t, ch, cir, fp in _iter_chunks(source, chunk_size):
        keep = np.isin(ch, selected)
        if keep.any():
            parts.append(engine.process_batch(cir[keep], fp[keep], ch[keep], t[keep]))
        done += t.size
        if progress is not None:
            progress(done, total)
    cols = {
        name: (np.concatenate([p[name] for p in parts]) if parts else np.zeros(0))
        for name in TRACK_COLUMNS
    }
    cols["channel"] = cols["channel"].astype(np.uint8)
    cols["detected"] = cols["detected"].astype(bool)
    cols["phase_used"] = cols["phase_used"].astype(bool)
    cols["state"] = cols["state"].astype(np.uint8)
    return Track(
        **cols,
        stages=used_stages,
        method=method,
        seed=used_seed,
        meta={"channels": [int(c) for c in selected]},
    )


__all__ = ["Estimate", "Ranger", "Track", "TrackState", "TRACK_COLUMNS", "track"]
