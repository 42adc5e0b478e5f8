"""The CIR datagram: one capture's |CIR| around the LOS, compact, for the live view's heatmap.

Sent only when asked (``uwbphase live --udp-cir``, implied by ``--plot``), to the same
HOST:PORT as the JSON estimates; a receiver tells them apart by the first byte (a JSON
estimate starts with ``{``, a CIR datagram with the magic ``UWCR``). The layout is in
docs/live-view.md; every number little-endian:

====== ====== =========================================================================
offset type   field
====== ====== =========================================================================
0      4 B    magic ``b"UWCR"``
4      u8     version (1)
5      u8     channel
6      u16    device id
8      f64    ``t_s``, the capture's device time (the estimate's ``t_s``)
16     f32    ``los_position_bins``: the LOS peak, a fractional index into the capture's CIR
20     u16    ``first_bin``: the capture's CIR index of the first magnitude sent
22     u16    ``n_bins``: magnitudes sent (the datagram is ``52 + n_bins`` bytes)
24     f32    ``sample_period_s`` of the CIR
28     f32    ``baseline_m`` ``|tx - rx|``
32     f32    ``sum_n_m`` ``n . (tx + rx)`` (geometry.py)
36     f32    ``b2_m2`` the baseline across the target normal, squared
40     f32    ``range_offset_m``: the channel's calibrated offset
44     f32    ``peak_db``: ``20 log10`` of the window's largest ``|CIR|``
48     f32    ``step_db``: dB per code
52     u8[n]  codes: ``|CIR|`` in dB ``= peak_db - code * step_db`` (255: that far or further)
====== ====== =========================================================================

A receiver maps CIR index ``k`` to a distance as the pipeline does (its stage A):
``L = baseline + c_air (k - los) Ts`` and ``d = (sum_n + sqrt(L^2 - b^2)) / 2 - offset``.
"""

from __future__ import annotations

import math
import socket
import struct
from typing import Any, NamedTuple

import numpy as np

from ..constants import SPEED_OF_LIGHT_AIR_MPS
from ..errors import InputError
from ..geometry import bistatic_path_m, plane_geometry
from .sinks import Sink

MAGIC = b"UWCR"
VERSION = 1
_HEADER = struct.Struct("<4sBBHdfHHfffffff")
HEADER_BYTES = _HEADER.size  # 52
#: dB per code: 0.25 dB over 64 dB below the peak, finer than a heatmap's colour steps
STEP_DB = 0.25
#: bins sent before the LOS peak (its rising edge)
BINS_BEFORE_LOS = 3
#: the window reaches this distance unless the config's ``max_distance_m`` says otherwise
DEFAULT_VIEW_DISTANCE_M = 10.0
#: at most this many magnitudes per datagram (a 52 + 512 byte datagram fits every MTU path)
MAX_BINS = 512


class CirGeometry(NamedTuple):
    """What a receiver needs to put a CIR index at a distance (one antenna pair, one plane)."""

    sample_period_s: float
    baseline_m: float
    sum_n_m: float
    b2_m2: float


def cir_geometry(tx_m: Any, rx_m: Any, sample_period_s: float, target_normal: Any = None):
    plane = plane_geometry(tx_m, rx_m, target_normal)
    baseline = float(np.linalg.norm(np.asarray(tx_m, float) - np.asarray(rx_m, float)))
    return CirGeometry(float(sample_period_s), baseline, plane.sum_n_m, plane.b2_m2)


class CirFrame(NamedTuple):
    """One decoded CIR datagram; ``db`` is ``|CIR|`` in dB (absolute) per bin sent."""

    channel: int
    device_id: int
    t_s: float
    los_position_bins: float
    first_bin: int
    geometry: CirGeometry
    range_offset_m: float
    peak_db: float
    db: np.ndarray  # float32[n_bins]

    def distance_at(self, bins: Any) -> np.ndarray:
        """The distance of CIR index ``bins`` (fractional), as stage A computes a coarse
        distance; NaN before the LOS peak (earlier than the direct path: no plane is there).

        ``L = baseline + c_air (k - los) Ts``, ``d = (n . (tx + rx) + sqrt(L^2 - b^2)) / 2``
        """
        g = self.geometry
        excess = np.asarray(bins, dtype=np.float64) - self.los_position_bins
        path = g.baseline_m + SPEED_OF_LIGHT_AIR_MPS * excess * g.sample_period_s
        d = 0.5 * (g.sum_n_m + np.sqrt(np.maximum(path * path - g.b2_m2, 0.0)))
        return np.where(excess >= 0.0, d - self.range_offset_m, np.nan)

    def distance_m(self) -> np.ndarray:
        """The distance of each bin sent (:meth:`distance_at`)."""
        return self.distance_at(self.first_bin + np.arange(self.db.size))


