//! One capture through stages A-D, and a batch loop over captures.
//!
//! Per channel slot the [`Ranger`] keeps the previous LOS-referenced phase and the previous
//! excess delay; it owns its [`Upsampler`], CFAR workspace and the upsampled buffer, so
//! [`Ranger::process`] does not allocate once its buffers have grown: after the first capture
//! of a given CIR length and the filter's start-up window (rust/tests/hot_loop_allocations.rs).

use crate::cfar::{CfarParams, CfarWorkspace};
use crate::filter::likelihood::MAX_RANGE_CANDIDATES;
use crate::filter::{FilterParams, ParticleFilter};
use crate::geometry::Geometry;
use crate::peak::{clip_cell, find_los, round_to_i64, LosParams};
use crate::reliability::confidence_scalar;
use crate::spline::{upsampled_len, Upsampler};
use crate::{
    check_finite, check_len, check_non_negative, check_positive, wrap_rad, CirSample, Complex64,
    CoreError, CoreResult, SPEED_OF_LIGHT_AIR_MPS,
};

/// Which stages run: `A` (coarse distance only), `AD` (+ filter, range only), `ABD`
/// (+ phase always), `ABCD` (+ confidence gating of the phase).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stages {
    A,
    AD,
    ABD,
    ABCD,
}

impl Stages {
    /// Parses `"A"`, `"AD"`, `"ABD"` or `"ABCD"`.
    pub fn parse(s: &str) -> CoreResult<Self> {
        match s {
            "A" => Ok(Stages::A),
            "AD" => Ok(Stages::AD),
            "ABD" => Ok(Stages::ABD),
            "ABCD" => Ok(Stages::ABCD),
            other => Err(CoreError::invalid(
                "stages",
                "one of \"A\", \"AD\", \"ABD\", \"ABCD\"",
                format!("{other:?}"),
            )),
        }
    }

    /// The stage string.
    pub fn as_str(&self) -> &'static str {
        match self {
            Stages::A => "A",
            Stages::AD => "AD",
            Stages::ABD => "ABD",
            Stages::ABCD => "ABCD",
        }
    }

    /// Stage D (particle filter) runs.
    pub fn uses_filter(&self) -> bool {
        !matches!(self, Stages::A)
    }

    /// Stage B (phase) feeds the filter.
    pub fn uses_phase(&self) -> bool {
        matches!(self, Stages::ABD | Stages::ABCD)
    }

    /// Stage C (confidence gating) is applied.
    pub fn uses_gating(&self) -> bool {
        matches!(self, Stages::ABCD)
    }
}

/// Scalar parameters of a [`Ranger`] (the flattened `config.py`).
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
    /// The target plane's normal in the radar frame (any length, normalised by
    /// [`Geometry::with_normal`]); `[1, 0, 0]`: the plane perpendicular to x.
    pub target_normal: [f64; 3],
}

impl RangerParams {
    /// The defaults of `config.py` (the paper's values plus the extensions of
    /// docs/architecture.md) for `n_channels` channels.
    pub fn defaults(n_channels: usize) -> Self {
        Self {
            filter: FilterParams::default(),
            range_candidates: 1,
            init_window_s: 0.5,
            phase_association_gate_m: 0.15,
            phase_continuity_bins: 0.25,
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
            confidence_threshold: 0.7,
            n_particles: 1000,
            filter: FilterParams::paper(),
            range_candidates: 1,
            init_window_s: 0.0,
            phase_association_gate_m: 0.0,
            phase_continuity_bins: f64::INFINITY,
            target_normal: [1.0, 0.0, 0.0],
        }
    }
}

/// Everything one capture produced (NaN where a value does not exist).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaptureOutput {
    pub t_s: f64,
    pub channel: u8,
    pub los_position_bins: f64,
    pub target_position_bins: f64,
    pub detected: bool,
    pub snr_db: f64,
    pub coarse_distance_m: f64,
    pub phase_rad: f64,
    pub dphi_rad: f64,
    pub confidence: f64,
    pub phase_used: bool,
    pub distance_m: f64,
    pub velocity_mps: f64,
    pub std_m: f64,
    pub ess: f64,
    pub resampled: bool,
}

