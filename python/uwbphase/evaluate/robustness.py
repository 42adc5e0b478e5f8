"""Robustness evaluation: the hard scenes and "start at any moment" (docs/robustness.md).

Errors are taken from one second after tracking starts, and outside each occlusion plus the
second after it. A sample counts as off when its estimate is more than 20 cm from the truth or
missing (NaN: a tracker that says nothing is not on target). The time to (re-)acquire is the
time from the start, or from an occlusion's end, until the estimate is within 20 cm and stays
within it for a second.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..io import Recording

__all__ = ["RobustnessRow", "OFF_M", "evaluation_mask", "acquire_time_s", "row_for", "crops"]

#: A sample farther than this from the truth is off target.
OFF_M = 0.20
#: Seconds after the start (and after each occlusion) left out of the error statistics.
SETTLE_S = 1.0


@dataclass(frozen=True)
class RobustnessRow:
    """One line of the robustness table."""

    scene: str
    n_samples: int
    medae_cm: float
    ae90_cm: float
    off_percent: float
    reacquire_s: float  # worst time to (re-)acquire, s (inf: never)

    def to_dict(self) -> dict[str, float | int | str]:
        return {
            k: (v if np.isfinite(v) else None) if isinstance(v, float) else v
            for k, v in self.__dict__.items()
        }


def evaluation_mask(
    t_s: np.ndarray, start_s: float, occlusions_s: Sequence[tuple[float, float]] = ()
) -> np.ndarray:
    """True where a sample is scored: after start + 1 s, outside occlusion + 1 s."""
    keep = t_s >= start_s + SETTLE_S
    for on, off in occlusions_s:
        keep &= ~((t_s >= on) & (t_s < off + SETTLE_S))
    return keep


def acquire_time_s(t_s: np.ndarray, abs_error_m: np.ndarray, from_s: float) -> float:
    """Seconds from ``from_s`` until the error is within OFF_M and stays so for SETTLE_S."""
    ok = np.where(np.isfinite(abs_error_m), abs_error_m <= OFF_M, False)
    idx = np.flatnonzero(t_s >= from_s)
    for k in idx:
        if not ok[k]:
            continue
        window = (t_s >= t_s[k]) & (t_s <= t_s[k] + SETTLE_S)
        if np.all(ok[window]) and t_s[-1] >= t_s[k] + SETTLE_S:
            return float(t_s[k] - from_s)
    return float("inf")


def row_for(
    name: str,
    runs: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, float, Sequence[tuple[float, float]]]],
) -> RobustnessRow:
    """Pool runs of ``(t_s, estimate_m, truth_m, start_s, occlusions_s)`` into one row."""
    errs, worst = [], 0.0
    for t, est, truth, start, occl in runs:
        e = np.abs(est - truth)
        m = evaluation_mask(t, start, occl)
        errs.append(np.where(np.isfinite(e[m]), e[m], np.inf))
        for t0 in (start, *[off for _, off in occl]):
            worst = max(worst, acquire_time_s(t, e, t0))
    e = np.concatenate(errs) if errs else np.zeros(0)
    if e.size == 0:
        return RobustnessRow(name, 0, np.nan, np.nan, np.nan, worst)
    return RobustnessRow(
        name,
        int(e.size),
        100.0 * float(np.median(e)),
        100.0 * float(np.quantile(e, 0.9)),
        100.0 * float(np.mean(e > OFF_M)),
        worst,
    )


def crops(rec: Recording, n_offsets: int = 20, min_left_s: float = 3.0) -> list[float]:
    """``n_offsets`` start times spread evenly over the recording, leaving ``min_left_s``."""
    t0, t1 = float(rec.t_s[0]), float(rec.t_s[-1]) - min_left_s
    return [t0 + (t1 - t0) * k / max(n_offsets - 1, 1) for k in range(n_offsets)] if t1 > t0 else []


def run_cropped(
    rec: Recording, start_s: float, track: Callable[[Recording], np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, tuple]:
    """Tracks ``rec`` from ``start_s`` on; returns one run for :func:`row_for`."""
    sub = rec.select(np.flatnonzero(rec.t_s >= start_s))
    est = track(sub)
    truth = sub.ground_truth.distance_at(sub.t_s)
    return sub.t_s, est, truth, start_s, ()