def encode_cir_datagram(
    cir: np.ndarray,
    los_position_bins: float,
    channel: int,
    device_id: int,
    t_s: float,
    geometry: CirGeometry,
    *,
    n_after: int,
    range_offset_m: float = 0.0,
) -> bytes | None:
    """The datagram of one capture: bins ``BINS_BEFORE_LOS`` before the LOS peak to
    ``n_after`` after it; None when the capture has no LOS or no bin there."""
    if not math.isfinite(los_position_bins):
        return None
    los = int(los_position_bins)
    first = max(0, los - BINS_BEFORE_LOS)
    stop = min(cir.shape[0], los + 1 + n_after, first + MAX_BINS)
    if stop <= first or first > 0xFFFF:
        return None
    seg = cir[first:stop]
    # |CIR|^2 in dB (10 log10 of the power: 20 log10 of the magnitude, one sqrt fewer)
    power = seg.real * seg.real + seg.imag * seg.imag
    db = 10.0 * np.log10(np.maximum(power, 1e-30))
    peak = float(db.max())
    if not math.isfinite(peak):
        return None
    codes = np.minimum(np.rint((peak - db) * (1.0 / STEP_DB)), 255.0).astype(np.uint8)
    header = _HEADER.pack(
        MAGIC,
        VERSION,
        channel & 0xFF,
        device_id & 0xFFFF,
        t_s,
        los_position_bins,
        first,
        codes.size,
        *geometry,
        range_offset_m,
        peak,
        STEP_DB,
    )
    return header + codes.tobytes()


def decode_cir_datagram(data: bytes) -> CirFrame:
    """A CIR datagram back; ValueError (naming the problem) for anything else."""
    if len(data) < HEADER_BYTES or data[:4] != MAGIC:
        raise ValueError("not a CIR datagram")
    (_, version, channel, device, t_s, los, first, n, ts, base, sum_n, b2, off, peak, step) = (
        _HEADER.unpack_from(data)
    )
    if version != VERSION:
        raise ValueError(f"CIR datagram version {version}, expected {VERSION}")
    if len(data) != HEADER_BYTES + n or n == 0:
        raise ValueError(f"CIR datagram of {len(data)} bytes, its header says {HEADER_BYTES + n}")
    values = (t_s, los, ts, base, sum_n, b2, off, peak, step)
    if not all(math.isfinite(v) for v in values):
        raise ValueError("CIR datagram with a non-finite header field")
    if not (0.0 < ts < 1e-6 and step > 0.0 and b2 >= 0.0 and base >= 0.0):
        raise ValueError("CIR datagram with an impossible geometry or scale")
    codes = np.frombuffer(data, dtype=np.uint8, offset=HEADER_BYTES)
    db = (peak - step * codes.astype(np.float32)).astype(np.float32)
    geometry = CirGeometry(ts, base, sum_n, b2)
    return CirFrame(channel, device, t_s, los, first, geometry, off, peak, db)


def bins_for_distance(geometry: CirGeometry, tx_m: Any, rx_m: Any, target_normal: Any, d_m: float):
    """CIR bins after the LOS that reach a plane at ``d_m``: ``(L(d) - |tx - rx|) / (c Ts)``."""
    path = float(bistatic_path_m(d_m, tx_m, rx_m, target_normal))
    excess_m = max(path - geometry.baseline_m, 0.0)
    return int(math.ceil(excess_m / (SPEED_OF_LIGHT_AIR_MPS * geometry.sample_period_s))) + 2


class CirUdpSink(Sink):
    """Sends each capture's CIR datagram to HOST:PORT. It takes ``(capture, estimate)`` pairs
    (the live loop's ``capture_sinks``). The socket never blocks: a datagram the kernel has no
    room for is counted in ``dropped`` and skipped; other errors go to the SinkSet (reported
    once, and sending goes on: a viewer may start later)."""

    recovers = True

    def __init__(
        self,
        host: str,
        port: int,
        tx_m: Any,
        rx_m: Any,
        sample_period_s: float,
        *,
        target_normal: Any = None,
        range_offsets_m: dict[int, float] | None = None,
        max_distance_m: float | None = None,
    ) -> None:
        self.name = f"udp {host}:{port} (CIR)"
        self.geometry = cir_geometry(tx_m, rx_m, sample_period_s, target_normal)
        self.offsets_m = dict(range_offsets_m or {})
        far_m = DEFAULT_VIEW_DISTANCE_M if max_distance_m is None else float(max_distance_m)
        far_m = max(far_m, plane_geometry(tx_m, rx_m, target_normal).nearest_plane_m)
        n_after = bins_for_distance(self.geometry, tx_m, rx_m, target_normal, far_m)
        self.n_after = min(n_after, MAX_BINS)
        self.dropped = 0
        try:
            info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
        except socket.gaierror as exc:
            raise InputError(f"{host}:{port}: unknown host ({exc.strerror})") from None
        self._sock = socket.socket(info[0], socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._sock.connect(info[4])

    def write(self, item: Any) -> None:
        capture, est = item
        los = est.los_position_bins
        if not math.isfinite(los):
            los = capture.fp_index
        data = encode_cir_datagram(
            capture.cir,
            los,
            capture.channel,
            capture.device_id,
            capture.t_s,
            self.geometry,
            n_after=self.n_after,
            range_offset_m=self.offsets_m.get(capture.channel, 0.0),
        )
        if data is None:
            return
        try:
            self._sock.send(data)
        except BlockingIOError:
            self.dropped += 1

    def close(self) -> None:
        self._sock.close()


def cir_sink_for(session: Any, host: str, port: int) -> CirUdpSink:
    """The CIR sink of a :class:`~uwbphase.live.LiveSession`: its geometry and config."""
    from ..constants import DW_CIR_SAMPLE_PERIOD_S

    cfg = session.config
    return CirUdpSink(
        host,
        port,
        session.tx_m,
        session.rx_m,
        DW_CIR_SAMPLE_PERIOD_S,
        target_normal=cfg.radar.target_normal_for(None),
        range_offsets_m=dict(cfg.calibration.range_offset_m),
        max_distance_m=cfg.max_distance_m,
    )