/// Outputs of a batch, one entry per capture (structure of arrays).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BatchOutput {
    pub t_s: Vec<f64>,
    pub channel: Vec<u8>,
    pub los_position_bins: Vec<f64>,
    pub target_position_bins: Vec<f64>,
    pub detected: Vec<bool>,
    pub snr_db: Vec<f64>,
    pub coarse_distance_m: Vec<f64>,
    pub phase_rad: Vec<f64>,
    pub dphi_rad: Vec<f64>,
    pub confidence: Vec<f64>,
    pub phase_used: Vec<bool>,
    pub distance_m: Vec<f64>,
    pub velocity_mps: Vec<f64>,
    pub std_m: Vec<f64>,
    pub ess: Vec<f64>,
    pub resampled: Vec<bool>,
}

impl BatchOutput {
    fn with_capacity(n: usize) -> Self {
        Self {
            t_s: Vec::with_capacity(n),
            channel: Vec::with_capacity(n),
            los_position_bins: Vec::with_capacity(n),
            target_position_bins: Vec::with_capacity(n),
            detected: Vec::with_capacity(n),
            snr_db: Vec::with_capacity(n),
            coarse_distance_m: Vec::with_capacity(n),
            phase_rad: Vec::with_capacity(n),
            dphi_rad: Vec::with_capacity(n),
            confidence: Vec::with_capacity(n),
            phase_used: Vec::with_capacity(n),
            distance_m: Vec::with_capacity(n),
            velocity_mps: Vec::with_capacity(n),
            std_m: Vec::with_capacity(n),
            ess: Vec::with_capacity(n),
            resampled: Vec::with_capacity(n),
        }
    }

    fn push(&mut self, o: &CaptureOutput) {
        self.t_s.push(o.t_s);
        self.channel.push(o.channel);
        self.los_position_bins.push(o.los_position_bins);
        self.target_position_bins.push(o.target_position_bins);
        self.detected.push(o.detected);
        self.snr_db.push(o.snr_db);
        self.coarse_distance_m.push(o.coarse_distance_m);
        self.phase_rad.push(o.phase_rad);
        self.dphi_rad.push(o.dphi_rad);
        self.confidence.push(o.confidence);
        self.phase_used.push(o.phase_used);
        self.distance_m.push(o.distance_m);
        self.velocity_mps.push(o.velocity_mps);
        self.std_m.push(o.std_m);
        self.ess.push(o.ess);
        self.resampled.push(o.resampled);
    }

