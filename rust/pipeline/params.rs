//! The scalar parameters of a [`Ranger`](super::Ranger) (the flattened `config.py`), their
//! defaults and their domains.

use crate::cfar::CfarParams;
use crate::filter::likelihood::MAX_RANGE_CANDIDATES;
use crate::filter::FilterParams;
use crate::peak::LosParams;
use crate::{check_finite, check_len, check_non_negative, check_positive, CoreError, CoreResult};

/// Largest calibrated range offset, m (a CIR bin of distance is ~15 cm; antenna delays are
/// centimetres).
pub const MAX_RANGE_OFFSET_M: f64 = 1.0;

/// Scalar parameters of a [`Ranger`](super::Ranger).
#[derive(Debug, Clone, PartialEq)]
pub struct RangerParams {
    pub upsample_factor: usize,
    pub cfar: CfarParams,
    pub los: LosParams,
    /// Targets start this many bins after the LOS peak.
    pub los_exclusion_bins: f64,
    /// Largest accepted coarse distance, m (NaN: no limit).
    pub max_distance_m: f64,
    /// Per channel (same order as the channels).
    pub confidence_slope_per_db: Vec<f64>,
    /// Per channel (same order as the channels).
    pub confidence_midpoint_db: Vec<f64>,
    /// Per channel (same order): subtracted from every coarse distance, m (the antenna-delay
    /// and pulse-shape bias that `uwbphase calibrate` measures; 0: none).
    pub range_offset_m: Vec<f64>,
    pub confidence_threshold: f64,
    pub n_particles: usize,
    pub filter: FilterParams,
    /// `K`: the range term is a mixture over the K highest-SNR qualifying candidates
    /// (1: the selected target only, the paper); at most [`MAX_RANGE_CANDIDATES`].
    pub range_candidates: usize,
    /// Delayed initialisation window, s (0: start on the first coarse range, the paper).
    pub init_window_s: f64,
    /// With a running filter the phase target is the qualifying candidate nearest the
    /// predicted distance within this gate, m (0: always the highest-SNR target, the paper).
    pub phase_association_gate_m: f64,
    /// With stage C the phase term also needs the phase target's excess delay to have moved
    /// by at most this many bins since the channel's previous phase target (inf: off).
    pub phase_continuity_bins: f64,
    /// CFAR masking: where one reference window's mean exceeds this many times the other's,
    /// the noise is the quieter side's (docs/robustness.md; 0: cell averaging, the paper).
    pub cfar_side_ratio: f64,
    /// A qualifying peak wider than a single pulse (its width learned from the LOS) is fitted
    /// with two pulses, which replace it if each passes the CFAR threshold (a reflector just
    /// in front of the target; docs/robustness.md; false: the paper).
    pub resolve_merged_echoes: bool,
    /// The radar's own echoes (the LOS's tail, its floor bounce), learnt per channel as a
    /// LOS-referenced template while the track moves, are subtracted after the LOS before CFAR
    /// and the phase read, and a LOS peak merged with a later echo is put where the LOS
    /// follows the first-path index (a target at 0.5-0.8 m; docs/robustness.md; false: the
    /// paper).
    pub subtract_own_echoes: bool,
    /// Largest speed of the target, m/s: bounds the acquisition's fit and the particles'
    /// velocities (inf: none, the paper).
    pub max_speed_mps: f64,
    /// Track health acts: a track with no hit for `lost_after_s`, or a time jump of more than
    /// `max_gap_s`, is declared lost and re-acquired; the particles stay in the observable
    /// interval (false: the paper, the state is reported but nothing is done).
    pub track_recovery: bool,
    /// No associated candidate for this long declares the track lost, s.
    pub lost_after_s: f64,
    /// A gap between captures longer than this (or time going backwards) re-acquires, s.
    pub max_gap_s: f64,
    /// The acquisition's fit needs an inlier in this fraction of the window's captures.
    pub acquisition_min_support: f64,
    /// Weight `eps` of the uniform outlier term of the range likelihood (0: none).
    pub range_outlier_weight: f64,
    /// The coarse ranges' systematic error that no number of captures averages away (the
    /// multipath bias where the target stands, the channels' offsets left after calibration),
    /// m: the reported `std_m` is `sqrt(std_cloud^2 + range_bias_std_m^2)` (0: the cloud's
    /// spread alone, the paper).
    pub range_bias_std_m: f64,
    /// Weight of the uniform outlier term of the phase likelihood (0: none).
    pub phase_outlier_weight: f64,
    /// Soft gating: the phase term's inlier probability is the phase target's confidence
    /// (times `1 - phase_outlier_weight`), next to stage C's hard gate.
    pub phase_soft_gating: bool,
    /// The target plane's normal in the radar frame (any length, normalised by
    /// [`Geometry::with_normal`](crate::geometry::Geometry::with_normal)); `[1, 0, 0]`: the
    /// plane perpendicular to x.
    pub target_normal: [f64; 3],
}

