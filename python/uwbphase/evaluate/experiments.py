"""The experiments of the paper's section VI on recordings with ground truth.

A :class:`Configuration` names one way of running the ranging pipeline over a recording
(method, stages, channels, decimation). :func:`run_experiments` runs a set of configurations
over a set of recordings, ``runs`` times with seeds ``0..runs-1`` for the stochastic (particle
filter) configurations and once (seed 0) for the deterministic ones (Giurea et al., CFAR
stage A), computes the errors of every run against the ground truth
(:mod:`uwbphase.evaluate.metrics`) and pools them per configuration, over runs and recordings,
as the paper does ("error statistics computed over all runs pooled").

Channel ablation (paper VI-D): the full system on channel 5 only, channel 9 only, and on both
channels decimated to the single-channel capture rate. The recordings interleave the channels
5, 9, 5, 9, ... at 125 Hz (62.5 Hz per channel); decimation keeps the capture *pairs*
``i`` with ``(i // 2) % 2 == 0`` (captures 0, 1, 4, 5, 8, 9, ...), i.e. one (ch 5, ch 9) pair
out of every two: each channel keeps every other one of its captures (31.25 Hz each, 62.5 Hz in
total, the rate of a single-channel configuration) and the two channels of a pair stay 8 ms
apart as in the original. :func:`decimation_rates` reports the per-channel rates before and
after so the claim is checked on the data (the report prints them).

Parallelism: the (recording, configuration, seed) jobs are spread over local processes, or a
Dask cluster given its scheduler address, by :func:`uwbphase.parallel.map_jobs`. Recordings
reach the workers once per worker, by file path (each
worker reads and caches the file) or, for in-memory recordings, as initializer arguments
(pickled once per worker, not once per job). Every job is a pure function of (recording,
configuration, seed), so a parallel run gives exactly the results of a serial one
(``workers=1`` runs serially in-process).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..parallel import map_jobs
from ..progress import ProgressBar
from .metrics import (
    PAPER_PER_CHANNEL_RATE_HZ,
    ErrorStats,
    SpeedBin,
    ambiguity_limits_mps,
    speed_bins,
    stats_by_speed,
    track_errors,
    truth_speed_mps,
)

ProgressFn = Callable[[int, int], None]

# ---------------------------------------------------------------------------------------------
# configurations


@dataclass(frozen=True)
class Configuration:
    """One way of running the pipeline over a recording."""

    label: str
    method: str = "pipeline"  # "pipeline" | "giurea"
    stages: str = "ABCD"  # ignored for method "giurea"
    channels: tuple[int, ...] | None = None  # None: every channel of the recording
    decimate: bool = False  # keep capture pairs i with (i // 2) % 2 == 0
    key: str = ""  # short identifier (JSON keys, file names)
    #: "" runs the shared pipeline configuration; "paper" the paper's exact filter
    #: (``PipelineConfig.paper()``: Table II with uwbphase's extensions switched off)
    preset: str = ""

    @property
    def deterministic(self) -> bool:
        """No particle filter: one run is enough (Giurea et al. and the CFAR baseline A)."""
        return self.method == "giurea" or self.stages == "A"

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "key": self.key,
            "method": self.method,
            "stages": None if self.method == "giurea" else self.stages,
            "channels": list(self.channels) if self.channels is not None else None,
            "decimate": self.decimate,
            "preset": self.preset or "default",
            "deterministic": self.deterministic,
        }


GIUREA = Configuration("Giurea et al.", method="giurea", stages="A", key="giurea")
#: the paper's CFAR baseline: its cell-averaging CFAR and highest-SNR peak (the default's side
#: test finds near targets for the tracker, but its strongest peak alone can be the robot's own
#: floor echo: docs/robustness.md)
CFAR = Configuration("CFAR baseline (A)", stages="A", key="A", preset="paper")
PF = Configuration("PF (A+D)", stages="AD", key="AD")
PF_PHASE = Configuration("PF + phase (A+B+D)", stages="ABD", key="ABD")
FULL = Configuration("PF + phase + gating (A+B+C+D)", stages="ABCD", key="ABCD")
PF_PAPER = Configuration("PF (A+D), paper's filter", stages="AD", key="AD_paper", preset="paper")
PF_PHASE_PAPER = Configuration(
    "PF + phase (A+B+D), paper's filter", stages="ABD", key="ABD_paper", preset="paper"
)
FULL_PAPER = Configuration(
    "PF + phase + gating (A+B+C+D), paper's filter", stages="ABCD", key="ABCD_paper", preset="paper"
)

#: Table III of the paper, in its order, then the same filter rows with the paper's exact
#: filter (the rows above use uwbphase's default configuration, see docs/architecture.md).
MAIN_CONFIGURATIONS: tuple[Configuration, ...] = (
    GIUREA,
    CFAR,
    PF,
    PF_PHASE,
    FULL,
    PF_PAPER,
    PF_PHASE_PAPER,
    FULL_PAPER,
)

#: Fig. channel ablation: the full system per channel and on both channels at 62.5 Hz total.
CHANNEL_CONFIGURATIONS: tuple[Configuration, ...] = (
    Configuration("CH5 only (A+B+C+D)", stages="ABCD", channels=(5,), key="ch5"),
    Configuration("CH9 only (A+B+C+D)", stages="ABCD", channels=(9,), key="ch9"),
    Configuration("CH5+CH9 at 62.5 Hz (A+B+C+D)", stages="ABCD", decimate=True, key="ch59_62hz"),
)

#: The paper's numbers (Table III, cm), keyed by configuration key.
PAPER_MAIN_TABLE: dict[str, dict[str, float]] = {
    "giurea": {"mae_cm": 16.97, "medae_cm": 8.44, "ae90_cm": 29.11, "std_cm": 36.93},
    "A": {"mae_cm": 16.11, "medae_cm": 6.09, "ae90_cm": 27.21, "std_cm": 40.01},
    "AD": {"mae_cm": 3.27, "medae_cm": 2.34, "ae90_cm": 6.60, "std_cm": 3.89},
    "ABD": {"mae_cm": 2.70, "medae_cm": 1.81, "ae90_cm": 4.45, "std_cm": 6.54},
    "ABCD": {"mae_cm": 2.48, "medae_cm": 1.69, "ae90_cm": 4.76, "std_cm": 3.39},
}
for _k in ("AD", "ABD", "ABCD"):
    PAPER_MAIN_TABLE[f"{_k}_paper"] = PAPER_MAIN_TABLE[_k]
#: Paper VI-D, MedAE (cm) of the channel ablation.
PAPER_CHANNEL_MEDAE_CM: dict[str, float] = {"ch5": 3.7, "ch9": 4.0, "ch59_62hz": 2.2}
#: Paper VI-C, MedAE (cm) on the fine-motion trajectory (the paper gives no CFAR/Giurea value).
PAPER_FINE_MOTION_MEDAE_CM: dict[str, float] = {"AD": 2.3, "ABD": 1.3, "ABCD": 1.2}
#: Paper VI-E: the full system in the phase-ambiguous region of the fastest trajectory.
PAPER_HIGH_SPEED_CM: dict[str, float] = {"medae_cm": 1.68, "mae_cm": 1.69, "ae90_cm": 2.97}
#: Paper VI-E: MedAE stays below this in every speed bin.
PAPER_SPEED_BIN_MEDAE_BOUND_CM = 2.2


def decimation_mask(n_captures: int) -> np.ndarray:
    """Boolean mask keeping the capture pairs ``i`` with ``(i // 2) % 2 == 0``."""
    i = np.arange(int(n_captures))
    return (i // 2) % 2 == 0


def channel_rates_hz(t_s: np.ndarray, channel: np.ndarray) -> dict[int, float]:
    """Mean capture rate per channel: (captures - 1) / (last - first time)."""
    t = np.asarray(t_s, dtype=np.float64)
    ch = np.asarray(channel)
    out: dict[int, float] = {}
    for c in np.unique(ch):
        tc = t[ch == c]
        span = tc[-1] - tc[0] if tc.size > 1 else 0.0
        out[int(c)] = float((tc.size - 1) / span) if span > 0 else math.nan
    return out


def decimation_rates(t_s: np.ndarray, channel: np.ndarray) -> dict[str, dict[int, float]]:
    """Per-channel rates before and after :func:`decimation_mask` (the check that decimation
    keeps both channels at half their rate)."""
    keep = decimation_mask(len(t_s))
    return {
        "before_hz": channel_rates_hz(t_s, channel),
        "after_hz": channel_rates_hz(np.asarray(t_s)[keep], np.asarray(channel)[keep]),
    }


# ---------------------------------------------------------------------------------------------
# progress


#: The package's stderr progress bar (``bar(done, total)``; silent off a TTY except the last line).
StderrProgress = ProgressBar


# ---------------------------------------------------------------------------------------------
# workers

Source = Any  # a uwbphase.io.Recording or a path to one

_W_SOURCES: list[Source] = []
_W_CACHE: dict[int, Any] = {}
_W_TRACK: Callable[..., Any] | None = None
_W_CONFIG: Any = None
_W_EXCLUDE_S = 1.0


def _init_worker(
    sources: Sequence[Source],
    track_fn: Callable[..., Any] | None,
    pipeline_config: Any,
    exclude_s: float,
) -> None:
    global _W_SOURCES, _W_TRACK, _W_CONFIG, _W_EXCLUDE_S
    _W_SOURCES = list(sources)
    _W_CACHE.clear()
    _W_TRACK = track_fn
    _W_CONFIG = pipeline_config
    _W_EXCLUDE_S = exclude_s


def _recording(index: int) -> Any:
    rec = _W_CACHE.get(index)
    if rec is None:
        src = _W_SOURCES[index]
        if isinstance(src, (str, os.PathLike)):
            from ..io import read_recording

            rec = read_recording(src)
        else:
            rec = src
        _W_CACHE[index] = rec
    return rec


def _default_track() -> Callable[..., Any]:
    from ..pipeline import track

    return track


@dataclass(frozen=True)
class JobResult:
    """One (recording, configuration, seed) run: the errors of its valid rows, and its track."""

    recording: int
    config: int
    seed: int
    error_m: np.ndarray  # signed errors of the valid rows
    speed_mps: np.ndarray  # truth speed of the valid rows
    std_m: np.ndarray  # the track's std_m at the valid rows (NaN: none reported)
    t_s: np.ndarray  # every track row
    distance_m: np.ndarray  # every track row
    wall_s: float


def _run_job(job: tuple[int, int, int, Configuration]) -> JobResult:
    rec_i, cfg_i, seed, cfg = job
    t0 = time.perf_counter()
    rec = _recording(rec_i)
    if cfg.decimate:
        rec = rec.select(decimation_mask(rec.n_captures))
    track_fn = _W_TRACK if _W_TRACK is not None else _default_track()
    pipeline_config = _W_CONFIG
    if cfg.preset == "paper":
        from ..config import PipelineConfig

        pipeline_config = PipelineConfig.paper()
    tr = track_fn(
        rec,
        pipeline_config,
        stages=cfg.stages,
        method=cfg.method,
        channels=list(cfg.channels) if cfg.channels is not None else None,
        seed=seed,
    )
    gt = rec.ground_truth
    errs = track_errors(tr.t_s, tr.distance_m, gt.t_s, gt.distance_m, exclude_s=_W_EXCLUDE_S)
    std_m = getattr(tr, "std_m", None)
    std_m = np.full(tr.t_s.shape, np.nan) if std_m is None else np.asarray(std_m, np.float64)
    return JobResult(
        rec_i,
        cfg_i,
        seed,
        errs.valid_error_m,
        errs.valid_speed_mps,
        std_m[errs.valid],
        np.asarray(tr.t_s, dtype=np.float64),
        np.asarray(tr.distance_m, dtype=np.float64),
        time.perf_counter() - t0,
    )


# ---------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class RecordingInfo:
    name: str
    duration_s: float
    n_captures: int
    channel_rates_hz: dict[int, float]
    max_speed_mps: float
    range_m: tuple[float, float]
    onset_s: float
    #: the recording's ``source`` attribute (device, simulator and scene)
    source: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "duration_s": self.duration_s,
            "n_captures": self.n_captures,
            "channel_rates_hz": {str(k): v for k, v in self.channel_rates_hz.items()},
            "max_speed_mps": self.max_speed_mps,
            "range_m": list(self.range_m),
            "motion_onset_s": self.onset_s,
            "source": self.source,
        }


@dataclass
class ExperimentResults:
    """Everything measured by :func:`run_experiments` (errors kept for the plots)."""

    configs: list[Configuration]
    recordings: list[RecordingInfo]
    runs: int
    exclude_s: float
    limits_mps: dict[int, float]
    bins: list[SpeedBin]
    #: (recording index, config index) -> list of JobResult (one per seed, in seed order)
    jobs: dict[tuple[int, int], list[JobResult]] = field(default_factory=dict)
    decimation: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    fine_motion: int | None = None  # recording index
    high_speed: int | None = None  # recording index

    # -- pooled arrays ----------------------------------------------------------------------
    def config_index(self, key_or_label: str) -> int:
        for i, c in enumerate(self.configs):
            if key_or_label in (c.key, c.label):
                return i
        raise KeyError(key_or_label)

    def has(self, key: str) -> bool:
        return any(key in (c.key, c.label) for c in self.configs)

    def errors(self, cfg: int, recordings: Sequence[int] | None = None) -> np.ndarray:
        recs = range(len(self.recordings)) if recordings is None else recordings
        parts = [j.error_m for r in recs for j in self.jobs.get((r, cfg), [])]
        return np.concatenate(parts) if parts else np.zeros(0)

    def speeds(self, cfg: int, recordings: Sequence[int] | None = None) -> np.ndarray:
        recs = range(len(self.recordings)) if recordings is None else recordings
        parts = [j.speed_mps for r in recs for j in self.jobs.get((r, cfg), [])]
        return np.concatenate(parts) if parts else np.zeros(0)

    def stats(self, cfg: int, recordings: Sequence[int] | None = None) -> ErrorStats:
        return ErrorStats.from_errors(self.errors(cfg, recordings))

    def normalised_errors(self, cfg: int, recordings: Sequence[int] | None = None) -> np.ndarray:
        """|error| / std_m of the valid rows that report a std_m (empty: none do)."""
        recs = range(len(self.recordings)) if recordings is None else recordings
        jobs = [j for r in recs for j in self.jobs.get((r, cfg), [])]
        if not jobs:
            return np.zeros(0)
        e = np.concatenate([j.error_m for j in jobs])
        s = np.concatenate([j.std_m for j in jobs])
        ok = np.isfinite(s) & np.isfinite(e) & (s > 0)
        return np.abs(e[ok]) / s[ok]

    def coverage(self, cfg: int, recordings: Sequence[int] | None = None) -> float:
        """Share of the valid rows with a std_m whose error lies within +-1.645 std_m (0.9
        if std_m is an honest Gaussian spread); NaN when the configuration reports none."""
        z = self.normalised_errors(cfg, recordings)
        return float(np.mean(z <= 1.645)) if z.size else math.nan

    def speed_stats(
        self, cfg: int, recordings: Sequence[int] | None = None
    ) -> dict[str, ErrorStats]:
        return stats_by_speed(self.errors(cfg, recordings), self.speeds(cfg, recordings), self.bins)

    def region_stats(self, cfg: int, rec: int, min_speed_mps: float) -> ErrorStats:
        e, s = self.errors(cfg, [rec]), self.speeds(cfg, [rec])
        return ErrorStats.from_errors(e[s > min_speed_mps])

    def track(self, rec: int, cfg: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray] | None:
        for j in self.jobs.get((rec, cfg), []):
            if j.seed == seed:
                return j.t_s, j.distance_m
        return None

    # -- summary ----------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """All numbers, JSON-friendly (keys: configuration keys)."""
        main = [i for i, c in enumerate(self.configs) if c in MAIN_CONFIGURATIONS]
        chan = [i for i, c in enumerate(self.configs) if c in CHANNEL_CONFIGURATIONS]
        other = [i for i in range(len(self.configs)) if i not in main and i not in chan]
        out: dict[str, Any] = {
            "configurations": {c.key: c.to_dict() for c in self.configs},
            "recordings": [r.to_dict() for r in self.recordings],
            "ambiguity_limits_mps": {str(k): v for k, v in self.limits_mps.items()},
            "speed_bins": [
                {
                    "label": b.label,
                    "low_mps": b.low_mps,
                    "high_mps": None if math.isinf(b.high_mps) else b.high_mps,
                }
                for b in self.bins
            ],
            "main": {self.configs[i].key: self.stats(i).to_dict() for i in main + other},
            "channel_ablation": {self.configs[i].key: self.stats(i).to_dict() for i in chan},
            # share of errors within +-1.645 std_m (None: no std_m reported)
            "coverage_1645": {
                c.key: (None if math.isnan(cov) else cov)
                for c, cov in ((c, self.coverage(i)) for i, c in enumerate(self.configs))
            },
            "speed": {
                self.configs[i].key: {k: v.to_dict() for k, v in self.speed_stats(i).items()}
                for i in range(len(self.configs))
            },
            "per_recording": {
                r.name: {c.key: self.stats(i, [k]).to_dict() for i, c in enumerate(self.configs)}
                for k, r in enumerate(self.recordings)
            },
            "decimation": self.decimation,
        }
        if self.fine_motion is not None:
            fm = self.fine_motion
            out["fine_motion"] = {
                "recording": self.recordings[fm].name,
                "configs": {
                    c.key: self.stats(i, [fm]).to_dict() for i, c in enumerate(self.configs)
                },
            }
        if self.high_speed is not None:
            hs = self.high_speed
            lo, hi = min(self.limits_mps.values()), max(self.limits_mps.values())
            out["high_speed"] = {
                "recording": self.recordings[hs].name,
                "max_speed_mps": self.recordings[hs].max_speed_mps,
                "above_all_limits_mps": hi,
                "above_any_limit_mps": lo,
                "above_all": {
                    c.key: self.region_stats(i, hs, hi).to_dict()
                    for i, c in enumerate(self.configs)
                },
                "above_any": {
                    c.key: self.region_stats(i, hs, lo).to_dict()
                    for i, c in enumerate(self.configs)
                },
            }
        return out


@dataclass(frozen=True)
class _Meta:
    """What the main process needs of a recording: capture times, channels, truth."""

    t_s: np.ndarray
    channel: np.ndarray
    channels: dict[int, float]
    ground_truth: Any
    source: str = ""


def _info(name: str, rec: _Meta) -> RecordingInfo:
    gt = rec.ground_truth
    speed = truth_speed_mps(gt.t_s, gt.distance_m)
    d = np.asarray(gt.distance_m, dtype=np.float64)
    fin = d[np.isfinite(d)]
    from .metrics import motion_onset_s

    return RecordingInfo(
        name=name,
        duration_s=float(rec.t_s[-1] - rec.t_s[0]) if len(rec.t_s) else 0.0,
        n_captures=int(len(rec.t_s)),
        channel_rates_hz=channel_rates_hz(rec.t_s, rec.channel),
        max_speed_mps=float(np.nanmax(speed)) if np.any(np.isfinite(speed)) else math.nan,
        range_m=(float(fin.min()), float(fin.max())) if fin.size else (math.nan, math.nan),
        onset_s=motion_onset_s(gt.t_s, gt.distance_m),
        source=rec.source,
    )


def is_fine_motion(name: str, source: str = "") -> bool:
    """Whether a recording's name or ``source`` metadata says it is a fine-motion trial
    ("fine-motion", "fine motion", "fine_motion"; the simulator writes "scene fine-motion")."""
    text = f"{name} {source}".lower().replace("_", "-").replace(" ", "-")
    return "fine-motion" in text


def _pick_fine_motion(infos: Sequence[RecordingInfo]) -> int | None:
    """The fine-motion trajectory: the first recording whose name or source metadata says so.
    None if none does: comparing an arbitrary recording with the paper's fine-motion numbers
    (the smallest distance span once picked a 4.25 m approach) would be a wrong answer."""
    for i, r in enumerate(infos):
        if is_fine_motion(r.name, r.source):
            return i
    return None


def _pick_high_speed(infos: Sequence[RecordingInfo]) -> int | None:
    speeds = [(r.max_speed_mps, i) for i, r in enumerate(infos) if math.isfinite(r.max_speed_mps)]
    return max(speeds)[1] if speeds else None


def run_experiments(
    sources: Sequence[Source],
    configs: Sequence[Configuration] = MAIN_CONFIGURATIONS + CHANNEL_CONFIGURATIONS,
    *,
    runs: int = 20,
    names: Sequence[str] | None = None,
    pipeline_config: Any = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: ProgressFn | None = None,
    exclude_s: float = 1.0,
    track_fn: Callable[..., Any] | None = None,
    fine_motion: str | None = None,
    high_speed: str | None = None,
) -> ExperimentResults:
    """Run every configuration over every recording (paths or ``Recording`` objects with
    ground truth) and collect the errors.

    ``runs``: seeds ``0..runs-1`` for particle-filter configurations, seed 0 only for the
    deterministic ones. ``track_fn`` defaults to :func:`uwbphase.pipeline.track` (must be a
    module-level function for ``workers > 1``). ``fine_motion`` / ``high_speed`` name the
    recordings of those analyses (default: auto, see :func:`_pick_fine_motion` and the
    recording with the highest truth speed).
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if not sources:
        raise ValueError("no recordings given")
    configs = list(configs)
    t_start = time.perf_counter()
    # main-process view of the recordings (truth and metadata; paths are read here once)
    recs: list[Any] = []
    for src in sources:
        if isinstance(src, (str, os.PathLike)):
            from ..io import open_recording

            with open_recording(src) as reader:  # metadata and truth only, not the CIRs
                recs.append(
                    _Meta(
                        reader.t_s,
                        reader.channel,
                        dict(reader.channels),
                        reader.ground_truth,
                        reader.source,
                    )
                )
        else:
            recs.append(
                _Meta(src.t_s, src.channel, dict(src.channels), src.ground_truth, src.source)
            )
    if names is None:
        names = [
            Path(s).stem if isinstance(s, (str, os.PathLike)) else f"recording{i}"
            for i, s in enumerate(sources)
        ]
    names = list(names)
    for name, rec in zip(names, recs, strict=True):
        if rec.ground_truth is None:
            raise ValueError(f"{name}: recording has no ground truth")
    infos = [_info(n, r) for n, r in zip(names, recs, strict=True)]

    freqs = dict(recs[0].channels)
    rates = [v for i in infos for v in i.channel_rates_hz.values() if math.isfinite(v)]
    per_channel_rate = float(np.median(rates)) if rates else PAPER_PER_CHANNEL_RATE_HZ
    limits = ambiguity_limits_mps(freqs, per_channel_rate)
    bins = speed_bins(limits)

    jobs: list[tuple[int, int, int, Configuration]] = []
    # stochastic jobs first: the long ones, so the pool ends evenly
    for ci, cfg in sorted(enumerate(configs), key=lambda x: x[1].deterministic):
        seeds = [0] if cfg.deterministic else list(range(runs))
        for seed in seeds:
            for ri in range(len(recs)):
                jobs.append((ri, ci, seed, cfg))

    worker_sources = list(sources)
    results = map_jobs(
        _run_job,
        jobs,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        initializer=_init_worker,
        initargs=(worker_sources, track_fn, pipeline_config, exclude_s),
    )
    _init_worker([], None, None, 1.0)  # drop the in-process references of a serial run

    by_key: dict[tuple[int, int], list[JobResult]] = {}
    for res in sorted(results, key=lambda j: (j.recording, j.config, j.seed)):
        by_key.setdefault((res.recording, res.config), []).append(res)

    deci: dict[str, Any] = {}
    if any(c.decimate for c in configs):
        for n, r in zip(names, recs, strict=True):
            rates_ba = decimation_rates(r.t_s, r.channel)
            deci[n] = {k: {str(c): v for c, v in d.items()} for k, d in rates_ba.items()}

    def _find(name: str | None) -> int | None:
        if name is None:
            return None
        if name not in names:
            raise ValueError(f"unknown recording {name!r}; have {names}")
        return names.index(name)

    return ExperimentResults(
        configs=configs,
        recordings=infos,
        runs=runs,
        exclude_s=exclude_s,
        limits_mps=limits,
        bins=bins,
        jobs=by_key,
        decimation=deci,
        wall_s=time.perf_counter() - t_start,
        fine_motion=_find(fine_motion) if fine_motion else _pick_fine_motion(infos),
        high_speed=_find(high_speed) if high_speed else _pick_high_speed(infos),
    )


__all__ = [
    "CFAR",
    "CHANNEL_CONFIGURATIONS",
    "FULL",
    "GIUREA",
    "MAIN_CONFIGURATIONS",
    "PAPER_CHANNEL_MEDAE_CM",
    "PAPER_FINE_MOTION_MEDAE_CM",
    "PAPER_HIGH_SPEED_CM",
    "PAPER_MAIN_TABLE",
    "PF",
    "PF_PHASE",
    "Configuration",
    "ExperimentResults",
    "JobResult",
    "RecordingInfo",
    "StderrProgress",
    "channel_rates_hz",
    "decimation_mask",
    "decimation_rates",
    "run_experiments",
]