    /// Number of captures.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True if empty.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

/// Coarse distance from an excess delay: `L = |tx - rx| + c_air excess Ts`, `d(L)`.
#[inline]
fn coarse_distance_m(geometry: &Geometry, ts_s: f64, excess_bins: f64) -> f64 {
    let path_m = geometry.direct_path_m() + SPEED_OF_LIGHT_AIR_MPS * excess_bins * ts_s;
    geometry.distance_m(path_m)
}

/// A target peak of one capture (NaN fields: none).
#[derive(Debug, Clone, Copy)]
struct Target {
    pos: f64,
    value: Complex64,
    snr_db: f64,
    coarse_m: f64,
}

impl Target {
    const NONE: Target = Target {
        pos: f64::NAN,
        value: Complex64::new(f64::NAN, f64::NAN),
        snr_db: f64::NAN,
        coarse_m: f64::NAN,
    };
}

/// Start value of the delayed initialisation: `z* = z_j` with the most `z_i` within
/// `+-radius` (ties: earliest), and the median of the `z_i` within `+-radius` of `z*`
/// (NaN if `z` is empty). `scratch` holds the cluster (it may grow).
pub fn densest_value(z: &[f64], radius: f64, scratch: &mut Vec<f64>) -> f64 {
    let mut best: Option<(usize, usize)> = None; // (j, count)
    for (j, &zj) in z.iter().enumerate() {
        let count = z.iter().filter(|&&zi| (zi - zj).abs() <= radius).count();
        if best.is_none_or(|(_, c)| count > c) {
            best = Some((j, count));
        }
    }
    let Some((j, _)) = best else {
        return f64::NAN;
    };
    let centre = z[j];
    scratch.clear();
    scratch.extend(
        z.iter()
            .copied()
            .filter(|&zi| (zi - centre).abs() <= radius),
    );
    scratch.sort_by(f64::total_cmp);
    let n = scratch.len();
    // median (mean of the two middle values for an even count)
    if n % 2 == 1 {
        scratch[n / 2]
    } else {
        0.5 * (scratch[n / 2 - 1] + scratch[n / 2])
    }
}

/// Streaming ranger: stages A-D over captures of several channels.
#[derive(Debug, Clone)]
pub struct Ranger {
    stages: Stages,
    params: RangerParams,
    geometry: Geometry,
    cir_sample_period_s: f64,
    channels: Vec<u8>,
    /// Per slot: LOS-referenced phase of the last capture that produced one (NaN: none).
    prev_phase_rad: Vec<f64>,
    /// Per slot: `target_pos - los_pos` of the last capture with a phase target, bins (NaN:
    /// none).
    prev_excess_bins: Vec<f64>,
    /// Qualifying CFAR candidates of the current capture: (index, coarse distance m).
    qualifying: Vec<(usize, f64)>,
    /// Range candidates of the current capture (first `n` of each).
    cand_idx: [usize; MAX_RANGE_CANDIDATES],
    cand_z_m: [f64; MAX_RANGE_CANDIDATES],
    cand_w: [f64; MAX_RANGE_CANDIDATES],
    /// Delayed initialisation: coarse distances collected so far, time of the first.
    init_z_m: Vec<f64>,
    init_t0_s: f64,
    init_scratch: Vec<f64>,
    filter: Option<ParticleFilter>,
    /// Time of the last capture processed by the filter (NaN: none).
    last_t_s: f64,
    upsampler: Upsampler,
    upsampled: Vec<Complex64>,
    cfar: CfarWorkspace,
}

impl Ranger {
    /// `channels` (distinct numbers) with their centre frequencies (Hz, same order), antenna
    /// positions (m), CIR sample period (s), stages and parameters; `seed` seeds the filter.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        channels: &[u8],
        center_frequencies_hz: &[f64],
        tx_position_m: [f64; 3],
        rx_position_m: [f64; 3],
        cir_sample_period_s: f64,
        stages: Stages,
        params: RangerParams,
        seed: u64,
    ) -> CoreResult<Self> {
        if channels.is_empty() {
            return Err(CoreError::invalid("channels", "at least one channel", "[]"));
        }
        for (i, c) in channels.iter().enumerate() {
            if channels[..i].contains(c) {
                return Err(CoreError::invalid(
                    "channels",
                    "distinct channel numbers",
                    format!("{channels:?}"),
                ));
            }
        }
        let k = channels.len();
        check_len("center_frequencies_hz", k, center_frequencies_hz.len())?;
        check_len(
            "confidence_slope_per_db",
            k,
            params.confidence_slope_per_db.len(),
        )?;
        check_len(
            "confidence_midpoint_db",
            k,
            params.confidence_midpoint_db.len(),
        )?;
        for &f in center_frequencies_hz {
            check_positive("center_frequencies_hz", f)?;
        }
        for &s in &params.confidence_slope_per_db {
            check_finite("confidence_slope_per_db", s)?;
        }
        for &m in &params.confidence_midpoint_db {
            check_finite("confidence_midpoint_db", m)?;
        }
        check_positive("cir_sample_period_s", cir_sample_period_s)?;
        if params.upsample_factor < 1 {
            return Err(CoreError::invalid(
                "upsample_factor",
                "an integer >= 1",
                params.upsample_factor,
            ));
        }
        params.cfar.validate()?;
        params
            .cfar
            .guard_bins
            .checked_add(params.cfar.reference_bins)
            .and_then(|x| x.checked_mul(params.upsample_factor))
            .ok_or_else(|| {
                CoreError::invalid(
                    "cfar_reference_bins",
                    "(guard + reference) * factor to fit",
                    params.cfar.reference_bins,
                )
            })?;
        params.los.validate()?;
        check_finite("los_exclusion_bins", params.los_exclusion_bins)?;
        if params.max_distance_m.is_infinite() {
            return Err(CoreError::invalid(
                "max_distance_m",
                "a finite number or NaN (no limit)",
                params.max_distance_m,
            ));
        }
        check_finite("confidence_threshold", params.confidence_threshold)?;
        if !(1..=MAX_RANGE_CANDIDATES).contains(&params.range_candidates) {
            return Err(CoreError::invalid(
                "range_candidates",
                format!("an integer in [1, {MAX_RANGE_CANDIDATES}]"),
                params.range_candidates,
            ));
        }
        check_non_negative("init_window_s", params.init_window_s)?;
        check_non_negative("phase_association_gate_m", params.phase_association_gate_m)?;
        if params.phase_continuity_bins.is_nan() || params.phase_continuity_bins < 0.0 {
            return Err(CoreError::invalid(
                "phase_continuity_bins",
                "a number >= 0 or inf (off)",
                params.phase_continuity_bins,
            ));
        }
        let geometry = Geometry::with_normal(tx_position_m, rx_position_m, params.target_normal)?;
        // lambda = c_air / f_c
        let wavelengths_m: Vec<f64> = center_frequencies_hz
            .iter()
            .map(|f| SPEED_OF_LIGHT_AIR_MPS / f)
            .collect();
        let filter = if stages.uses_filter() {
            Some(ParticleFilter::new(
                params.n_particles,
                &wavelengths_m,
                geometry,
                params.filter,
                seed,
            )?)
        } else {
            if params.n_particles < 1 {
                return Err(CoreError::invalid(
                    "n_particles",
                    "an integer >= 1",
                    params.n_particles,
                ));
            }
            params.filter.validate()?;
            None
        };
        Ok(Self {
            stages,
            params,
            geometry,
            cir_sample_period_s,
            channels: channels.to_vec(),
            prev_phase_rad: vec![f64::NAN; k],
            prev_excess_bins: vec![f64::NAN; k],
            qualifying: Vec::with_capacity(64),
            cand_idx: [0; MAX_RANGE_CANDIDATES],
            cand_z_m: [f64::NAN; MAX_RANGE_CANDIDATES],
            cand_w: [0.0; MAX_RANGE_CANDIDATES],
            init_z_m: Vec::new(),
            init_t0_s: f64::NAN,
            init_scratch: Vec::new(),
            filter,
            last_t_s: f64::NAN,
            upsampler: Upsampler::new(),
            upsampled: Vec::new(),
            cfar: CfarWorkspace::new(),
        })
    }

