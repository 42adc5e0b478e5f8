"""Live sources of CIR captures, behind one iterator interface (:class:`Source`).

Serial port (reconnecting), TCP client, UDP listener, capture-log replay and recording replay
all yield :class:`Capture` objects and count every fault; :func:`open_source` opens one from a
SOURCE string of the command line. See ``docs/wire-format.md``.
"""

from __future__ import annotations

from .base import Source, StreamSource
from .capture import PROTOCOL_VERSION, Capture, DeviceInfo, FrameDecoder
from .spec import SourceSpec, open_source, parse_source

__all__ = [
    "PROTOCOL_VERSION",
    "Capture",
    "DeviceInfo",
    "FrameDecoder",
    "Source",
    "SourceSpec",
    "StreamSource",
    "open_source",
    "parse_source",
]
