"""Recording format v1: one HDF5 file of CIR captures, radar geometry and optional ground truth.

The format is specified in ``docs/recording-format.md``. This module holds the in-memory
:class:`Recording`, the writer, the in-memory reader and a streaming reader that loads CIR rows
chunk by chunk. Every malformed file raises :class:`~uwbphase.errors.RecordingFormatError` with a
message ``"<file>: <what is wrong>"``.
"""

from __future__ import annotations

import contextlib
import math
import os
import stat
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..arguments import as_float, as_float_array
from ..errors import InputError, RecordingFormatError
from .atomic import atomic_write_bytes, check_output_target

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "GroundTruth",
    "Recording",
    "CaptureChunk",
    "RecordingReader",
    "write_recording",
    "read_recording",
    "open_recording",
]

#: Value of the root attribute ``format``.
FORMAT_NAME = "uwbphase.recording"
#: The one version this module reads and writes.
FORMAT_VERSION = 1

_CAPTURES = ("t_s", "channel", "cir", "fp_index")
# Target size of one HDF5 chunk of /captures/cir and of one streamed read, bytes.
_CIR_CHUNK_BYTES = 1 << 20

# Physical bounds of a recording of a UWB radar of the DW1000/DW3000 family (and of any IEEE
# 802.15.4 HRP UWB receiver). Values beyond them are corrupt files, not unusual hardware; the
# bounds are wide so that a real device can never exceed them.
#: CIR sample period: DW1000/DW3000 sample at 2 x 499.2 MHz (1.0016 ns); any HRP UWB receiver's
#: CIR lies between 50 MHz and 20 GHz of sampling rate.
CIR_SAMPLE_PERIOD_RANGE_S = (5e-11, 2e-8)
#: Antenna coordinates: both antennas sit on the radar (the paper's rover: 0.19 m apart);
#: 100 m from the frame's origin is beyond any bistatic set-up this pipeline models.
MAX_ANTENNA_COORDINATE_M = 100.0
#: Carrier frequencies: HRP UWB channels span 499.2 MHz (channel 0) to 9984 MHz (channel 15).
CENTER_FREQUENCY_RANGE_HZ = (3e8, 1.2e10)
#: CIR window length: the DW1000/DW3000 accumulator holds at most 1016 (+ 512 STS) samples.
MAX_CIR_LENGTH = 16384
# Bytes one stored byte can decompress to: deflate's limit is 1032:1; LZF's is about 88:1; a
# filter we do not know gets deflate's. A dataset declaring more is a corrupt or hostile file.
_MAX_EXPANSION = {1: 1100, 32000: 100}
# Time between consecutive captures above which a gap is reported (capture rates are
# 100-1000 /s; in 1 s a walking target moves ~40 wavelengths).
_GAP_NOTE_S = 1.0


# ---------------------------------------------------------------------------------------------
# dtype normalisation of in-memory arrays (lossless casts only; anything else is left as is and
# reported by validate())


def _as_real(x: Any) -> np.ndarray:
    a = np.asarray(x)
    if a.dtype != np.float64 and (np.issubdtype(a.dtype, np.floating) or a.dtype.kind in "iub"):
        a = a.astype(np.float64)
    return a


def _as_channel(x: Any) -> np.ndarray:
    a = np.asarray(x)
    if a.dtype != np.uint8 and a.dtype.kind in "iu":
        if a.size == 0 or (int(a.min()) >= 0 and int(a.max()) <= 255):
            a = a.astype(np.uint8)
    return a


def _as_cir(x: Any) -> np.ndarray:
    a = np.asarray(x)
    if a.dtype != np.complex64 and (a.dtype.kind in "cfiu"):
        a = a.astype(np.complex64)
    return a


def _channel_table(channels: Any) -> dict[int, float]:
    """``{channel number: centre frequency}`` with integral channel numbers (5.7 is not 5)."""
    if not isinstance(channels, Mapping):
        raise InputError(
            f"Recording.channels: expected a mapping channel -> center_frequency_hz, "
            f"got {type(channels).__name__}"
        )
    out: dict[int, float] = {}
    for k, v in channels.items():
        integral = isinstance(k, (int, np.integer)) or (
            isinstance(k, (float, np.floating)) and float(k).is_integer()
        )
        if isinstance(k, (bool, np.bool_)) or not integral:
            raise InputError(f"Recording.channels: channel number {k!r} is not an integer")
        try:
            out[int(k)] = float(v)
        except (TypeError, ValueError):
            raise InputError(
                f"Recording.channels: channel {int(k)} has center frequency {v!r}, "
                "expected a number"
            ) from None
    return out


