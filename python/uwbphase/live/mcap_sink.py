"""The MCAP sink (``--mcap``): a ROS 2 bag (profile ``ros2``, CDR messages) that Foxglove and
``ros2 bag`` open, written with the ``mcap`` and ``mcap-ros2-support`` packages (extra
``[ros]``); no ROS installation is needed.

Per device two topics: ``/uwbphase/device<N>/range`` (``sensor_msgs/msg/Range``: the distance,
NaN while there is no estimate, as REP 117 asks for an invalid reading) and
``/uwbphase/device<N>/estimate`` (``uwbphase_msgs/msg/RangeEstimate``: what ``Range`` cannot
carry: velocity, std, track state, channel and stage A's coarse distance). Stamps are the host
time the capture arrived (the time it was tracked for a fast replay).

A killed process (SIGKILL, power loss) must leave a bag whose messages can be read: the file is
written without chunks (each message is its own record in the data section, nothing is held
back in a chunk being built) and both messages of an estimate go out in one ``write`` as it is
made. The summary (statistics, no chunk index, since there are no chunks) is written on close;
without it, readers scan the records in order (``mcap``'s reader does so by itself; ``mcap
recover`` rewrites such a file with a summary). The messages are small (~100 bytes of CDR),
so chunk compression would gain little.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from ..extras import require
from .sinks import Sink

_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_SEP = "=" * 80 + "\n"
#: sensor_msgs/msg/Range (ROS 2 Humble) with its dependencies, as ros2 bag stores it.
RANGE_MSGDEF = (
    "std_msgs/Header header\n"
    "uint8 ULTRASOUND=0\nuint8 INFRARED=1\nuint8 radiation_type\n"
    "float32 field_of_view\nfloat32 min_range\nfloat32 max_range\nfloat32 range\n"
    + _SEP
    + _HEADER
    + _SEP
    + _TIME
)
#: What Range cannot carry.
ESTIMATE_MSGDEF = (
    "std_msgs/Header header\n"
    "float64 distance_m\nfloat64 velocity_mps\nfloat64 std_m\n"
    "uint8 ACQUIRING=0\nuint8 TRACKING=1\nuint8 COASTING=2\nuint8 LOST=3\nuint8 state\n"
    "uint8 channel\nuint32 device_id\nfloat64 coarse_distance_m\nfloat64 snr_db\n"
    "bool phase_used\n" + _SEP + _HEADER + _SEP + _TIME
)


class McapSink(Sink):
    """Writes every estimate as a Range and a RangeEstimate message; the records of a poll's
    estimates reach the file together (:meth:`end_batch`)."""

    batched = True

    def __init__(self, path: str | Path, max_range_m: float | None = None) -> None:
        require("ros", "--mcap")
        from mcap.well_known import MessageEncoding, SchemaEncoding
        from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

        # (mcap-ros2-support's ROS 2 writer always chunks: its CDR encoders are used with
        # mcap's own writer, which can write without chunks)
        from mcap_ros2._dynamic import serialize_dynamic

        self.path = Path(path)
        self.name = str(self.path)
        self._file = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._file, use_chunking=False, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library=f"{LIBRARY_IDENTIFIER} uwbphase")
        self._kinds: dict[str, tuple[int, Any]] = {}  # ROS type -> (schema id, CDR encoder)
        for datatype, msgdef in (
            ("sensor_msgs/msg/Range", RANGE_MSGDEF),
            ("uwbphase_msgs/msg/RangeEstimate", ESTIMATE_MSGDEF),
        ):
            schema = self._writer.register_schema(datatype, SchemaEncoding.ROS2, msgdef.encode())
            self._kinds[datatype] = (schema, serialize_dynamic(datatype, msgdef)[datatype])
        self._channels: dict[str, tuple[int, Any]] = {}  # topic -> (channel id, encoder)
        self._cdr = MessageEncoding.CDR
        self._file.flush()
        self.max_range_m = float(max_range_m) if max_range_m else math.inf

    def _publish(self, topic: str, datatype: str, message: dict[str, Any], ns: int) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            schema, encoder = self._kinds[datatype]
            cid = self._writer.register_channel(topic, self._cdr, schema)
            channel = self._channels[topic] = (cid, encoder)
        cid, encoder = channel
        self._writer.add_message(cid, log_time=ns, data=encoder(message), publish_time=ns)

    def write(self, est: Any) -> None:
        stamp_s = est.arrival_s if math.isfinite(est.arrival_s) else time.time()
        ns = int(stamp_s * 1e9)
        header = {
            "stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000},
            "frame_id": f"uwb_radar_{est.device_id}",
        }
        topic = f"/uwbphase/device{est.device_id}"
        range_msg = {
            "header": header,
            "radiation_type": 0,  # (Range knows no radar; 0 is its first constant)
            "field_of_view": 0.0,  # (the antennas' beam is not known here)
            "min_range": 0.0,
            "max_range": self.max_range_m,
            "range": est.distance_m,
        }
        self._publish(f"{topic}/range", "sensor_msgs/msg/Range", range_msg, ns)
        estimate_msg = {
            "header": header,
            "distance_m": est.distance_m,
            "velocity_mps": est.velocity_mps,
            "std_m": est.std_m,
            "state": int(est.state),
            "channel": int(est.channel),
            "device_id": int(est.device_id),
            "coarse_distance_m": est.coarse_distance_m,
            "snr_db": est.snr_db,
            "phase_used": bool(est.phase_used),
        }
        self._publish(f"{topic}/estimate", "uwbphase_msgs/msg/RangeEstimate", estimate_msg, ns)

    def end_batch(self) -> None:
        # (one write of the poll's records: complete records in the file, whatever kills us)
        self._file.flush()

    def close(self) -> None:
        if self._file.closed:
            return
        try:
            self._writer.finish()
        finally:
            self._file.close()
