"""Pipeline configuration: frozen dataclasses, the paper's values (Table II) plus extensions.

A configuration is data. It loads from TOML with one table per stage::

    stages = "ABCD"

    [cfar]
    threshold = 1.7

    [filter]
    n_particles = 1000
    phase_std_rad = 0.04

    [reliability]
    slope_per_db = 0.3
    midpoint_db = 5.0

    [reliability.channel.9]      # per-channel override of the sigmoid
    midpoint_db = 6.0

    [phase]
    association_gate_m = 0.15
    continuity_bins = inf        # inf: off (the paper)

    [radar]
    target_normal = [0.966, 0.259, 0.0]   # the target plane's normal (default: the
                                          # recording's, else +x)

The defaults are the paper's values plus the robustness extensions of docs/architecture.md
(Student-t range mixture over CFAR candidates, offset diffusion, delayed initialisation, phase
target association and continuity); ``PipelineConfig.paper()`` is the paper's exact Table II.

Every value is validated on construction; errors name the field and what was expected.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import os
import stat
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError

#: The pipeline stage combinations the paper evaluates (A amplitude, B phase, C reliability
#: gating, D particle-filter fusion).
STAGES = ("A", "AD", "ABD", "ABCD")


def _check(cond: bool, where: str, what: str) -> None:
    if not cond:
        raise ConfigError(f"{where}: {what}")


def _flag(obj: Any, where: str) -> None:
    value = getattr(obj, where.split(".")[-1])
    _check(isinstance(value, bool), where, f"expected true or false, got {value!r}")


def _fraction(obj: Any, where: str) -> None:
    value = getattr(obj, where.split(".")[-1])
    _check(
        isinstance(value, (int, float)) and not isinstance(value, bool) and 0 <= value < 1,
        where,
        f"expected a fraction in [0, 1), got {value!r}",
    )


def _is_number(value: Any) -> bool:
    """A real number: int or float (numpy's too), never a bool (true is not 1.0)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def _is_int(value: Any) -> bool:
    """An integer, never a bool and never a float (5.7 is not 5)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _in(value: Any, lo: float, hi: float) -> bool:
    return _is_number(value) and lo <= value <= hi


# Physical bounds of the parameters. A value outside them is a typo or a hostile file, never a
# tuning: each bound is far beyond any UWB radar's use (one CIR sample is ~30 cm of path, a
# wavelength ~4 cm), and inside them the core's log-domain weights stay finite (tested).
MAX_LENGTH_M = 100.0  # noise and spread of a distance
MAX_SPEED_MPS = 100.0
MAX_BINS = 16384.0  # the longest UWB accumulator
MAX_DB = 1000.0
MIN_STD_M = 1e-4  # 0.1 mm: below this a range likelihood is a delta and the weights degenerate


def _positive(obj: Any, *names: str, hi: float = math.inf, lo: float = 0.0) -> None:
    """Each field is a finite number in (lo, hi] (lo > 0: in [lo, hi])."""
    for name in names:
        value = getattr(obj, name)
        ok = _is_number(value) and math.isfinite(value) and value > 0 and lo <= value <= hi
        bounds = "" if hi == math.inf else f" in [{lo:g}, {hi:g}]" if lo else f" <= {hi:g}"
        _check(
            ok,
            f"{type(obj).__name__}.{name}",
            f"expected a positive finite number{bounds}, got {value!r}",
        )


@dataclass(frozen=True)
class UpsampleConfig:
    """CIR preprocessing: natural cubic spline upsampling."""

    factor: int = 4

    def __post_init__(self) -> None:
        _check(
            _is_int(self.factor) and 1 <= self.factor <= 64,
            "upsample.factor",
            f"expected an integer in [1, 64], got {self.factor!r}",
        )


@dataclass(frozen=True)
class CfarConfig:
    """CA-CFAR on the upsampled magnitude; cell counts in original CIR bins."""

    guard_bins: int = 1
    reference_bins: int = 6
    threshold: float = 1.7
    #: moving-average length over upsampled cells before detection; 1 = none (the paper's 1)
    smoothing: int = 1
    #: masking: where one reference window's mean exceeds this many times the other's, the
    #: noise is the quieter side's (variability-index CFAR's mean-ratio test; 0: off, the paper)
    side_ratio: float = 4.0
    #: merged echoes: a qualifying peak wider than a single pulse (its width learned from the
    #: LOS's leading side) is fitted with two pulses, which replace it when each passes the
    #: threshold (a reflector just in front of the target; false: the paper)
    resolve_merged: bool = True
    #: the radar's own echoes (the LOS's tail, its floor bounce), learnt per channel as a
    #: LOS-referenced template while the track moves, are subtracted before CFAR and the
    #: phase read, and a LOS peak merged with a later echo is put where the LOS follows the
    #: first-path index (a target at 0.5-0.8 m; false: the paper)
    subtract_own_echoes: bool = True

    def __post_init__(self) -> None:
        _flag(self, "cfar.resolve_merged")
        _flag(self, "cfar.subtract_own_echoes")
        _check(
            isinstance(self.side_ratio, (int, float))
            and not isinstance(self.side_ratio, bool)
            and (self.side_ratio == 0 or 1 < self.side_ratio < math.inf),
            "cfar.side_ratio",
            f"expected 0 (off) or a finite ratio > 1, got {self.side_ratio!r}",
        )
        _check(
            _is_int(self.guard_bins) and 0 <= self.guard_bins <= MAX_BINS,
            "cfar.guard_bins",
            f"expected an integer in [0, {MAX_BINS:g}], got {self.guard_bins!r}",
        )
        _check(
            _is_int(self.reference_bins) and 1 <= self.reference_bins <= MAX_BINS,
            "cfar.reference_bins",
            f"expected an integer in [1, {MAX_BINS:g}], got {self.reference_bins!r}",
        )
        _check(
            _is_int(self.smoothing) and 1 <= self.smoothing <= MAX_BINS,
            "cfar.smoothing",
            f"expected an integer in [1, {MAX_BINS:g}], got {self.smoothing!r}",
        )
        _positive(self, "threshold", hi=1e6)


@dataclass(frozen=True)
class LosConfig:
    """Search of the LOS (direct Tx->Rx) peak, the phase and timing reference."""

    #: search window around the hardware first-path index, in CIR bins
    before_bins: float = 2.0
    after_bins: float = 4.0
    #: without a first-path index: the first local maximum above this fraction of the maximum
    relative_threshold: float = 0.5
    #: targets are searched this many bins after the LOS peak (its main lobe)
    exclusion_bins: float = 1.5
    #: with a first-path index: the first local maximum of the window above this fraction of
    #: the window's maximum, not the maximum itself (a target 0.5-0.8 m away outshines the LOS
    #: inside the window; 0: the maximum, the paper)
    first_peak_fraction: float = 0.3

    def __post_init__(self) -> None:
        for name in ("before_bins", "after_bins", "exclusion_bins"):
            value = getattr(self, name)
            _check(
                _in(value, 0.0, MAX_BINS),
                f"los.{name}",
                f"expected a finite number in [0, {MAX_BINS:g}], got {value!r}",
            )
        _check(
            _in(self.relative_threshold, 0.0, 1.0) and self.relative_threshold > 0,
            "los.relative_threshold",
            f"expected a number in (0, 1], got {self.relative_threshold!r}",
        )
        _check(
            _in(self.first_peak_fraction, 0.0, 1.0),
            "los.first_peak_fraction",
            f"expected a number in [0, 1], got {self.first_peak_fraction!r}",
        )


@dataclass(frozen=True)
class ChannelSigmoid:
    """Per-channel override of the SNR-to-confidence sigmoid (None: the shared value)."""

    slope_per_db: float | None = None
    midpoint_db: float | None = None

    def __post_init__(self) -> None:
        # the shared sigmoid's rules (ReliabilityConfig)
        if self.slope_per_db is not None:
            _positive(self, "slope_per_db", hi=100.0)
        if self.midpoint_db is not None:
            _check(
                _in(self.midpoint_db, -MAX_DB, MAX_DB),
                "ChannelSigmoid.midpoint_db",
                f"expected a finite number in [-{MAX_DB:g}, {MAX_DB:g}] dB, "
                f"got {self.midpoint_db!r}",
            )


@dataclass(frozen=True)
class ReliabilityConfig:
    """Stage C: confidence = 1 / (1 + exp(-slope (SNR_dB - midpoint))), gate at threshold."""

    slope_per_db: float = 0.3
    midpoint_db: float = 5.0
    threshold: float = 0.7
    #: per-channel overrides, channel number -> ChannelSigmoid
    channel: Mapping[int, ChannelSigmoid] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _positive(self, "slope_per_db", hi=100.0)
        _check(
            _in(self.midpoint_db, -MAX_DB, MAX_DB),
            "reliability.midpoint_db",
            f"expected a finite number in [-{MAX_DB:g}, {MAX_DB:g}] dB, got {self.midpoint_db!r}",
        )
        _check(
            _in(self.threshold, 0.0, 1.0),
            "reliability.threshold",
            f"expected a number in [0, 1], got {self.threshold!r}",
        )

    def sigmoid(self, channel: int) -> tuple[float, float]:
        """(slope_per_db, midpoint_db) for a channel, overrides applied."""
        override = self.channel.get(channel, ChannelSigmoid())
        slope = self.slope_per_db if override.slope_per_db is None else override.slope_per_db
        mid = self.midpoint_db if override.midpoint_db is None else override.midpoint_db
        return float(slope), float(mid)


#: the scalar parameters of ``_core.ParticleFilter`` (and of the numpy reference's filter),
#: named as in FilterConfig and in the flattened ``_core.Ranger`` keyword arguments
PARTICLE_FILTER_PARAMS = (
    "range_std_m",
    "phase_std_rad",
    "process_std_m",
    "process_std_mps",
    "init_std_m",
    "init_std_mps",
    "ess_threshold",
    "process_noise_ref_dt_s",
    "range_dof",
    "offset_std_m",
)


@dataclass(frozen=True)
class FilterConfig:
    """Stage D: the particle filter (paper Table II; process noise per 8 ms step)."""

    n_particles: int = 1000
    range_std_m: float = 0.07
    phase_std_rad: float = 0.04
    process_std_m: float = 0.0012
    process_std_mps: float = 0.06
    init_std_m: float = 0.2
    init_std_mps: float = 0.05
    #: resample when ESS < ess_threshold * N
    ess_threshold: float = 0.5
    #: the step the process noise is given for; noise scales with sqrt(dt / ref)
    process_noise_ref_dt_s: float = 0.008
    #: Student-t degrees of freedom of the range likelihood; 0 = Gaussian (the paper)
    range_dof: float = 3.0
    #: the range term is a mixture over this many highest-SNR CFAR candidates (1: the paper)
    range_candidates: int = 4
    #: absolute-offset random walk per reference step, added to d and every prev_d (0: paper)
    offset_std_m: float = 0.003
    #: acquisition: start from a fit of distance and velocity to this window's candidates, s
    #: (0: start on the first coarse range, the paper)
    init_window_s: float = 0.5
    #: weight of the uniform outlier term of the range likelihood (0: none, the paper)
    range_outlier_weight: float = 0.05
    #: the coarse ranges' systematic error that averaging cannot remove, m: the reported
    #: std_m is sqrt(cloud^2 + this^2) (0: the cloud's spread alone, the paper; the default
    #: puts 90 % of the errors on the benchmark's moving trajectories within +-1.645 std_m;
    #: a still target's are wider, docs/robustness.md "Honest uncertainty")
    range_bias_std_m: float = 0.005

    def __post_init__(self) -> None:
        _fraction(self, "filter.range_outlier_weight")
        _check(
            _is_int(self.n_particles) and 1 <= self.n_particles <= 10_000_000,
            "filter.n_particles",
            f"expected an integer in [1, 1e7], got {self.n_particles!r}",
        )
        _positive(self, "range_std_m", "init_std_m", lo=MIN_STD_M, hi=MAX_LENGTH_M)
        _positive(self, "phase_std_rad", lo=1e-4, hi=10.0)
        _positive(self, "process_noise_ref_dt_s", lo=1e-6, hi=10.0)
        _check(
            _is_int(self.range_candidates) and 1 <= self.range_candidates <= 16,
            "filter.range_candidates",
            f"expected an integer in [1, 16], got {self.range_candidates!r}",
        )
        for name, hi in (
            ("process_std_m", 10.0),
            ("process_std_mps", MAX_SPEED_MPS),
            ("init_std_mps", MAX_SPEED_MPS),
            ("range_dof", 1e6),
            ("offset_std_m", 10.0),
            ("init_window_s", 3600.0),
            ("range_bias_std_m", 10.0),
        ):
            value = getattr(self, name)
            _check(
                _in(value, 0.0, hi),
                f"filter.{name}",
                f"expected a finite number in [0, {hi:g}], got {value!r}",
            )
        # Student-t: log(1 + r^2 / (dof s^2)) overflows as dof -> 0; 0 itself means Gaussian
        _check(
            self.range_dof == 0 or self.range_dof >= 0.1,
            "filter.range_dof",
            f"expected 0 (Gaussian) or a number >= 0.1, got {self.range_dof!r}",
        )
        _check(
            _in(self.ess_threshold, 0.0, 1.0),
            "filter.ess_threshold",
            f"expected a fraction in [0, 1], got {self.ess_threshold!r}",
        )

    def particle_filter_kwargs(self) -> dict[str, float]:
        """Keyword arguments of ``_core.ParticleFilter`` (:data:`PARTICLE_FILTER_PARAMS`)."""
        return {name: float(getattr(self, name)) for name in PARTICLE_FILTER_PARAMS}


@dataclass(frozen=True)
class PhaseConfig:
    """Stage B extensions: which peak's phase is used, and when it is trusted."""

    #: with a running filter, the phase target is the qualifying CFAR candidate nearest the
    #: predicted distance if within this gate, m; else the highest-SNR target (0: the paper)
    association_gate_m: float = 0.15
    #: with stage C the phase term also needs the phase target's excess delay to have moved by
    #: <= this many bins since the channel's previous phase target (math.inf: off, the paper)
    continuity_bins: float = 0.25
    #: soft gating: the phase term is a mixture whose inlier probability is the phase target's
    #: confidence, next to stage C's hard gate (false: the paper)
    soft_gating: bool = True
    #: weight of the uniform outlier term of the phase likelihood (0: none, the paper)
    outlier_weight: float = 0.05

    def __post_init__(self) -> None:
        _flag(self, "phase.soft_gating")
        _fraction(self, "phase.outlier_weight")
        _check(
            _in(self.association_gate_m, 0.0, MAX_LENGTH_M),
            "phase.association_gate_m",
            f"expected a finite number in [0, {MAX_LENGTH_M:g}], got {self.association_gate_m!r}",
        )
        _check(
            _is_number(self.continuity_bins)
            and (0 <= self.continuity_bins <= MAX_BINS or self.continuity_bins == math.inf),
            "phase.continuity_bins",
            f"expected a number >= 0 or inf (off), got {self.continuity_bins!r}",
        )


# --- [radar] target_normal: the target plane's normal (self-contained block) ----------------


@dataclass(frozen=True)
class CalibrationConfig:
    """Per-channel range offsets, m, subtracted from every coarse distance: the antenna-delay
    and pulse-shape bias of a radar, measured by ``uwbphase calibrate`` on a static recording
    at a known distance (``[calibration] range_offset_m = {5 = 0.012, 9 = -0.004}``)."""

    range_offset_m: Mapping[int, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check(
            isinstance(self.range_offset_m, Mapping),
            "calibration.range_offset_m",
            f"expected a table channel = offset, got {self.range_offset_m!r:.60}",
        )
        table: dict[int, float] = {}
        for ch, off in self.range_offset_m.items():
            key = str(ch)
            _check(
                key.isdigit() and 0 <= int(key) <= 255,
                "calibration.range_offset_m",
                f"expected channel numbers as keys, got {ch!r}",
            )
            _check(
                _is_number(off) and math.isfinite(off) and abs(off) <= 1.0,
                f"calibration.range_offset_m.{key}",
                f"expected an offset in [-1, 1] m, got {off!r}",
            )
            table[int(key)] = float(off)
        object.__setattr__(self, "range_offset_m", table)

    def offset_m(self, channel: int) -> float:
        """The channel's offset (0 when not calibrated)."""
        if not _is_int(channel):
            raise ConfigError(f"calibration: expected a channel number, got {channel!r}")
        return self.range_offset_m.get(int(channel), 0.0)


@dataclass(frozen=True)
class RadarConfig:
    """The radar's view of the target: ``target_normal``, the target plane's normal in the radar
    frame (x forward, y left, z up; any length, it is normalised; pointing from the radar to the
    plane). None: not named here, so the recording's ``target_normal`` attribute is used, and
    +x (the plane perpendicular to x, the paper's geometry) without one."""

    target_normal: tuple[float, float, float] | None = None
    #: the antennas' positions in the radar frame, m (``uwbphase live``: a device does not
    #: send them; None: from the capture log's header)
    tx_position_m: tuple[float, float, float] | None = None
    rx_position_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        for key in ("tx_position_m", "rx_position_m"):
            _check_position(self, key)
        n = self.target_normal
        if n is None:
            return
        ok = (
            isinstance(n, (list, tuple))
            and len(n) == 3
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in n)
            and all(math.isfinite(x) for x in n)
        )
        _check(ok, "radar.target_normal", f"expected three finite numbers, got {n!r}")
        _check(
            any(x != 0 for x in n), "radar.target_normal", f"expected a non-zero vector, got {n!r}"
        )
        object.__setattr__(self, "target_normal", tuple(float(x) for x in n))

    def target_normal_for(self, recorded: Any = None) -> tuple[float, float, float]:
        """The normal to use: this config's when it names one, else ``recorded`` (a recording's
        attribute, None if it has none), else +x."""
        if self.target_normal is not None:
            return self.target_normal
        if recorded is not None:
            return tuple(float(x) for x in recorded)  # type: ignore[return-value]
        return (1.0, 0.0, 0.0)


def _check_position(radar: RadarConfig, key: str) -> None:
    """An antenna position: three finite numbers within the recording format's bound."""
    from .io.recording import MAX_ANTENNA_COORDINATE_M

    p = getattr(radar, key)
    if p is None:
        return
    ok = (
        isinstance(p, (list, tuple))
        and len(p) == 3
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in p)
        and all(math.isfinite(x) for x in p)
    )
    _check(ok, f"radar.{key}", f"expected three finite numbers, got {p!r}")
    _check(
        all(abs(x) <= MAX_ANTENNA_COORDINATE_M for x in p),
        f"radar.{key}",
        f"expected coordinates within {MAX_ANTENNA_COORDINATE_M:g} m of the origin, got {p!r}",
    )
    object.__setattr__(radar, key, tuple(float(x) for x in p))