# ---------------------------------------------------------------------------------------------
# data classes


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """Motion-capture ground truth: target distance along +x on the captures' clock."""

    t_s: np.ndarray  # float64[g], non-decreasing
    distance_m: np.ndarray  # float64[g], NaN where the tracker lost the target

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _as_real(self.t_s))
        object.__setattr__(self, "distance_m", _as_real(self.distance_m))

    def distance_at(self, t_s: Any) -> np.ndarray:
        """Distance at ``t_s`` by linear interpolation, metres.

        NaN outside ``[t_s[0], t_s[-1]]`` and where an interpolation neighbour is NaN (a time
        that falls exactly on a sample uses that sample alone).
        """
        t = as_float_array("t_s", t_s)
        out = np.full(t.shape, np.nan)
        g = self.t_s.shape[0]
        if g == 0:
            return out
        knots, values = self.t_s, self.distance_m
        inside = (t >= knots[0]) & (t <= knots[-1])
        ti = t[inside]
        # i: last knot with knots[i] <= t, so knots[i] <= t < knots[i + 1] (or i = g - 1).
        i = np.clip(np.searchsorted(knots, ti, side="right") - 1, 0, g - 1)
        j = np.minimum(i + 1, g - 1)
        span = knots[j] - knots[i]
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(span > 0, (ti - knots[i]) / span, 0.0)
            # d(t) = d_i + w (d_{i+1} - d_i), w = (t - t_i) / (t_{i+1} - t_i)
            interp = values[i] + w * (values[j] - values[i])
        out[inside] = np.where(w == 0.0, values[i], interp)
        return out


@dataclass(frozen=True, eq=False)
class Recording:
    """CIR captures of a bistatic UWB radar, in time order, with their metadata (format v1)."""

    t_s: np.ndarray  # float64[n], non-decreasing
    channel: np.ndarray  # uint8[n]
    cir: np.ndarray  # complex64[n, m]
    fp_index: np.ndarray  # float64[n], hardware first-path index in samples, NaN unknown
    channels: dict[int, float]  # channel number -> center_frequency_hz
    cir_sample_period_s: float
    tx_position_m: np.ndarray  # float64[3], radar frame
    rx_position_m: np.ndarray  # float64[3], radar frame
    source: str = ""
    ground_truth: GroundTruth | None = None
    #: optional: the target plane's normal in the radar frame, float64[3] (None: not recorded;
    #: the pipeline then uses +x unless the config names one)
    target_normal: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "t_s", _as_real(self.t_s))
        set_(self, "channel", _as_channel(self.channel))
        set_(self, "cir", _as_cir(self.cir))
        set_(self, "fp_index", _as_real(self.fp_index))
        set_(self, "tx_position_m", _as_real(self.tx_position_m))
        set_(self, "rx_position_m", _as_real(self.rx_position_m))
        set_(self, "channels", _channel_table(self.channels))
        set_(self, "cir_sample_period_s", as_float("cir_sample_period_s", self.cir_sample_period_s))
        set_(self, "source", str(self.source))
        if self.target_normal is not None:
            set_(self, "target_normal", _as_real(self.target_normal))

    @property
    def n_captures(self) -> int:
        """Number of captures n."""
        return int(self.t_s.shape[0])

    @property
    def cir_length(self) -> int:
        """Samples per CIR window m."""
        return int(self.cir.shape[1]) if self.cir.ndim == 2 else 0

    @property
    def duration_s(self) -> float:
        """Time from the first to the last capture, s (0 for fewer than two captures)."""
        return float(self.t_s[-1] - self.t_s[0]) if self.t_s.shape[0] >= 2 else 0.0

    def select(self, mask_or_indices: Any) -> Recording:
        """The captures picked by a boolean mask of length n or by integer indices (in the given
        order); channels, geometry, source and ground truth are kept."""
        sel = np.asarray(mask_or_indices)
        if sel.dtype == bool:
            if sel.shape != (self.n_captures,):
                raise InputError(
                    f"boolean mask has shape {sel.shape}, expected ({self.n_captures},)"
                )
            sel = np.flatnonzero(sel)
        elif sel.dtype.kind not in "iu" and sel.size > 0:
            raise InputError(f"select() takes a boolean mask or integer indices, got {sel.dtype}")
        sel = sel.astype(np.intp).reshape(-1)
        n = self.n_captures
        if sel.size and (sel.min() < -n or sel.max() >= n):
            raise InputError(
                f"select(): indices must be in [-{n}, {n}), got {sel.min()}..{sel.max()}"
            )
        return Recording(
            t_s=self.t_s[sel],
            channel=self.channel[sel],
            cir=self.cir[sel],
            fp_index=self.fp_index[sel],
            channels=dict(self.channels),
            cir_sample_period_s=self.cir_sample_period_s,
            tx_position_m=self.tx_position_m.copy(),
            rx_position_m=self.rx_position_m.copy(),
            source=self.source,
            ground_truth=self.ground_truth,
            target_normal=self.target_normal,
        )

    def validate(self, name: str = "<recording>") -> None:
        """Run the reader's checks; raise ``RecordingFormatError(f"{name}: ...")`` on the first
        problem."""
        numbers = np.array(sorted(self.channels), dtype=np.int64)
        freqs = np.array([self.channels[k] for k in sorted(self.channels)], dtype=np.float64)
        if numbers.size and (numbers.min() < 0 or numbers.max() > 255):
            raise RecordingFormatError(f"{name}: channel numbers must be in 0..255")
        _check_header(name, self.cir_sample_period_s, self.tx_position_m, self.rx_position_m)
        _check_target_normal(name, self.target_normal)
        _check_channels(name, numbers.astype(np.uint8), freqs)
        _check_captures(
            name,
            self.t_s,
            self.channel,
            self.fp_index,
            self.cir.dtype,
            self.cir.shape,
            set(self.channels),
        )
        _check_cir_values(name, self.cir, 0)
        if self.ground_truth is not None:
            _check_ground_truth(name, self.ground_truth.t_s, self.ground_truth.distance_m)