impl RangerParams {
    /// The defaults of `config.py` (the paper's values plus the extensions of
    /// docs/architecture.md) for `n_channels` channels.
    pub fn defaults(n_channels: usize) -> Self {
        Self {
            filter: FilterParams::default(),
            range_candidates: 4,
            init_window_s: 0.5,
            phase_association_gate_m: 0.15,
            phase_continuity_bins: 0.25,
            cfar_side_ratio: 4.0,
            resolve_merged_echoes: true,
            subtract_own_echoes: true,
            los: LosParams {
                first_peak_fraction: 0.3,
                ..LosParams::default()
            },
            max_speed_mps: 3.0,
            track_recovery: true,
            acquisition_min_support: 0.6,
            range_outlier_weight: 0.05,
            range_bias_std_m: 0.005,
            phase_outlier_weight: 0.05,
            phase_soft_gating: true,
            ..Self::paper_defaults(n_channels)
        }
    }

    /// The paper's values (Table II, no extensions) for `n_channels` channels.
    pub fn paper_defaults(n_channels: usize) -> Self {
        Self {
            upsample_factor: 4,
            cfar: CfarParams {
                guard_bins: 1,
                reference_bins: 6,
                threshold: 1.7,
                smoothing: 1,
            },
            los: LosParams::default(),
            los_exclusion_bins: 1.5,
            max_distance_m: f64::NAN,
            confidence_slope_per_db: vec![0.3; n_channels],
            confidence_midpoint_db: vec![5.0; n_channels],
            range_offset_m: vec![0.0; n_channels],
            confidence_threshold: 0.7,
            n_particles: 1000,
            filter: FilterParams::paper(),
            range_candidates: 1,
            init_window_s: 0.0,
            phase_association_gate_m: 0.0,
            phase_continuity_bins: f64::INFINITY,
            cfar_side_ratio: 0.0,
            resolve_merged_echoes: false,
            subtract_own_echoes: false,
            max_speed_mps: f64::INFINITY,
            track_recovery: false,
            lost_after_s: 0.5,
            max_gap_s: 0.5,
            acquisition_min_support: 0.4,
            range_outlier_weight: 0.0,
            range_bias_std_m: 0.0,
            phase_outlier_weight: 0.0,
            phase_soft_gating: false,
            target_normal: [1.0, 0.0, 0.0],
        }
    }

    /// Checks every parameter's domain for `n_channels` channels (the filter's own parameters
    /// included).
    pub fn validate(&self, n_channels: usize) -> CoreResult<()> {
        check_len(
            "confidence_slope_per_db",
            n_channels,
            self.confidence_slope_per_db.len(),
        )?;
        check_len(
            "confidence_midpoint_db",
            n_channels,
            self.confidence_midpoint_db.len(),
        )?;
        check_len("range_offset_m", n_channels, self.range_offset_m.len())?;
        for &o in &self.range_offset_m {
            if !(o.is_finite() && o.abs() <= MAX_RANGE_OFFSET_M) {
                return Err(CoreError::invalid(
                    "range_offset_m",
                    format!("offsets within +-{MAX_RANGE_OFFSET_M} m"),
                    o,
                ));
            }
        }
        for &s in &self.confidence_slope_per_db {
            check_finite("confidence_slope_per_db", s)?;
        }
        for &m in &self.confidence_midpoint_db {
            check_finite("confidence_midpoint_db", m)?;
        }
        self.validate_stage_a()?;
        check_finite("confidence_threshold", self.confidence_threshold)?;
        if self.n_particles < 1 {
            return Err(CoreError::invalid(
                "n_particles",
                "an integer >= 1",
                self.n_particles,
            ));
        }
        self.filter.validate()?;
        if !(1..=MAX_RANGE_CANDIDATES).contains(&self.range_candidates) {
            return Err(CoreError::invalid(
                "range_candidates",
                format!("an integer in [1, {MAX_RANGE_CANDIDATES}]"),
                self.range_candidates,
            ));
        }
        check_non_negative("init_window_s", self.init_window_s)?;
        check_non_negative("phase_association_gate_m", self.phase_association_gate_m)?;
        if self.phase_continuity_bins.is_nan() || self.phase_continuity_bins < 0.0 {
            return Err(CoreError::invalid(
                "phase_continuity_bins",
                "a number >= 0 or inf (off)",
                self.phase_continuity_bins,
            ));
        }
        self.validate_health()
    }

