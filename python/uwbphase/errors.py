"""One exception hierarchy for uwbphase.

Every error the package raises on bad input is a ``UwbPhaseError``. The subclasses that describe
bad arguments also derive from ``ValueError``, so ``except ValueError`` keeps working for callers
that do not know the hierarchy.
"""

from __future__ import annotations


class UwbPhaseError(Exception):
    """Base class of every uwbphase error."""


class RecordingFormatError(UwbPhaseError, ValueError):
    """A recording file does not follow the recording format (names the file and the problem)."""


class ImportFormatError(UwbPhaseError, ValueError):
    """A vendor log (e.g. DecaRanging) could not be parsed."""


class ConfigError(UwbPhaseError, ValueError):
    """A configuration value or file is invalid."""


class InputError(UwbPhaseError, ValueError):
    """An array or argument handed to the API has the wrong shape, dtype or value."""


class OutputError(UwbPhaseError, OSError):
    """An output file cannot be written: a bad target (directory, FIFO, device, missing
    directory, one of the inputs) or a failed write (full disk). Names the target, never the
    temporary file; nothing is left behind."""


class ConcurrentUseError(UwbPhaseError, RuntimeError):
    """One stateful object (a Ranger) was used by two threads at once. A Ranger carries the
    filter state of one capture stream: give each thread its own Ranger."""


class SourceError(UwbPhaseError):
    """A live source (serial port, socket, capture log) cannot be opened or read; the message
    names the source and the problem."""


class CaptureLogError(UwbPhaseError, ValueError):
    """A file is not a capture log (``.uwbcap``), or a capture log cannot be converted."""


__all__ = [
    "UwbPhaseError",
    "RecordingFormatError",
    "ImportFormatError",
    "ConfigError",
    "InputError",
    "OutputError",
    "ConcurrentUseError",
    "SourceError",
    "CaptureLogError",
]