@dataclass(frozen=True, eq=False)
class CaptureChunk:
    """Consecutive captures ``start .. start + k - 1`` of a recording."""

    start: int
    t_s: np.ndarray  # float64[k]
    channel: np.ndarray  # uint8[k]
    cir: np.ndarray  # complex64[k, m]
    fp_index: np.ndarray  # float64[k]


# ---------------------------------------------------------------------------------------------
# checks shared by Recording.validate and the readers


def _fail(name: str, what: str) -> RecordingFormatError:
    return RecordingFormatError(f"{name}: {what}")


def _check_header(name: str, period_s: Any, tx: np.ndarray, rx: np.ndarray) -> None:
    try:
        period = float(period_s)
    except (TypeError, ValueError):
        raise _fail(name, f"cir_sample_period_s is not a number ({period_s!r})") from None
    if not (math.isfinite(period) and period > 0.0):
        raise _fail(name, f"cir_sample_period_s must be positive and finite, got {period!r}")
    lo, hi = CIR_SAMPLE_PERIOD_RANGE_S
    if not lo <= period <= hi:
        raise _fail(
            name,
            f"cir_sample_period_s = {period!r} s is outside [{lo:g}, {hi:g}] s "
            "(DW1000/DW3000: 1.0016e-09 s)",
        )
    for label, pos in (("tx_position_m", tx), ("rx_position_m", rx)):
        if pos.shape != (3,):
            raise _fail(name, f"{label} has shape {pos.shape}, expected (3,)")
        if pos.dtype.kind != "f" or not np.all(np.isfinite(pos)):
            raise _fail(name, f"{label} must hold 3 finite numbers, got {pos.tolist()!r}")
        if np.any(np.abs(pos) > MAX_ANTENNA_COORDINATE_M):
            raise _fail(
                name,
                f"{label} = {pos.tolist()!r} is more than {MAX_ANTENNA_COORDINATE_M:g} m from "
                "the radar frame's origin",
            )


def _check_target_normal(name: str, normal: np.ndarray | None) -> None:
    """The optional ``target_normal`` attribute: 3 finite numbers, not all zero."""
    if normal is None:
        return
    if normal.shape != (3,) or normal.dtype.kind != "f" or not np.all(np.isfinite(normal)):
        raise _fail(name, f"target_normal must hold 3 finite numbers, got {normal.tolist()!r}")
    if not np.any(normal != 0.0):
        raise _fail(name, "target_normal must be a non-zero vector, got [0, 0, 0]")


def _check_dtype(name: str, label: str, dtype: np.dtype, expected: str) -> None:
    if dtype != np.dtype(expected):
        raise _fail(name, f"{label} has dtype {dtype}, expected {expected}")


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def _check_times(name: str, label: str, t: np.ndarray) -> None:
    bad = ~np.isfinite(t)
    if bad.any():
        raise _fail(name, f"{label} holds non-finite values (first at index {_first(bad)})")
    dec = np.diff(t) < 0
    if dec.any():
        raise _fail(
            name, f"{label} is not non-decreasing (first decrease at capture {_first(dec) + 1})"
        )


def _check_no_inf(name: str, label: str, x: np.ndarray, unit: str, nan_means: str) -> None:
    """Infinity is never valid in these fields; NaN is (it marks ``nan_means``)."""
    inf = np.isinf(x)
    if inf.any():
        raise _fail(
            name,
            f"{label} holds infinite values (first at {unit} {_first(inf)}); NaN marks {nan_means}",
        )


