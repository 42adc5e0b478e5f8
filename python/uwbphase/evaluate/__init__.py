"""Evaluation layer: error metrics, the paper's section VI experiments, report and figures.

``metrics`` is pure numpy; ``experiments`` runs pipeline configurations over recordings with
ground truth; ``report`` and ``plots`` turn the results into ``report.md``, ``metrics.json``
and PNG figures; ``demo`` is the ``uwbphase demo`` job, ``evaluation`` the ``uwbphase evaluate``
job, and ``staging`` the staged report directory both write.
"""

from __future__ import annotations

from .experiments import (
    CHANNEL_CONFIGURATIONS,
    MAIN_CONFIGURATIONS,
    Configuration,
    ExperimentResults,
    StderrProgress,
    decimation_mask,
    run_experiments,
)
from .metrics import (
    ErrorStats,
    TrackErrors,
    ambiguity_limits_mps,
    motion_onset_s,
    speed_bins,
    track_errors,
    truth_speed_mps,
)

__all__ = [
    "CHANNEL_CONFIGURATIONS",
    "MAIN_CONFIGURATIONS",
    "Configuration",
    "ErrorStats",
    "ExperimentResults",
    "StderrProgress",
    "TrackErrors",
    "ambiguity_limits_mps",
    "decimation_mask",
    "motion_onset_s",
    "run_experiments",
    "speed_bins",
    "track_errors",
    "truth_speed_mps",
]
