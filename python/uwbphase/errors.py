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


__all__ = [
    "UwbPhaseError",
    "RecordingFormatError",
    "ImportFormatError",
    "ConfigError",
    "InputError",
]