def _check_channels(name: str, numbers: np.ndarray, freqs: np.ndarray) -> None:
    _check_dtype(name, "/channels/number", numbers.dtype, "uint8")
    _check_dtype(name, "/channels/center_frequency_hz", freqs.dtype, "float64")
    if numbers.ndim != 1 or freqs.shape != numbers.shape:
        raise _fail(
            name,
            f"/channels/number has shape {numbers.shape} and "
            f"/channels/center_frequency_hz {freqs.shape}, expected equal 1-D",
        )
    if np.unique(numbers).size != numbers.size:
        raise _fail(name, f"/channels/number lists a channel twice: {numbers.tolist()}")
    bad = ~(np.isfinite(freqs) & (freqs > 0))
    if bad.any():
        i = _first(bad)
        raise _fail(
            name,
            f"channel {int(numbers[i])} has center frequency {float(freqs[i])!r} Hz, "
            "expected positive and finite",
        )
    lo, hi = CENTER_FREQUENCY_RANGE_HZ
    bad = (freqs < lo) | (freqs > hi)
    if bad.any():
        i = _first(bad)
        raise _fail(
            name,
            f"channel {int(numbers[i])} has center frequency {float(freqs[i])!r} Hz, outside "
            f"the UWB bands [{lo:g}, {hi:g}] Hz",
        )


def _check_captures(
    name: str,
    t: np.ndarray,
    channel: np.ndarray,
    fp: np.ndarray,
    cir_dtype: np.dtype,
    cir_shape: tuple[int, ...],
    known: set[int],
    *,
    accept_complex128: bool = False,
) -> None:
    _check_dtype(name, "/captures/t_s", t.dtype, "float64")
    _check_dtype(name, "/captures/channel", channel.dtype, "uint8")
    _check_dtype(name, "/captures/fp_index", fp.dtype, "float64")
    if cir_dtype != np.complex64 and not (accept_complex128 and cir_dtype == np.complex128):
        raise _fail(
            name, f"/captures/cir has dtype {cir_dtype}, expected complex64 (complex128 accepted)"
        )
    if t.ndim != 1:
        raise _fail(name, f"/captures/t_s has shape {t.shape}, expected 1-D")
    n = t.shape[0]
    for label, a in (("channel", channel), ("fp_index", fp)):
        if a.shape != (n,):
            raise _fail(
                name, f"/captures/{label} has shape {a.shape}, expected ({n},) like /captures/t_s"
            )
    if len(cir_shape) != 2 or cir_shape[0] != n:
        raise _fail(name, f"/captures/cir has shape {tuple(cir_shape)}, expected ({n}, m)")
    m = cir_shape[1]
    if m < 2:
        raise _fail(name, f"/captures/cir has {m} samples per capture, expected >= 2")
    if m > MAX_CIR_LENGTH:
        raise _fail(
            name,
            f"/captures/cir has {m} samples per capture, more than any UWB accumulator "
            f"({MAX_CIR_LENGTH})",
        )
    _check_times(name, "/captures/t_s", t)
    _check_no_inf(name, "/captures/fp_index", fp, "capture", "unknown")
    with np.errstate(invalid="ignore"):
        outside = (fp < 0) | (fp >= m)
    if outside.any():
        i = _first(outside)
        raise _fail(
            name,
            f"/captures/fp_index is {float(fp[i])!r} at capture {i}, outside the CIR window "
            f"[0, {m}); NaN marks unknown",
        )
    for ch in np.unique(channel).tolist():
        if ch not in known:
            raise _fail(
                name,
                f"channel {ch} appears in /captures/channel but has no center "
                "frequency in /channels",
            )


def _check_cir_values(name: str, cir: np.ndarray, start: int) -> None:
    if cir.size == 0:
        return
    finite = np.isfinite(cir)
    if not finite.all():
        row = _first(~finite.all(axis=1))
        raise _fail(name, f"/captures/cir holds non-finite values (first at capture {start + row})")


def _check_ground_truth(name: str, t: np.ndarray, d: np.ndarray) -> None:
    _check_dtype(name, "/ground_truth/t_s", t.dtype, "float64")
    _check_dtype(name, "/ground_truth/distance_m", d.dtype, "float64")
    if t.ndim != 1 or d.shape != t.shape:
        raise _fail(
            name,
            f"/ground_truth/t_s has shape {t.shape} and /ground_truth/distance_m "
            f"{d.shape}, expected equal 1-D",
        )
    _check_times(name, "/ground_truth/t_s", t)
    _check_no_inf(name, "/ground_truth/distance_m", d, "index", "lost")


# ---------------------------------------------------------------------------------------------
# writer


