"""Data I/O: recording format v1 (HDF5), the DecaRanging log importer and the track CSV.

Imports nothing compiled: usable without ``uwbphase._core``.
"""

from __future__ import annotations

from .atomic import check_output_target
from .decaranging import DW1000_TIMER_PERIOD_S, DecaRangingImport, read_decaranging
from .probe import probe_recording
from .recording import (
    FORMAT_NAME,
    FORMAT_VERSION,
    CaptureChunk,
    GroundTruth,
    Recording,
    RecordingReader,
    open_recording,
    read_recording,
    write_recording,
)
from .track_csv import REQUIRED_TRACK_COLUMNS, read_track_csv, write_track_csv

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
    "probe_recording",
    "check_output_target",
    "DecaRangingImport",
    "read_decaranging",
    "DW1000_TIMER_PERIOD_S",
    "REQUIRED_TRACK_COLUMNS",
    "write_track_csv",
    "read_track_csv",
]
