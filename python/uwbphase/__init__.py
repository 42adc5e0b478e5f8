"""uwbphase: tag-free, phase-based distance tracking with a bistatic DW3000 UWB radar.

The pipeline of De Moerloose et al., "Towards mm-Level Accurate UWB Radar": (A) 4x spline
upsampling, CA-CFAR and bistatic geometry to a coarse distance, (B) LOS-referenced phase
differenced between captures of a channel, (C) SNR-to-confidence gating, (D) a particle filter
fusing range and wrapped phase across interleaved channels 5 and 9.

Quick start::

    import uwbphase
    rec = uwbphase.simulate("traj1-approach")          # or uwbphase.read_recording("x.h5")
    trk = uwbphase.track(rec)                           # full pipeline, paper defaults
    print(trk.distance_m[-5:])
"""

import importlib as _importlib
import types as _types

# typing.TYPE_CHECKING without importing typing (~10 ms of every start-up); type checkers
# treat a module-level TYPE_CHECKING as True
TYPE_CHECKING = False

# Public names and the module each comes from. Imported on first use (PEP 562), so that
# `import uwbphase.io` or the CLI's `--help` do not load the compiled core or matplotlib.
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(
        [
            "STAGES",
            "CfarConfig",
            "FilterConfig",
            "LosConfig",
            "PhaseConfig",
            "PipelineConfig",
            "ReliabilityConfig",
            "TrackingConfig",
            "CalibrationConfig",
            "UpsampleConfig",
            "load_config",
        ],
        "config",
    ),
    **dict.fromkeys(["SPEED_OF_LIGHT_AIR_MPS", "wavelength_m"], "constants"),
    **dict.fromkeys(
        [
            "ConcurrentUseError",
            "ConfigError",
            "ImportFormatError",
            "InputError",
            "OutputError",
            "RecordingFormatError",
            "UwbPhaseError",
        ],
        "errors",
    ),
    "ParticleFilter": "filter",
    **dict.fromkeys(["bistatic_path_m", "distance_from_path_m"], "geometry"),
    **dict.fromkeys(
        [
            "GroundTruth",
            "Recording",
            "open_recording",
            "read_decaranging",
            "read_recording",
            "write_recording",
            "write_track_csv",
        ],
        "io",
    ),
    **dict.fromkeys(["Estimate", "Ranger", "Track", "TrackState", "track"], "pipeline"),
    "confidence": "reliability",
    **dict.fromkeys(["Detections", "cfar_detect", "find_los", "upsample"], "signal"),
    "simulate": "simulator",
}

if TYPE_CHECKING:
    from .config import (
        STAGES,
        CalibrationConfig,
        CfarConfig,
        FilterConfig,
        LosConfig,
        PhaseConfig,
        PipelineConfig,
        ReliabilityConfig,
        TrackingConfig,
        UpsampleConfig,
        load_config,
    )
    from .constants import SPEED_OF_LIGHT_AIR_MPS, wavelength_m
    from .errors import (
        ConcurrentUseError,
        ConfigError,
        ImportFormatError,
        InputError,
        OutputError,
        RecordingFormatError,
        UwbPhaseError,
    )
    from .filter import ParticleFilter
    from .geometry import bistatic_path_m, distance_from_path_m
    from .io import (
        GroundTruth,
        Recording,
        open_recording,
        read_decaranging,
        read_recording,
        write_recording,
        write_track_csv,
    )
    from .pipeline import Estimate, Ranger, Track, TrackState, track
    from .reliability import confidence
    from .signal import Detections, cfar_detect, find_los, upsample
    from .simulator import simulate


def _version() -> str:
    # importlib.metadata costs ~0.1 s to import: only when the version is asked for
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("uwbphase")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0.0.0+unknown"


def __getattr__(name: str):
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'uwbphase' has no attribute {name!r}")
    value = getattr(_importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public API, the module's dunders and the subpackages loaded so far (no helpers)."""
    names = set(__all__) | {"__version__"}
    for key, value in globals().items():
        if (key.startswith("__") and key.endswith("__")) or (
            not key.startswith("_") and isinstance(value, _types.ModuleType)
        ):
            names.add(key)
    return sorted(names - {"__getattr__", "__dir__", "__builtins__"})


__all__ = [
    "STAGES",
    "SPEED_OF_LIGHT_AIR_MPS",
    "CfarConfig",
    "ConcurrentUseError",
    "ConfigError",
    "Detections",
    "Estimate",
    "FilterConfig",
    "GroundTruth",
    "ImportFormatError",
    "InputError",
    "LosConfig",
    "OutputError",
    "ParticleFilter",
    "PhaseConfig",
    "PipelineConfig",
    "Ranger",
    "Recording",
    "RecordingFormatError",
    "ReliabilityConfig",
    "Track",
    "TrackState",
    "TrackingConfig",
    "CalibrationConfig",
    "UpsampleConfig",
    "UwbPhaseError",
    "bistatic_path_m",
    "cfar_detect",
    "confidence",
    "distance_from_path_m",
    "find_los",
    "load_config",
    "open_recording",
    "read_decaranging",
    "read_recording",
    "simulate",
    "track",
    "upsample",
    "wavelength_m",
    "write_recording",
    "write_track_csv",
]