def _rows_per_chunk(m: int) -> int:
    return max(1, _CIR_CHUNK_BYTES // (8 * max(m, 1)))


def write_recording(
    path: str | os.PathLike[str],
    rec: Recording,
    *,
    compression: str | None = None,
    extra_datasets: Mapping[str, Any] | None = None,
) -> None:
    """Validate ``rec`` and write it as a v1 recording.

    The file is written to a temporary file in the same directory and moved into place with
    ``os.replace``: on any error no file (and no partial file) is left at ``path``.
    ``compression``: ``None`` (default, fastest, readable by any HDF5 library), ``"gzip"``
    (level 1, standard HDF5 deflate) or ``"lzf"`` (h5py's filter; fast, h5py-only), applied to
    ``/captures/cir``. ``extra_datasets``: arrays written under ``/extra/<name>`` (readers
    ignore them).
    """
    path = Path(path)
    if not isinstance(rec, Recording):
        raise InputError(f"{path}: expected a Recording to write, got {rec!r:.60}")
    check_output_target(path)
    rec.validate(str(path))
    if compression not in (None, "gzip", "lzf"):
        raise InputError(f"compression must be None, 'gzip' or 'lzf', got {compression!r}")
    extras = dict(extra_datasets or {})
    for key in extras:
        if not isinstance(key, str) or not key or key.startswith("/") or "//" in key:
            raise InputError(f"extra dataset name {key!r} must be a non-empty relative name")
    # The file is built in memory (HDF5 core driver, no backing store) and its bytes written by
    # the atomic writer: a full disk is one OutputError from our own write(), never a failure
    # inside libhdf5's close (which crashed on ENOSPC and left its temporary file behind).
    with h5py.File(f"{path}.{id(rec)}.mem", "w", driver="core", backing_store=False) as f:
        _write_contents(f, rec, compression, extras)
        f.flush()
        image = f.id.get_file_image()
    atomic_write_bytes(path, image)


def _write_contents(
    f: h5py.File, rec: Recording, compression: str | None, extras: dict[str, Any]
) -> None:
    f.attrs["format"] = FORMAT_NAME
    f.attrs["version"] = np.int64(FORMAT_VERSION)
    f.attrs["cir_sample_period_s"] = np.float64(rec.cir_sample_period_s)
    f.attrs["tx_position_m"] = rec.tx_position_m.astype(np.float64)
    f.attrs["rx_position_m"] = rec.rx_position_m.astype(np.float64)
    f.attrs["source"] = rec.source
    if rec.target_normal is not None:
        f.attrs["target_normal"] = rec.target_normal.astype(np.float64)
    cap = f.create_group("captures")
    cap.create_dataset("t_s", data=rec.t_s)
    cap.create_dataset("channel", data=rec.channel)
    cap.create_dataset("fp_index", data=rec.fp_index)
    n, m = rec.cir.shape
    kwargs: dict[str, Any] = {}
    if n > 0:
        kwargs["chunks"] = (min(n, _rows_per_chunk(m)), m)
        if compression == "gzip":
            kwargs.update(compression="gzip", compression_opts=1)
        elif compression == "lzf":
            kwargs.update(compression="lzf")
    cap.create_dataset("cir", data=np.ascontiguousarray(rec.cir, dtype=np.complex64), **kwargs)
    ch = f.create_group("channels")
    numbers = sorted(rec.channels)
    ch.create_dataset("number", data=np.array(numbers, dtype=np.uint8))
    ch.create_dataset(
        "center_frequency_hz", data=np.array([rec.channels[k] for k in numbers], dtype=np.float64)
    )
    if rec.ground_truth is not None:
        gt = f.create_group("ground_truth")
        gt.create_dataset("t_s", data=rec.ground_truth.t_s)
        gt.create_dataset("distance_m", data=rec.ground_truth.distance_m)
    if extras:
        ex = f.create_group("extra")
        for key, value in extras.items():
            ex.create_dataset(key, data=np.asarray(value))


# ---------------------------------------------------------------------------------------------
# readers


# Errors h5py raises on a damaged file (a soft-link loop: RuntimeError; a bad B-tree: OSError,
# KeyError; an undecodable type: TypeError, ValueError ...). All become RecordingFormatError.
_H5_ERRORS = (
    RuntimeError,
    KeyError,
    TypeError,
    OSError,
    ValueError,
    AttributeError,
    IndexError,
    OverflowError,
    SystemError,
)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:200] + ("..." if len(text) > 200 else "")


@contextlib.contextmanager
def _h5_guard(name: str, what: str) -> Iterator[None]:
    """h5py's exceptions inside the block as ``RecordingFormatError("<name>: <what> ...")``."""
    try:
        yield
    except RecordingFormatError:
        raise
    except MemoryError:
        raise _fail(name, f"not enough memory to read {what}") from None
    except _H5_ERRORS as exc:
        raise _fail(
            name, f"corrupt HDF5 file: cannot read {what} ({type(exc).__name__}: {_one_line(exc)})"
        ) from None