    /// Stages run.
    pub fn stages(&self) -> Stages {
        self.stages
    }

    /// Channel numbers, in slot order.
    pub fn channels(&self) -> &[u8] {
        &self.channels
    }

    /// Parameters.
    pub fn params(&self) -> &RangerParams {
        &self.params
    }

    /// The particle filter (stages with D).
    pub fn filter(&self) -> Option<&ParticleFilter> {
        self.filter.as_ref()
    }

    /// Slot of a channel number.
    pub fn slot_of(&self, channel: u8) -> CoreResult<usize> {
        self.channels
            .iter()
            .position(|&c| c == channel)
            .ok_or_else(|| {
                CoreError::invalid(
                    "channel",
                    format!("one of the configured channels {:?}", self.channels),
                    channel,
                )
            })
    }

    fn filter_initialized(&self) -> bool {
        self.filter.as_ref().is_some_and(|f| f.is_initialized())
    }

    /// Processes one capture. Errors (unknown channel, non-finite CIR or time, time going
    /// backwards for the filter, fewer than 2 CIR samples) leave the state unchanged.
    pub fn process<T: CirSample>(
        &mut self,
        cir: &[T],
        fp_index: f64,
        channel: u8,
        t_s: f64,
    ) -> CoreResult<CaptureOutput> {
        let slot = self.slot_of(channel)?;
        check_finite("t_s", t_s)?;
        if fp_index.is_infinite() {
            return Err(CoreError::invalid(
                "fp_index",
                "a finite number or NaN",
                fp_index,
            ));
        }
        if self.filter_initialized() && t_s < self.last_t_s {
            return Err(CoreError::invalid(
                "t_s",
                format!("a time >= the previous capture's {} s", self.last_t_s),
                t_s,
            ));
        }
        let f = self.params.upsample_factor;

        // --- A: upsampling, CFAR, LOS, target ---
        let n_up = upsampled_len(cir.len(), f)?;
        if self.upsampled.len() != n_up {
            self.upsampled.resize(n_up, Complex64::new(0.0, 0.0));
        }
        self.upsampler.upsample_into(cir, f, &mut self.upsampled)?;
        self.cfar.run(&self.upsampled, f, &self.params.cfar)?;
        let (los_cell, los_pos) = find_los(self.cfar.magnitude(), f, fp_index, &self.params.los)?;
        let los_value = self.upsampled[los_cell];

        // qualifying candidates: at >= los + exclusion, within max_distance; (index, coarse d)
        let (geometry, ts) = (self.geometry, self.cir_sample_period_s);
        let det = &self.cfar.detections;
        let min_pos = los_pos + self.params.los_exclusion_bins;
        self.qualifying.clear();
        for i in 0..det.len() {
            let pos = det.position_bins[i];
            if pos < min_pos {
                continue;
            }
            let d = coarse_distance_m(&geometry, ts, pos - los_pos);
            if d > self.params.max_distance_m {
                continue; // false for NaN (no limit)
            }
            self.qualifying.push((i, d));
        }
        // range candidates: the K >= 1 highest-SNR qualifying candidates (ties: earlier first)
        let k_max = self.params.range_candidates;
        let mut n_cand = 0usize;
        for &(i, d) in &self.qualifying {
            let snr = det.snr_db[i];
            // insertion position: after every kept candidate with SNR >= this one
            let mut j = n_cand;
            while j > 0 && det.snr_db[self.cand_idx[j - 1]] < snr {
                j -= 1;
            }
            if j >= k_max {
                continue;
            }
            let end = n_cand.min(k_max - 1);
            for m in (j..end).rev() {
                self.cand_idx[m + 1] = self.cand_idx[m];
                self.cand_z_m[m + 1] = self.cand_z_m[m];
            }
            self.cand_idx[j] = i;
            self.cand_z_m[j] = d;
            n_cand = (n_cand + 1).min(k_max);
        }
        // stage-A target: the first of them, the highest-SNR qualifying candidate
        let best = (n_cand > 0).then(|| (self.cand_idx[0], self.cand_z_m[0]));
        let (slope, midpoint) = (
            self.params.confidence_slope_per_db[slot],
            self.params.confidence_midpoint_db[slot],
        );
        let stage_a = match best {
            Some((i, d)) => Target {
                pos: det.position_bins[i],
                value: det.value[i],
                snr_db: det.snr_db[i],
                coarse_m: d,
            },
            None => {
                let excess = self.prev_excess_bins[slot];
                if excess.is_nan() {
                    Target::NONE
                } else {
                    // cell = round((los_pos + excess) f), clipped
                    let pos = los_pos + excess;
                    let cell = clip_cell(round_to_i64(pos * f as f64), n_up);
                    let a = self.cfar.amplitude()[cell];
                    let noise = self.cfar.noise()[cell];
                    // SNR = 20 log10(a / n)
                    Target {
                        pos,
                        value: self.upsampled[cell],
                        snr_db: 20.0 * (a / noise).log10(),
                        coarse_m: coarse_distance_m(&geometry, ts, excess),
                    }
                }
            }
        };
        let detected = best.is_some();
        let coarse_m = stage_a.coarse_m;

        // range-candidate weights c_k = sigmoid confidence of their SNR; none: the fallback
        // target, weight 1
        for j in 0..n_cand {
            // c_k = 1 / (1 + exp(-slope (snr_k - midpoint)))
            self.cand_w[j] = confidence_scalar(det.snr_db[self.cand_idx[j]], slope, midpoint);
        }
        if n_cand == 0 && coarse_m.is_finite() {
            self.cand_z_m[0] = coarse_m;
            self.cand_w[0] = 1.0;
            n_cand = 1;
        }

        // --- D (predict first: the phase association needs the predicted mean) ---
        let initialized = self.filter_initialized();
        let gate = self.params.phase_association_gate_m;
        let mut predicted_mean_m = f64::NAN;
        if let (true, Some(pf)) = (initialized, self.filter.as_mut()) {
            pf.predict(t_s - self.last_t_s)?;
            if gate > 0.0 {
                // (a pass over the particles: only the association gate reads it)
                predicted_mean_m = pf.mean_d_m();
            }
        }

        // phase target: the qualifying candidate nearest the predicted mean, if within the
        // gate; otherwise the stage-A target
        let mut target = stage_a;
        if gate > 0.0 && predicted_mean_m.is_finite() {
            let mut nearest: Option<(usize, f64)> = None; // (index, |d - mean|)
            for &(i, d) in &self.qualifying {
                let e = (d - predicted_mean_m).abs();
                if nearest.is_none_or(|(_, b)| e < b) {
                    nearest = Some((i, e));
                }
            }
            if let Some((i, e)) = nearest {
                if e <= gate {
                    target = Target {
                        pos: det.position_bins[i],
                        value: det.value[i],
                        snr_db: det.snr_db[i],
                        coarse_m: f64::NAN, // not used: coarse_distance_m is stage A's
                    };
                }
            }
        }

        // continuity: |excess - excess_prev| <= continuity_bins (excess of the phase target)
        let excess = target.pos - los_pos;
        let jump = (excess - self.prev_excess_bins[slot]).abs();
        // NaN jump (no previous phase target): continuous
        let continuous = jump.is_nan() || jump <= self.params.phase_continuity_bins;
        if target.pos.is_finite() {
            self.prev_excess_bins[slot] = excess;
        }

        // --- B: LOS-referenced phase, phi = angle(u_t conj(u_los)), dphi = wrap(phi - phi_prev)
        let (phase_rad, dphi_rad) = if target.pos.is_finite() {
            let phi = (target.value * los_value.conj()).arg();
            let prev = self.prev_phase_rad[slot];
            self.prev_phase_rad[slot] = phi;
            (phi, wrap_rad(phi - prev))
        } else {
            (f64::NAN, f64::NAN)
        };

        // --- C: confidence = sigmoid(slope (snr - midpoint)) of the phase target ---
        let confidence = confidence_scalar(target.snr_db, slope, midpoint);
        let gate_open = !self.stages.uses_gating()
            || (confidence >= self.params.confidence_threshold && continuous);
        let dphi_used = if self.stages.uses_phase() && gate_open {
            dphi_rad
        } else {
            f64::NAN
        };

        let mut out = CaptureOutput {
            t_s,
            channel,
            los_position_bins: los_pos,
            target_position_bins: target.pos,
            detected,
            snr_db: target.snr_db,
            coarse_distance_m: coarse_m,
            phase_rad,
            dphi_rad,
            confidence,
            phase_used: false,
            distance_m: f64::NAN,
            velocity_mps: f64::NAN,
            std_m: f64::NAN,
            ess: f64::NAN,
            resampled: false,
        };

        // --- D: update (or delayed initialisation) ---
        let Some(pf) = self.filter.as_mut() else {
            out.distance_m = coarse_m;
            return Ok(out);
        };
        if initialized {
            out.ess = pf.update_candidates(
                slot,
                &self.cand_z_m[..n_cand],
                &self.cand_w[..n_cand],
                dphi_used,
            )?;
            out.phase_used = dphi_used.is_finite();
        } else {
            let start_m = if self.params.init_window_s > 0.0 {
                // collect the stage-A coarse distances of detected captures; start at the
                // first capture with t - t_first >= window, at the densest value
                if detected {
                    if self.init_z_m.is_empty() {
                        self.init_t0_s = t_s;
                    }
                    self.init_z_m.push(coarse_m);
                }
                if !self.init_z_m.is_empty() && t_s - self.init_t0_s >= self.params.init_window_s {
                    densest_value(
                        &self.init_z_m,
                        pf.params().range_std_m,
                        &mut self.init_scratch,
                    )
                } else {
                    f64::NAN
                }
            } else {
                coarse_m // the paper: the first coarse range
            };
            if !start_m.is_finite() {
                return Ok(out); // nothing to start the filter from yet
            }
            // draw the particles around it; the update only stores prev_d[slot] = d (no range
            // or phase term: the prior already centres on the start value)
            pf.initialize(start_m, 0.0)?;
            out.ess = pf.update(slot, f64::NAN, f64::NAN)?;
            self.init_z_m.clear();
        }
        self.last_t_s = t_s;
        let est = pf.estimate();
        out.distance_m = est.mean_d_m;
        out.velocity_mps = est.mean_v_mps;
        out.std_m = est.std_d_m;
        out.resampled = pf.resample_if_needed();
        Ok(out)
    }

