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

__all__ = [
    "OFF_M",
    "RobustnessRow",
    "acquire_time_s",
    "coverage",
    "crops",
    "evaluation_mask",
    "hard_scene_row",
    "robustness_summary",
    "row_for",
    "start_anywhere_row",
]

#: A sample farther than this from the truth is off target.
OFF_M = 0.20
#: The error a missing estimate counts as, m (off; finite, so that quantiles stay defined).
MISSING_M = 1e3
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
        errs.append(np.where(np.isfinite(e[m]), e[m], MISSING_M))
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


def hard_scene_row(name: str, config=None, seed: int = 0) -> RobustnessRow:
    """One hard scene (uwbphase.simulator.hard) tracked with ``config``: its table row."""
    from ..pipeline import track
    from ..simulator.hard import simulate_hard

    rec, scene = simulate_hard(name)
    trk = track(rec, config, seed=seed)
    truth = rec.ground_truth.distance_at(rec.t_s)
    return row_for(name, [(rec.t_s, trk.distance_m, truth, float(rec.t_s[0]), scene.occlusions_s)])


def start_anywhere_row(
    recordings: Sequence[Recording], n_offsets: int = 20, config=None
) -> RobustnessRow:
    """Tracking started at ``n_offsets`` moments of every recording, pooled into one row."""
    from ..pipeline import track

    def run(rec: Recording) -> np.ndarray:
        return track(rec, config, seed=0).distance_m

    runs = [run_cropped(rec, s, run) for rec in recordings for s in crops(rec, n_offsets)]
    return row_for(f"start at {n_offsets} moments of {len(recordings)} trajectories", runs)


def coverage(recordings: Sequence[Recording], config=None) -> float:
    """Fraction of estimates within +-1.645 std_m of the truth (90 % if std_m is honest),
    after the first second, over ``recordings`` tracked from their start."""
    from ..pipeline import track

    inside, total = 0, 0
    for rec in recordings:
        trk = track(rec, config, seed=0)
        truth = rec.ground_truth.distance_at(trk.t_s)
        ok = (trk.t_s >= trk.t_s[0] + SETTLE_S) & np.isfinite(trk.distance_m) & np.isfinite(truth)
        inside += int(np.sum(np.abs(trk.distance_m - truth)[ok] <= 1.645 * trk.std_m[ok]))
        total += int(np.sum(ok))
    return inside / total if total else float("nan")


def robustness_summary(
    recordings: Sequence[Recording], scenes: Sequence[str], n_offsets: int, config=None
) -> dict:
    """The demo report's robustness section: rows of the hard scenes and of the start-anywhere
    crops, and the coverage of std_m."""
    rows = [hard_scene_row(n, config) for n in scenes]
    if recordings:
        rows.append(start_anywhere_row(recordings, n_offsets, config))
    return {
        "rows": [r.to_dict() for r in rows],
        "coverage_1645": coverage(recordings, config) if recordings else None,
    }