# HDF5 type classes each root attribute may have. The class is checked before the value is
# read: libhdf5 2.0 dereferences a damaged variable-length type while converting it and
# crashes the process (docs/robustness.md); an attribute of another class is never read.
_STRING_CLASSES = (h5py.h5t.STRING,)
_NUMBER_CLASSES = (h5py.h5t.INTEGER, h5py.h5t.FLOAT)
_ATTR_CLASSES = {
    "format": _STRING_CLASSES,
    "source": _STRING_CLASSES,
    "version": _NUMBER_CLASSES,
    "cir_sample_period_s": _NUMBER_CLASSES,
    "tx_position_m": _NUMBER_CLASSES,
    "rx_position_m": _NUMBER_CLASSES,
    "target_normal": _NUMBER_CLASSES,
}
_CLASS_NAMES = {
    h5py.h5t.INTEGER: "an integer",
    h5py.h5t.FLOAT: "a float",
    h5py.h5t.STRING: "a string",
    h5py.h5t.VLEN: "a variable-length sequence",
    h5py.h5t.COMPOUND: "a compound",
    h5py.h5t.OPAQUE: "opaque",
    h5py.h5t.ARRAY: "an array type",
    h5py.h5t.REFERENCE: "a reference",
    h5py.h5t.ENUM: "an enum",
    h5py.h5t.BITFIELD: "a bitfield",
}
_MAX_ATTR_ELEMENTS = 16
_MAX_STRING_BYTES = 1 << 20


def _attr(f: h5py.File, name: str, key: str) -> Any:
    with _h5_guard(name, f"root attribute '{key}'"):
        if key not in f.attrs:
            raise _fail(name, f"missing root attribute '{key}'")
        aid = f.attrs.get_id(key)
        ftype = aid.get_type()
        cls = ftype.get_class()
        expected = _ATTR_CLASSES[key]
        if cls not in expected:
            kind = "a string" if expected is _STRING_CLASSES else "a number"
            got = _CLASS_NAMES.get(cls, f"of HDF5 type class {cls}")
            raise _fail(name, f"root attribute '{key}' is {got}, expected {kind}")
        if aid.shape is None or int(np.prod(aid.shape)) > _MAX_ATTR_ELEMENTS:
            raise _fail(name, f"root attribute '{key}' has shape {aid.shape}, expected a scalar")
        if cls == h5py.h5t.STRING and ftype.get_size() > _MAX_STRING_BYTES:
            raise _fail(name, f"root attribute '{key}' declares {ftype.get_size()} bytes")
        return f.attrs[key]


def _as_str(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray) and value.shape == ():
        return _as_str(value[()])
    if isinstance(value, np.ndarray) and value.size == 1:
        return _as_str(value.reshape(-1)[0])
    return str(value)


def _dataset(f: h5py.File, name: str, key: str) -> h5py.Dataset:
    with _h5_guard(name, key):
        obj = f.get(key)
        if obj is None:
            raise _fail(name, f"missing dataset {key}")
        if not isinstance(obj, h5py.Dataset):
            raise _fail(name, f"{key} is not a dataset")
        _check_stored_size(name, key, obj)
        return obj


def _check_stored_size(name: str, key: str, ds: h5py.Dataset) -> None:
    """Refuse a dataset that declares more data than the file can hold (a few-KB file declaring
    2e9 captures), before anything is allocated: the declared bytes must fit in the stored
    bytes times the largest expansion of the dataset's filters."""
    declared = int(np.prod(ds.shape, dtype=object)) * ds.dtype.itemsize if ds.shape else 0
    if declared <= 4096:
        return
    stored = int(ds.id.get_storage_size())
    plist = ds.id.get_create_plist()
    filters = [plist.get_filter(i)[0] for i in range(plist.get_nfilters())]
    # shuffle (2) and fletcher32 (3) do not change the size
    expansion = max([_MAX_EXPANSION.get(c, 1100) for c in filters if c not in (2, 3)] + [1])
    file_size = os.path.getsize(ds.file.filename)
    if declared > expansion * stored or stored > file_size:
        raise _fail(
            name,
            f"{key} declares shape {ds.shape} ({declared} bytes) but the file stores "
            f"{stored} bytes of it: truncated or corrupt",
        )


def _load(f: h5py.File, name: str, key: str) -> np.ndarray:
    ds = _dataset(f, name, key)
    if ds.dtype.kind not in "biufc":
        raise _fail(name, f"{key} has dtype {ds.dtype}, expected a numeric dtype")
    with _h5_guard(name, key):
        return np.asarray(ds[()])