_RADAR_KEYS = ("target_normal", "tx_position_m", "rx_position_m")


def _radar_from_toml(value: Any, source: str) -> RadarConfig:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{source}: [radar] must be a table")
    unknown = set(value) - set(_RADAR_KEYS)
    if unknown:
        raise ConfigError(
            f"{source}: unknown key radar.{sorted(unknown)[0]} (known: {', '.join(_RADAR_KEYS)})"
        )
    try:
        return RadarConfig(**value)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackingConfig:
    """Track health and recovery (docs/robustness.md)."""

    #: the target's largest speed, m/s: the acquisition's fit and the particles' bound
    #: (inf: none, the paper)
    max_speed_mps: float = 3.0
    #: declare a track lost and re-acquire it; keep the state observable (false: the paper)
    recovery: bool = True
    #: no associated candidate for this long loses the track, s
    lost_after_s: float = 0.5
    #: a gap between captures longer than this (or time going backwards) re-acquires, s
    max_gap_s: float = 0.5
    #: the acquisition's fit needs an inlier in this fraction of the window's captures; a
    #: track is lost below 3/4 of it on every channel
    min_support: float = 0.6

    def __post_init__(self) -> None:
        _flag(self, "tracking.recovery")
        _fraction(self, "tracking.min_support")
        _positive(self, "lost_after_s", "max_gap_s")
        _check(
            isinstance(self.max_speed_mps, (int, float))
            and not isinstance(self.max_speed_mps, bool)
            and self.max_speed_mps > 0,
            "tracking.max_speed_mps",
            f"expected a speed > 0 or inf, got {self.max_speed_mps!r}",
        )