    /// Processes `n` captures: `cir` row-major `[n, m]`, `fp_index`, `channel`, `t_s` of length
    /// `n`. Channels and times are checked before any capture is processed.
    pub fn process_batch<T: CirSample>(
        &mut self,
        cir: &[T],
        m: usize,
        fp_index: &[f64],
        channel: &[u8],
        t_s: &[f64],
    ) -> CoreResult<BatchOutput> {
        let n = fp_index.len();
        check_len("channel", n, channel.len())?;
        check_len("t_s", n, t_s.len())?;
        if m < 2 {
            return Err(CoreError::invalid("cir", "rows of at least 2 samples", m));
        }
        check_len("cir", n.saturating_mul(m), cir.len())?;
        for &c in channel {
            self.slot_of(c)?;
        }
        for &t in t_s {
            check_finite("t_s", t)?;
        }
        if let Some(&fp) = fp_index.iter().find(|x| x.is_infinite()) {
            return Err(CoreError::invalid("fp_index", "finite numbers or NaN", fp));
        }
        if self.stages.uses_filter() {
            if let Some(i) = (1..n).find(|&i| t_s[i] < t_s[i - 1]) {
                return Err(CoreError::invalid(
                    "t_s",
                    "non-decreasing times",
                    format!("t_s[{i}] = {} < t_s[{}] = {}", t_s[i], i - 1, t_s[i - 1]),
                ));
            }
        }
        let mut out = BatchOutput::with_capacity(n);
        for (i, row) in cir.chunks_exact(m).enumerate() {
            let o = self.process(row, fp_index[i], channel[i], t_s[i])?;
            out.push(&o);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const TS: f64 = 1.0 / (2.0 * 499.2e6);
    const TX: [f64; 3] = [0.186, 0.0, 0.181];
    const RX: [f64; 3] = [0.0, 0.0, 0.0];
    const FREQS: [f64; 2] = [6489.6e6, 7987.2e6];

    /// Band-limited CIR: a LOS pulse at `los_bin` and a target pulse at the excess delay of
    /// distance `d`, with carrier phases `-2 pi L / lambda` (common oscillator phase `theta`).
    fn synthetic_cir(d_m: f64, slot: usize, theta: f64, los_bin: f64, m: usize) -> Vec<Complex64> {
        let g = Geometry::new(TX, RX).unwrap();
        let lambda = SPEED_OF_LIGHT_AIR_MPS / FREQS[slot];
        let direct = g.direct_path_m();
        let path = g.path_m(d_m);
        let excess_bins = (path - direct) / (SPEED_OF_LIGHT_AIR_MPS * TS);
        let pulse = |x: f64| (-0.5 * (x / 0.6).powi(2)).exp();
        (0..m)
            .map(|k| {
                let x = k as f64;
                let los = Complex64::from_polar(1.0, theta - 2.0 * PI * direct / lambda)
                    * pulse(x - los_bin);
                let tgt = Complex64::from_polar(0.5, theta - 2.0 * PI * path / lambda)
                    * pulse(x - los_bin - excess_bins);
                los + tgt + Complex64::new(0.01 * (x * 1.7).sin(), 0.01 * (x * 2.3).cos())
            })
            .collect()
    }

    fn ranger(stages: Stages) -> Ranger {
        Ranger::new(
            &[5, 9],
            &FREQS,
            TX,
            RX,
            TS,
            stages,
            RangerParams::paper_defaults(2),
            42,
        )
        .unwrap()
    }

    #[test]
    fn stages_parse() {
        for s in ["A", "AD", "ABD", "ABCD"] {
            assert_eq!(Stages::parse(s).unwrap().as_str(), s);
        }
        assert!(Stages::parse("ABC").is_err());
        assert!(Stages::parse("").is_err());
    }

    #[test]
    fn stage_a_recovers_the_coarse_distance() {
        let mut r = ranger(Stages::A);
        let cir = synthetic_cir(2.0, 0, 0.3, 10.0, 50);
        let o = r.process(&cir, 10.0, 5, 0.0).unwrap();
        assert!(o.detected);
        assert!(
            (o.los_position_bins - 10.0).abs() < 0.05,
            "{}",
            o.los_position_bins
        );
        assert!(
            (o.coarse_distance_m - 2.0).abs() < 0.05,
            "{}",
            o.coarse_distance_m
        );
        assert_eq!(o.distance_m, o.coarse_distance_m);
        assert!(o.velocity_mps.is_nan() && o.ess.is_nan() && !o.phase_used);
        assert!(o.dphi_rad.is_nan());
        // NaN fp_index: the first strong local maximum is the LOS
        let o = r.process(&cir, f64::NAN, 9, 0.008).unwrap();
        assert!((o.los_position_bins - 10.0).abs() < 0.05);
    }

    #[test]
    fn los_referenced_phase_cancels_the_oscillator_and_tracks_motion() {
        let mut r = ranger(Stages::ABCD);
        let lambda = SPEED_OF_LIGHT_AIR_MPS / FREQS[0];
        let g = Geometry::new(TX, RX).unwrap();
        // a lambda/8 step of the path, with a different common (oscillator) phase
        let d0 = 2.0;
        let o0 = r
            .process(&synthetic_cir(d0, 0, 1.0, 10.0, 50), 10.0, 5, 0.0)
            .unwrap();
        let d1 = d0 + lambda / 8.0 / g.path_derivative(d0);
        let o1 = r
            .process(&synthetic_cir(d1, 0, -2.5, 10.0, 50), 10.0, 5, 0.016)
            .unwrap();
        assert!(o0.dphi_rad.is_nan());
        let expect = wrap_rad(-2.0 * PI * (g.path_m(d1) - g.path_m(d0)) / lambda);
        assert!(
            (wrap_rad(o1.dphi_rad - expect)).abs() < 0.05,
            "{} vs {expect}",
            o1.dphi_rad
        );
        assert!(o1.phase_used);
        assert!(o1.distance_m.is_finite() && o1.ess.is_finite());
    }

    #[test]
    fn track_a_moving_target_through_all_stages() {
        let mut r = ranger(Stages::ABCD);
        let mut last = None;
        for step in 0..200 {
            let t = step as f64 * 0.008;
            let d = 1.8 + 0.3 * t;
            let slot = step % 2;
            let cir = synthetic_cir(d, slot, step as f64 * 0.77, 10.0, 50);
            let o = r.process(&cir, 10.0, [5, 9][slot], t).unwrap();
            last = Some((d, o));
        }
        let (d, o) = last.unwrap();
        // the synthetic pulse shape biases the coarse range slightly; the filter follows it
        assert!((o.distance_m - d).abs() < 0.05, "{} vs {d}", o.distance_m);
        assert!((o.velocity_mps - 0.3).abs() < 0.1, "{}", o.velocity_mps);
    }

    #[test]
    fn batch_equals_streaming_and_rejects_bad_input() {
        let m = 50;
        let mut cirs = Vec::new();
        let mut chans = Vec::new();
        let mut ts = Vec::new();
        for step in 0..20 {
            cirs.extend(synthetic_cir(
                2.0 + 0.001 * step as f64,
                step % 2,
                0.1,
                10.0,
                m,
            ));
            chans.push([5u8, 9][step % 2]);
            ts.push(step as f64 * 0.008);
        }
        let fp = vec![10.0; 20];
        let batch = ranger(Stages::ABD)
            .process_batch(&cirs, m, &fp, &chans, &ts)
            .unwrap();
        let mut r = ranger(Stages::ABD);
        for i in 0..20 {
            let o = r
                .process(&cirs[i * m..(i + 1) * m], fp[i], chans[i], ts[i])
                .unwrap();
            assert_eq!(o.distance_m.to_bits(), batch.distance_m[i].to_bits());
            assert_eq!(o.resampled, batch.resampled[i]);
        }
        let mut r = ranger(Stages::ABD);
        assert!(r
            .process_batch(&cirs, m, &fp, &[5; 20].map(|c| c + 1), &ts)
            .is_err());
        let mut back = ts.clone();
        back[3] = -1.0;
        assert!(r.process_batch(&cirs, m, &fp, &chans, &back).is_err());
        assert!(r
            .process_batch(&cirs[..m * 19], m, &fp, &chans, &ts)
            .is_err());
        assert!(r.process(&cirs[..m], 10.0, 7, 0.0).is_err());
        assert!(r.process(&cirs[..1], 10.0, 5, 0.0).is_err());
        assert!(r.process(&cirs[..m], f64::INFINITY, 5, 0.0).is_err());
        // nothing was processed by the failed calls: the filter is still uninitialised
        assert!(!r.filter().unwrap().is_initialized());
    }

    #[test]
    fn densest_value_picks_the_biggest_cluster() {
        let mut scratch = Vec::new();
        let z = [3.7, 2.5, 2.52, 2.48, 3.69, 2.6];
        assert!((densest_value(&z, 0.07, &mut scratch) - 2.5).abs() < 1e-12);
        assert!(densest_value(&[], 0.07, &mut scratch).is_nan());
        // ties: the earliest centre
        assert_eq!(densest_value(&[1.0, 5.0], 0.07, &mut scratch), 1.0);
    }

    #[test]
    fn extended_defaults_wait_for_the_init_window_and_track() {
        let mut r = Ranger::new(
            &[5, 9],
            &FREQS,
            TX,
            RX,
            TS,
            Stages::ABCD,
            RangerParams::defaults(2),
            42,
        )
        .unwrap();
        let mut last = None;
        for step in 0..200 {
            let t = step as f64 * 0.008;
            let slot = step % 2;
            let o = r
                .process(
                    &synthetic_cir(2.0, slot, step as f64 * 0.77, 10.0, 50),
                    10.0,
                    [5, 9][slot],
                    t,
                )
                .unwrap();
            assert_eq!(o.distance_m.is_finite(), t >= 0.5 - 1e-9, "t {t}");
            last = Some(o);
        }
        let o = last.unwrap();
        assert!((o.distance_m - 2.0).abs() < 0.05, "{}", o.distance_m);
        let bad = RangerParams {
            range_candidates: 17,
            ..RangerParams::defaults(2)
        };
        assert!(Ranger::new(&[5, 9], &FREQS, TX, RX, TS, Stages::ABCD, bad, 0).is_err());
    }
}
