"""Real-time ranging (``uwbphase live``): a source, one tracker per device, sinks.

>>> import uwbphase.live                                               # doctest: +SKIP
>>> with uwbphase.live.open("serial:/dev/ttyACM0", config) as live:    # doctest: +SKIP
...     for est in live:
...         if est.distance_m < 0.5:
...             break

or the callback form, ``uwbphase.live.run(source, on_estimate, config, duration_s)``.
"""

from __future__ import annotations

from .loop import DEFAULT_QUEUE_SIZE, LiveEstimate, LiveSession, open, radar_geometry, run
from .sinks import CallbackSink, CsvSink, JsonLinesSink, Sink, SinkSet, UdpSink
from .status import LiveStats

__all__ = [
    "DEFAULT_QUEUE_SIZE",
    "CallbackSink",
    "CsvSink",
    "JsonLinesSink",
    "LiveEstimate",
    "LiveSession",
    "LiveStats",
    "Sink",
    "SinkSet",
    "UdpSink",
    "open",
    "radar_geometry",
    "run",
]
