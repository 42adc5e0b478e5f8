"""Importer of Decawave DecaRanging "AllAccum" logs (DW1000 / EVK1000) into a :class:`Recording`.

A log is text with ``\\r\\n`` line ends and a few non-ASCII bytes (decoded as latin-1). Per
received packet it holds::

    21 4B Rx time = 1.003088395769168e+001 953B8FDBD7      <- receive time, s; 40-bit ticks hex
    21 4B Rx time(un) = ...                                 <- ignored
    RX OK WInd(0735), HLP(0745.3125), PSC(0274), ...        <- HLP: first-path index, samples
    Accum Len 1016
    -24, 100                                                <- 1016 lines "re, im"
    ...

Receive errors have an ``RX E...`` header (no HLP, no ``Rx time``). A complete block is an
``RX OK`` header with an HLP, an ``Rx time =`` line since the previous block, and exactly
``Accum Len`` sample lines; every other block is skipped and counted by reason.

``Rx time`` is the DW1000 40-bit system time in seconds; it wraps every
2**40 / (128 * 499.2 MHz) = 17.2074 s. The importer unwraps it (adds one period whenever the
time falls by more than half a period), so the times are continuous as long as no gap between
consecutive kept packets exceeds one period. Remaining decreases (none in the real logs) are
removed by a stable sort by time, noted in ``source``.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import CHANNEL_CENTER_FREQUENCY_HZ, DW_CIR_SAMPLE_PERIOD_S
from ..errors import ImportFormatError
from .recording import MAX_CIR_LENGTH, Recording

__all__ = ["DecaRangingImport", "read_decaranging", "DW1000_TIMER_PERIOD_S"]

#: Wrap period of the DW1000 40-bit system time (tick = 1 / (128 * 499.2 MHz)), s.
DW1000_TIMER_PERIOD_S = 2.0**40 / (128.0 * 499.2e6)

# Skip reasons (keys of DecaRangingImport.skipped).
RX_ERROR = "rx_error"  # "RX E..." header: the chip flagged a receive error
NO_HEADER = "no_header"  # "Accum Len" without an "RX ..." header since the previous block
MISSING_FIRST_PATH = "missing_first_path"  # "RX OK" header without HLP(...)
MISSING_RX_TIME = "missing_rx_time"  # no "Rx time =" line since the previous block
TRUNCATED = "truncated"  # fewer sample lines than "Accum Len" (end of file or non-numeric line)
BAD_ACCUM_LEN = "bad_accum_len"  # "Accum Len" value not an integer in [2, MAX_CIR_LENGTH]
LENGTH_MISMATCH = "length_mismatch"  # complete block whose length differs from the first one
FIRST_PATH_OUTSIDE = "first_path_outside"  # HLP not inside the block's CIR window [0, length)

_MODE = re.compile(rb"^\s*Mode:.*?\bChan\s+(\d+)")
_RX_TIME = re.compile(rb"Rx time\s*=\s*([-+0-9.eE]+)")
_HLP = re.compile(rb"HLP\(\s*([-+0-9.eE]+)\s*\)")
_ACCUM = re.compile(rb"^\s*Accum Len\s+(\S+)")
# One or more whole sample lines "re, im" (integers), each ended by "\n" (the "\r" of "\r\n"
# stays in the line after splitting on "\n").
_SAMPLE_LINE = re.compile(rb"[ \t]*[-+]?\d+[ \t]*,[ \t]*[-+]?\d+[ \t]*\r?")
_SAMPLES = re.compile(rb"(?:[ \t]*[-+]?\d+[ \t]*,[ \t]*[-+]?\d+[ \t]*\r?\n)*")


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _channel_argument(name: str, channel: object) -> int | None:
    """None or an integral channel number (5.7 is not channel 5, True is not channel 1)."""
    if channel is None:
        return None
    if isinstance(channel, (int, np.integer)) and not isinstance(channel, (bool, np.bool_)):
        return int(channel)
    raise ImportFormatError(f"{name}: channel must be an integer, got {channel!r}")


@dataclass(frozen=True, eq=False)
class DecaRangingImport:
    """Result of :func:`read_decaranging`."""

    recording: Recording
    n_blocks: int  # "Accum Len" blocks found
    n_skipped: int  # blocks not imported (sum of ``skipped``)
    skipped: dict[str, int]  # reason -> count


def _count_sample_lines(lines: list[bytes], start: int, count: int) -> int:
    """Number of consecutive well-formed sample lines at ``lines[start:]``, at most ``count``."""
    block = lines[start : start + count]
    joined = b"\n".join(block) + b"\n"
    if _SAMPLES.fullmatch(joined) is not None:
        return len(block)
    for k, line in enumerate(block):  # slow path, only for a broken block
        if _SAMPLE_LINE.fullmatch(line) is None:
            return k
    return len(block)  # pragma: no cover - the fast path accepts such a block


def read_decaranging(path: str | os.PathLike[str], channel: int | None = None) -> DecaRangingImport:
    """Parse a DecaRanging AllAccum log into a recording (one capture per complete block).

    ``channel``: the UWB channel of the log; default: the ``Mode: ..., Chan N`` header line.
    The result has ``cir_sample_period_s = DW_CIR_SAMPLE_PERIOD_S``, raw accumulator units in
    ``cir``, ``fp_index`` = HLP, and tx = rx = (0, 0, 0): the logs come from a tag talking to an
    anchor, there is no radar geometry.
    Raises :class:`ImportFormatError` (naming the file) if the file is missing, has no channel,
    an unknown channel, or no complete block.
    """
    path = Path(path)
    name = str(path)
    channel = _channel_argument(name, channel)
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise ImportFormatError(f"{name}: not a regular file; a DecaRanging log is a file")
        data = path.read_bytes()
    except FileNotFoundError:
        raise ImportFormatError(f"{name}: file not found") from None
    except OSError as exc:
        raise ImportFormatError(f"{name}: cannot read ({exc.strerror or exc})") from None
    if data.startswith(_HDF5_SIGNATURE):
        raise ImportFormatError(
            f"{name}: is an HDF5 file (a recording?), not a DecaRanging text log"
        )
    lines = data.split(b"\n")

    header_channel: int | None = None
    rx_time: float | None = None
    header: bytes | None = None  # last "RX ..." status line since the previous block
    times: list[float] = []
    fps: list[float] = []
    sample_runs: list[bytes] = []
    cir_length: int | None = None
    skipped: dict[str, int] = {}
    n_blocks = 0

    def skip(reason: str) -> None:
        skipped[reason] = skipped.get(reason, 0) + 1

    i, n_lines = 0, len(lines)
    while i < n_lines:
        line = lines[i]
        i += 1
        if line.startswith(b"Accum Len") or line.lstrip().startswith(b"Accum Len"):
            n_blocks += 1
            m = _ACCUM.match(line)
            try:
                length = int(m.group(1)) if m else -1
            except ValueError:
                length = -1
            block_header, block_time = header, rx_time
            header, rx_time = None, None
            if not 2 <= length <= MAX_CIR_LENGTH:
                skip(BAD_ACCUM_LEN)
                continue
            n_ok = _count_sample_lines(lines, i, length)
            first = i
            i += n_ok  # resume at the first line that is not a sample
            if block_header is None:
                skip(NO_HEADER)
            elif not block_header.startswith(b"RX OK"):
                skip(RX_ERROR)
            elif (hlp := _HLP.search(block_header)) is None:
                skip(MISSING_FIRST_PATH)
            elif block_time is None:
                skip(MISSING_RX_TIME)
            elif n_ok < length:
                skip(TRUNCATED)
            elif cir_length is not None and length != cir_length:
                skip(LENGTH_MISMATCH)
            else:
                try:
                    fp = float(hlp.group(1))
                except ValueError:
                    skip(MISSING_FIRST_PATH)
                    continue
                if not 0.0 <= fp < length:
                    skip(FIRST_PATH_OUTSIDE)
                    continue
                cir_length = length
                times.append(block_time)
                fps.append(fp)
                sample_runs.append(b"\n".join(lines[first : first + length]))
            continue
        if b"Rx time" in line:
            m = _RX_TIME.search(line)  # matches "Rx time =", not "Rx time(un) ="
            if m is not None:
                try:
                    rx_time = float(m.group(1))
                except ValueError:
                    pass
        elif line.startswith(b"RX ") and b"WInd(" in line:
            header = line
        elif header_channel is None and line.lstrip().startswith(b"Mode:"):
            m = _MODE.match(line)
            if m is not None:
                header_channel = int(m.group(1))

    if n_blocks == 0:
        raise ImportFormatError(
            f"{name}: not a DecaRanging AllAccum log (no 'Accum Len' CIR block)"
        )
    if channel is None:
        if header_channel is None:
            raise ImportFormatError(
                f"{name}: no 'Mode: ..., Chan N' header line; pass the channel explicitly"
            )
        channel = header_channel
    if channel not in CHANNEL_CENTER_FREQUENCY_HZ:
        raise ImportFormatError(
            f"{name}: unknown UWB channel {channel} (known: {sorted(CHANNEL_CENTER_FREQUENCY_HZ)})"
        )
    if not times:
        detail = ", ".join(f"{k}: {v}" for k, v in sorted(skipped.items())) or "none"
        raise ImportFormatError(
            f"{name}: no complete CIR block ({n_blocks} 'Accum Len' blocks, skipped: {detail})"
        )

    # All kept runs are validated "re, im" integer lines: parse them in one vectorised call.
    text = b"\n".join(sample_runs).replace(b",", b" ")
    values = np.array(text.split(), dtype=np.float32)
    assert cir_length is not None
    iq = values.reshape(len(times), cir_length, 2)
    cir = np.empty((len(times), cir_length), dtype=np.complex64)
    cir.real = iq[..., 0]
    cir.imag = iq[..., 1]
    fp_index = np.asarray(fps, dtype=np.float64)

    t_raw = np.asarray(times, dtype=np.float64)
    # t_k = t_raw_k + P * (number of wraps up to k); a wrap is a fall by more than P / 2.
    wraps = np.concatenate(([0], np.cumsum(np.diff(t_raw) < -DW1000_TIMER_PERIOD_S / 2)))
    t_s = t_raw + DW1000_TIMER_PERIOD_S * wraps
    notes = []
    n_wraps = int(wraps[-1])
    if n_wraps:
        notes.append(
            f"Rx time unwrapped across {n_wraps} DW1000 timer wraps ({DW1000_TIMER_PERIOD_S:.4f} s)"
        )
    if np.any(np.diff(t_s) < 0):
        order = np.argsort(t_s, kind="stable")
        t_s, cir, fp_index = t_s[order], cir[order], fp_index[order]
        notes.append("captures sorted by time (log order was not monotonic)")
    if header_channel is not None and header_channel != channel:
        notes.append(f"channel {channel} given, header says {header_channel}")

    source = (
        f"DecaRanging AllAccum log {path.name}, DW1000 channel {channel}; tag-based, "
        "no radar geometry"
    )
    if notes:
        source += "; " + "; ".join(notes)
    recording = Recording(
        t_s=t_s,
        channel=np.full(t_s.shape[0], channel, dtype=np.uint8),
        cir=cir,
        fp_index=fp_index,
        channels={channel: CHANNEL_CENTER_FREQUENCY_HZ[channel]},
        cir_sample_period_s=DW_CIR_SAMPLE_PERIOD_S,
        tx_position_m=np.zeros(3),
        rx_position_m=np.zeros(3),
        source=source,
    )
    recording.validate(name)
    n_skipped = sum(skipped.values())
    return DecaRangingImport(
        recording=recording,
        n_blocks=n_blocks,
        n_skipped=n_skipped,
        skipped=dict(sorted(skipped.items())),
    )