def _open_regular_file(path: Path) -> h5py.File:
    """h5py.File on ``path`` after checking it is a regular file (a FIFO would block forever,
    a device would be read to its end)."""
    name = str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise _fail(name, "file not found") from None
    except OSError as exc:
        raise _fail(name, f"cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise _fail(name, "is a directory, expected an HDF5 file")
    if not stat.S_ISREG(st.st_mode):
        raise _fail(name, "is not a regular file (a FIFO or device?); recordings must be files")
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise _fail(name, f"not an HDF5 file ({_one_line(exc)})") from None
    except _H5_ERRORS as exc:
        raise _fail(name, f"corrupt HDF5 file ({type(exc).__name__}: {_one_line(exc)})") from None


class RecordingReader:
    """Streaming reader of a v1 recording: metadata and the small 1-D arrays are loaded and
    checked at open; CIR rows are read from disk chunk by chunk by :meth:`iter_chunks`.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        name = str(self.path)
        self._name = name
        #: CIR rows that are exactly zero, counted as :meth:`iter_chunks` reads them
        self.zero_cir_rows = 0
        self._file: h5py.File | None = _open_regular_file(self.path)
        try:
            self._read_metadata()
        except BaseException:
            self.close()
            raise

    def _read_metadata(self) -> None:
        f, name = self._file, self._name
        assert f is not None
        fmt = _as_str(_attr(f, name, "format"))
        if fmt != FORMAT_NAME:
            raise _fail(name, f"format attribute is {fmt!r}, expected {FORMAT_NAME!r}")
        version = np.asarray(_attr(f, name, "version"))
        if version.shape not in ((), (1,)) or version.dtype.kind not in "iu":
            raise _fail(name, f"version attribute is {version.tolist()!r}, expected an integer")
        version_int = int(version.reshape(()))
        if version_int != FORMAT_VERSION:
            raise _fail(
                name,
                f"unsupported recording version {version_int} (this reader "
                f"supports {FORMAT_VERSION})",
            )
        self.version = version_int
        period = np.asarray(_attr(f, name, "cir_sample_period_s"))
        if period.shape not in ((), (1,)) or period.dtype.kind not in "fiu":
            raise _fail(name, f"cir_sample_period_s is {period!r}, expected one number")
        tx = _as_real(_attr(f, name, "tx_position_m"))
        rx = _as_real(_attr(f, name, "rx_position_m"))
        _check_header(name, float(period.reshape(())), tx, rx)
        self.cir_sample_period_s = float(period.reshape(()))
        self.tx_position_m = tx
        self.rx_position_m = rx
        with _h5_guard(name, "root attribute 'source'"):
            has_source = "source" in f.attrs
        self.source = _as_str(_attr(f, name, "source")) if has_source else ""
        self.target_normal: np.ndarray | None = None
        if "target_normal" in f.attrs:
            normal = _as_real(_attr(f, name, "target_normal"))
            _check_target_normal(name, normal)
            self.target_normal = normal

        numbers = _load(f, name, "/channels/number")
        freqs = _load(f, name, "/channels/center_frequency_hz")
        _check_channels(name, numbers, freqs)
        pairs = zip(numbers.tolist(), freqs.tolist(), strict=True)
        self.channels = {int(k): float(v) for k, v in pairs}

        self.t_s = _load(f, name, "/captures/t_s")
        self.channel = _load(f, name, "/captures/channel")
        self.fp_index = _load(f, name, "/captures/fp_index")
        self._cir = _dataset(f, name, "/captures/cir")
        _check_captures(
            name,
            self.t_s,
            self.channel,
            self.fp_index,
            self._cir.dtype,
            self._cir.shape,
            set(self.channels),
            accept_complex128=True,
        )
        self.n_captures = int(self._cir.shape[0])
        self.cir_length = int(self._cir.shape[1])

        self.ground_truth: GroundTruth | None = None
        with _h5_guard(name, "/ground_truth"):
            has_gt = "ground_truth" in f
        if has_gt:
            gt_t = _load(f, name, "/ground_truth/t_s")
            gt_d = _load(f, name, "/ground_truth/distance_m")
            _check_ground_truth(name, gt_t, gt_d)
            self.ground_truth = GroundTruth(gt_t, gt_d)

    def iter_chunks(self, chunk_size: int = 4096) -> Iterator[CaptureChunk]:
        """Yield consecutive chunks of at most ``chunk_size`` captures; CIR rows are read from
        disk per chunk (complex128 files converted to complex64 per chunk) and checked finite."""
        if (
            isinstance(chunk_size, bool)
            or not isinstance(chunk_size, (int, np.integer))
            or chunk_size < 1
        ):
            raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
        if self._file is None:
            raise ValueError(f"{self._name}: reader is closed")
        # at most 16 MiB of CIR per read, whatever chunk_size asks
        step = min(int(chunk_size), 16 * _rows_per_chunk(self.cir_length))
        for start in range(0, self.n_captures, step):
            stop = min(start + step, self.n_captures)
            cir = self.read_rows(start, stop)
            self.zero_cir_rows += int(np.count_nonzero(~cir.any(axis=1)))
            yield CaptureChunk(
                start=start,
                t_s=self.t_s[start:stop],
                channel=self.channel[start:stop],
                cir=cir,
                fp_index=self.fp_index[start:stop],
            )

    def read_rows(self, start: int, stop: int) -> np.ndarray:
        """CIR rows ``start .. stop - 1`` as complex64, checked finite."""
        if self._file is None:
            raise ValueError(f"{self._name}: reader is closed")
        with _h5_guard(self._name, f"/captures/cir rows {start}..{stop - 1}"):
            cir = np.asarray(self._cir[start:stop])
        if cir.dtype != np.complex64:
            cir = cir.astype(np.complex64)
        _check_cir_values(self._name, cir, start)
        return cir

    def read_all(self) -> Recording:
        """The whole recording in memory (CIR read chunk by chunk into one complex64 array)."""
        need = self.n_captures * self.cir_length * 8
        available = _available_memory_bytes()
        if available is not None and need > available:
            raise _fail(
                self._name,
                f"the CIRs need {need / 2**30:.1f} GiB in memory, more than is available "
                f"({available / 2**30:.1f} GiB); stream it with open_recording() "
                "(uwbphase track streams)",
            )
        try:
            cir = np.empty((self.n_captures, self.cir_length), dtype=np.complex64)
        except MemoryError:
            raise _fail(self._name, f"not enough memory for {need} bytes of CIRs") from None
        for chunk in self.iter_chunks(_rows_per_chunk(self.cir_length) * 16):
            cir[chunk.start : chunk.start + chunk.cir.shape[0]] = chunk.cir
        return Recording(
            t_s=self.t_s.copy(),
            channel=self.channel.copy(),
            cir=cir,
            fp_index=self.fp_index.copy(),
            channels=dict(self.channels),
            cir_sample_period_s=self.cir_sample_period_s,
            tx_position_m=self.tx_position_m.copy(),
            rx_position_m=self.rx_position_m.copy(),
            source=self.source,
            ground_truth=self.ground_truth,
            target_normal=None if self.target_normal is None else self.target_normal.copy(),
        )

    def notes(self) -> list[str]:
        """Valid but suspicious content, one line each (the CLI prints them as warnings):
        no radar geometry, time gaps, all captures at one time, all-zero CIRs seen so far."""
        out = []
        if np.array_equal(self.tx_position_m, self.rx_position_m):
            out.append(
                "tx_position_m equals rx_position_m: the recording has no radar geometry "
                "(a tag-based log?), so distances are not those of a reflector"
            )
        if self.n_captures >= 2:
            dt = np.diff(self.t_s)
            if dt.max() == 0.0:
                out.append("every capture has the same time stamp")
            gaps = np.flatnonzero(dt > _GAP_NOTE_S)
            if gaps.size:
                k = int(gaps[np.argmax(dt[gaps])])
                out.append(
                    f"{gaps.size} time gap(s) longer than {_GAP_NOTE_S:g} s (largest "
                    f"{dt[k]:.6g} s after capture {k}): the target may move by more than a "
                    "wavelength across them"
                )
        if self.zero_cir_rows:
            out.append(f"{self.zero_cir_rows} capture(s) have an all-zero CIR (no signal)")
        return out

    def close(self) -> None:
        """Close the file (idempotent)."""
        if getattr(self, "_file", None) is not None:
            with contextlib.suppress(*_H5_ERRORS):  # a damaged file may fail to close
                self._file.close()
            self._file = None

    def __enter__(self) -> RecordingReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return (
            f"RecordingReader({str(self.path)!r}, n_captures={self.n_captures}, "
            f"cir_length={self.cir_length}, channels={sorted(self.channels)})"
        )


def _available_memory_bytes() -> int | None:
    """MemAvailable of /proc/meminfo (Linux), else None (no check)."""
    with contextlib.suppress(OSError, ValueError, IndexError):
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    return None


def open_recording(path: str | os.PathLike[str]) -> RecordingReader:
    """Open a recording for streaming (context manager)."""
    return RecordingReader(path)


def read_recording(path: str | os.PathLike[str]) -> Recording:
    """Read a whole recording into memory, with every check (CIR finiteness included)."""
    with open_recording(path) as reader:
        return reader.read_all()