@dataclass(frozen=True)
class PipelineConfig:
    """The whole ranging pipeline."""

    stages: str = "ABCD"
    upsample: UpsampleConfig = field(default_factory=UpsampleConfig)
    cfar: CfarConfig = field(default_factory=CfarConfig)
    los: LosConfig = field(default_factory=LosConfig)
    reliability: ReliabilityConfig = field(default_factory=ReliabilityConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    phase: PhaseConfig = field(default_factory=PhaseConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    radar: RadarConfig = field(default_factory=RadarConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    #: targets beyond this coarse distance are ignored (None: no limit)
    max_distance_m: float | None = None

    def __post_init__(self) -> None:
        _check(
            isinstance(self.stages, str) and self.stages in STAGES,
            "stages",
            f"expected one of {', '.join(STAGES)}, got {self.stages!r}",
        )
        if self.max_distance_m is not None:
            _positive(self, "max_distance_m", hi=1e4)
        for f in dataclasses.fields(self):
            if isinstance(f.default_factory, type):  # a section: upsample, cfar, ...
                section = getattr(self, f.name)
                _check(
                    isinstance(section, f.default_factory),
                    f.name,
                    f"expected a {f.default_factory.__name__}, got {section!r:.60}",
                )

    @classmethod
    def paper(cls) -> PipelineConfig:
        """The paper's exact pipeline (Table II): Gaussian range term on the selected target
        only, no offset diffusion, initialisation on the first coarse range, phase always at
        the highest-SNR target, no continuity check."""
        return cls(
            cfar=CfarConfig(side_ratio=0.0, resolve_merged=False, subtract_own_echoes=False),
            los=LosConfig(first_peak_fraction=0.0),
            filter=FilterConfig(
                range_dof=0.0,
                range_candidates=1,
                offset_std_m=0.0,
                init_window_s=0.0,
                range_outlier_weight=0.0,
                range_bias_std_m=0.0,
            ),
            phase=PhaseConfig(
                association_gate_m=0.0,
                continuity_bins=math.inf,
                soft_gating=False,
                outlier_weight=0.0,
            ),
            tracking=TrackingConfig(max_speed_mps=math.inf, recovery=False),
        )

    def replace(self, **changes: Any) -> PipelineConfig:
        """A copy with top-level fields changed (``config.replace(stages="AD")``)."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        _check(not unknown, "replace", f"no such field(s) {', '.join(unknown)}")
        return dataclasses.replace(self, **changes)

    def core_kwargs(self, channels: list[int]) -> dict[str, Any]:
        """The ``params`` dict of ``_core.Ranger`` (its keys: ``_core.RANGER_PARAMS``)."""
        f = self.filter
        sigmoids = [self.reliability.sigmoid(c) for c in channels]
        return {
            "upsample_factor": self.upsample.factor,
            "cfar_guard_bins": self.cfar.guard_bins,
            "cfar_reference_bins": self.cfar.reference_bins,
            "cfar_threshold": float(self.cfar.threshold),
            "cfar_smoothing": self.cfar.smoothing,
            "cfar_side_ratio": float(self.cfar.side_ratio),
            "cfar_resolve_merged": self.cfar.resolve_merged,
            "cfar_subtract_own_echoes": self.cfar.subtract_own_echoes,
            "los_before_bins": float(self.los.before_bins),
            "los_after_bins": float(self.los.after_bins),
            "los_relative_threshold": float(self.los.relative_threshold),
            "los_first_peak_fraction": float(self.los.first_peak_fraction),
            "los_exclusion_bins": float(self.los.exclusion_bins),
            "max_distance_m": math.nan
            if self.max_distance_m is None
            else float(self.max_distance_m),
            "confidence_slope_per_db": [s for s, _ in sigmoids],
            "confidence_midpoint_db": [m for _, m in sigmoids],
            "range_offset_m": [self.calibration.offset_m(c) for c in channels],
            "confidence_threshold": float(self.reliability.threshold),
            "n_particles": f.n_particles,
            **f.particle_filter_kwargs(),
            "range_candidates": f.range_candidates,
            "init_window_s": float(f.init_window_s),
            "phase_association_gate_m": float(self.phase.association_gate_m),
            "phase_continuity_bins": float(self.phase.continuity_bins),
            "range_outlier_weight": float(f.range_outlier_weight),
            "range_bias_std_m": float(f.range_bias_std_m),
            "phase_soft_gating": self.phase.soft_gating,
            "phase_outlier_weight": float(self.phase.outlier_weight),
            "max_speed_mps": float(self.tracking.max_speed_mps),
            "track_recovery": self.tracking.recovery,
            "lost_after_s": float(self.tracking.lost_after_s),
            "max_gap_s": float(self.tracking.max_gap_s),
            "acquisition_min_support": float(self.tracking.min_support),
            "target_normal": list(self.radar.target_normal_for(None)),
        }

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (TOML-shaped; per-channel tables keyed by channel string)."""
        out: dict[str, Any] = {"stages": self.stages}
        if self.max_distance_m is not None:
            out["max_distance_m"] = self.max_distance_m
        for name in _SECTION_NAMES:
            section = dataclasses.asdict(getattr(self, name))
            if name == "reliability":
                section["channel"] = {
                    str(ch): {k: v for k, v in dataclasses.asdict(o).items() if v is not None}
                    for ch, o in self.reliability.channel.items()
                }
                if not section["channel"]:
                    del section["channel"]
            out[name] = section
        radar = {k: list(getattr(self.radar, k)) for k in _RADAR_KEYS if getattr(self.radar, k)}
        if radar:
            out["radar"] = radar
        return out

    def to_toml(self) -> str:
        """TOML text that ``config_from_dict(tomllib.loads(...))`` reads back to this config."""
        lines: list[str] = [f'stages = "{self.stages}"']
        data = self.to_dict()
        if "max_distance_m" in data:
            lines.append(f"max_distance_m = {data['max_distance_m']!r}")
        for name in _SECTION_NAMES:
            section = dict(data[name])
            channel = section.pop("channel", {})
            lines.append("")
            lines.append(f"[{name}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in section.items())
            for ch, values in channel.items():
                lines.append("")
                lines.append(f"[{name}.channel.{ch}]")
                lines.extend(f"{k} = {_toml_value(v)}" for k, v in values.items())
        if "radar" in data:
            lines += ["", "[radar]"]
            for key, vector in data["radar"].items():
                lines.append(f"{key} = [{', '.join(_toml_value(x) for x in vector)}]")
        return "\n".join(lines) + "\n"


def _toml_value(v: Any) -> str:
    if isinstance(v, Mapping):
        # an inline table (the calibration's channel = offset)
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float) and not math.isfinite(v):
        # TOML spells them inf, -inf, nan
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return repr(v)


_SECTIONS = {
    "upsample": UpsampleConfig,
    "cfar": CfarConfig,
    "los": LosConfig,
    "reliability": ReliabilityConfig,
    "filter": FilterConfig,
    "phase": PhaseConfig,
    "tracking": TrackingConfig,
    "calibration": CalibrationConfig,
}
_SECTION_NAMES = tuple(_SECTIONS)


def _describe(value: Any) -> str:
    """A TOML value as the user wrote it, for error messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, (datetime.date, datetime.time)):
        return f"a date/time ({value.isoformat()})"
    if isinstance(value, str):
        return f"the text {value!r}"
    return repr(value)


def _coerce(cls: type, name: str, where: str, value: Any) -> Any:
    """TOML ints are fine where floats are expected; floats are not fine where ints are; a
    boolean, text, array, table or date is never a number."""
    ftype = {f.name: f.type for f in dataclasses.fields(cls)}[name]
    if ftype == "int" and not _is_int(value):
        raise ConfigError(f"{where}: expected an integer, got {_describe(value)}")
    if ftype in ("float", "float | None") and not _is_number(value):
        raise ConfigError(f"{where}: expected a number, got {_describe(value)}")
    if ftype in ("float", "float | None"):
        return float(value)
    return value


def config_from_dict(data: Mapping[str, Any], source: str = "<config>") -> PipelineConfig:
    """Build a PipelineConfig from a TOML-shaped mapping; unknown keys are errors."""
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key == "stages":
            if not isinstance(value, str):
                raise ConfigError(f"{source}: stages: expected text, got {_describe(value)}")
            kwargs[key] = value
            continue
        if key == "max_distance_m":
            kwargs[key] = _coerce(PipelineConfig, key, f"{source}: {key}", value)
            continue
        if key == "radar":
            kwargs[key] = _radar_from_toml(value, source)
            continue
        cls = _SECTIONS.get(key)
        if cls is None:
            raise ConfigError(
                f"{source}: unknown key {key!r} (known: stages, max_distance_m, "
                f"{', '.join(_SECTIONS)}, radar)"
            )
        if not isinstance(value, Mapping):
            raise ConfigError(f"{source}: [{key}] must be a table, got {_describe(value)}")
        names = {f.name for f in dataclasses.fields(cls)}
        section: dict[str, Any] = {}
        for sub, subvalue in value.items():
            if sub not in names:
                raise ConfigError(
                    f"{source}: unknown key {key}.{sub} (known: {', '.join(sorted(names))})"
                )
            if cls is ReliabilityConfig and sub == "channel":
                section[sub] = _channel_overrides(subvalue, source)
            else:
                section[sub] = _coerce(cls, sub, f"{source}: {key}.{sub}", subvalue)
        try:
            kwargs[key] = cls(**section)
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None
    try:
        return PipelineConfig(**kwargs)
    except ConfigError as exc:
        if str(exc).startswith(source):
            raise
        raise ConfigError(f"{source}: {exc}") from None


def _channel_overrides(value: Any, source: str) -> dict[int, ChannelSigmoid]:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{source}: [reliability.channel] must be a table of channel tables")
    out: dict[int, ChannelSigmoid] = {}
    for ch, sub in value.items():
        try:
            number = int(ch)
            if not 0 <= number <= 255:
                raise ValueError
        except ValueError:
            raise ConfigError(
                f"{source}: reliability.channel.{ch}: channel must be an integer"
            ) from None
        if not isinstance(sub, Mapping) or set(sub) - {"slope_per_db", "midpoint_db"}:
            raise ConfigError(
                f"{source}: reliability.channel.{ch}: expected a table with slope_per_db "
                "and/or midpoint_db"
            )
        values = {
            k: _coerce(ChannelSigmoid, k, f"{source}: reliability.channel.{ch}.{k}", v)
            for k, v in sub.items()
        }
        try:
            out[number] = ChannelSigmoid(**values)
        except ConfigError as exc:
            raise ConfigError(f"{source}: reliability.channel.{ch}: {exc}") from None
    return out


def load_config(path: str | Path) -> PipelineConfig:
    """Read a TOML configuration file (missing keys keep the paper's defaults)."""
    p = Path(path)
    try:
        st = os.stat(p)
        if not stat.S_ISREG(st.st_mode):  # a FIFO would block, a device never end
            raise ConfigError(f"{p}: not a regular file; a configuration is a TOML file")
        if st.st_size > MAX_CONFIG_BYTES:
            raise ConfigError(
                f"{p}: {st.st_size} bytes; a configuration is at most {MAX_CONFIG_BYTES} bytes"
            )
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{p}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: invalid TOML ({' '.join(str(exc).split())})") from None
    except RecursionError:
        raise ConfigError(f"{p}: invalid TOML (nested too deeply)") from None
    return config_from_dict(data, str(p))


#: A configuration is a few hundred bytes; anything above this is not one.
MAX_CONFIG_BYTES = 1 << 20


__all__ = [
    "STAGES",
    "UpsampleConfig",
    "CfarConfig",
    "LosConfig",
    "ChannelSigmoid",
    "ReliabilityConfig",
    "FilterConfig",
    "PhaseConfig",
    "RadarConfig",
    "PipelineConfig",
    "config_from_dict",
    "load_config",
]