    /// Speed bound, recovery and outlier terms.
    fn validate_health(&self) -> CoreResult<()> {
        if self.max_speed_mps.is_nan() || self.max_speed_mps <= 0.0 {
            return Err(CoreError::invalid(
                "max_speed_mps",
                "a speed > 0 (inf: none)",
                self.max_speed_mps,
            ));
        }
        if self.init_window_s > 0.0 && !self.max_speed_mps.is_finite() {
            return Err(CoreError::invalid(
                "max_speed_mps",
                "a finite speed when init_window_s > 0 (the acquisition fits velocities up to it)",
                self.max_speed_mps,
            ));
        }
        check_positive("lost_after_s", self.lost_after_s)?;
        check_positive("max_gap_s", self.max_gap_s)?;
        check_non_negative("range_bias_std_m", self.range_bias_std_m)?;
        for (name, x) in [
            ("acquisition_min_support", self.acquisition_min_support),
            ("range_outlier_weight", self.range_outlier_weight),
            ("phase_outlier_weight", self.phase_outlier_weight),
        ] {
            if !(0.0..1.0).contains(&x) {
                return Err(CoreError::invalid(name, "a fraction in [0, 1)", x));
            }
        }
        Ok(())
    }

    /// Upsampling, CFAR, LOS and candidate qualification.
    fn validate_stage_a(&self) -> CoreResult<()> {
        if self.upsample_factor < 1 {
            return Err(CoreError::invalid(
                "upsample_factor",
                "an integer >= 1",
                self.upsample_factor,
            ));
        }
        self.cfar.validate()?;
        self.cfar
            .guard_bins
            .checked_add(self.cfar.reference_bins)
            .and_then(|x| x.checked_mul(self.upsample_factor))
            .ok_or_else(|| {
                CoreError::invalid(
                    "cfar_reference_bins",
                    "(guard + reference) * factor to fit",
                    self.cfar.reference_bins,
                )
            })?;
        self.los.validate()?;
        check_finite("los_exclusion_bins", self.los_exclusion_bins)?;
        if !(self.cfar_side_ratio == 0.0 || self.cfar_side_ratio > 1.0)
            || self.cfar_side_ratio.is_infinite()
        {
            return Err(CoreError::invalid(
                "cfar_side_ratio",
                "0 (off) or a finite ratio > 1",
                self.cfar_side_ratio,
            ));
        }
        if self.max_distance_m.is_infinite() {
            return Err(CoreError::invalid(
                "max_distance_m",
                "a finite number or NaN (no limit)",
                self.max_distance_m,
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        RangerParams::defaults(2).validate(2).unwrap();
        RangerParams::paper_defaults(1).validate(1).unwrap();
        assert!(RangerParams::defaults(2).validate(3).is_err());
        let bad = RangerParams {
            range_candidates: 17,
            ..RangerParams::defaults(2)
        };
        assert!(bad
            .validate(2)
            .unwrap_err()
            .to_string()
            .contains("range_candidates"));
        let bad = RangerParams {
            max_distance_m: f64::INFINITY,
            ..RangerParams::defaults(2)
        };
        assert!(bad
            .validate(2)
            .unwrap_err()
            .to_string()
            .contains("max_distance_m"));
    }
}
