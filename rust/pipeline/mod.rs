//! One capture through stages A-D, and a batch loop over captures.
//!
//! [`Ranger::process`] runs the stages of docs/architecture.md in order, each a function of
//! its own: stage A ([`Ranger::stage_a`]: upsampling, CFAR, LOS), candidate qualification,
//! top-K and fallback ([`candidates`]), the filter's prediction, the phase target's
//! association, stage B's phase and stage C's gate ([`Ranger::phase_and_gate`]), and stage D's
//! update or acquisition ([`Ranger::update_filter`], [`acquisition`]).
//!
//! Per channel slot the [`Ranger`] keeps the previous LOS-referenced phase and the previous
//! excess delay; it owns its [`Upsampler`], CFAR workspace and the upsampled buffer, so
//! [`Ranger::process`] does not allocate once its buffers have grown: after the first capture
//! of a given CIR length and the filter's start-up window (rust/tests/hot_loop_allocations.rs).

pub mod acquisition;
mod candidates;
pub mod output;
pub mod params;
pub mod stages;

pub use acquisition::densest_value;
pub use output::{BatchOutput, CaptureOutput, Column, Value, CAPTURE_FIELDS};
pub use params::RangerParams;
pub use stages::Stages;

use crate::cfar::CfarWorkspace;
use crate::filter::ParticleFilter;
use crate::geometry::Geometry;
use crate::peak::find_los;
use crate::reliability::confidence_scalar;
use crate::spline::{upsampled_len, Upsampler};
use crate::{
    check_finite, check_len, check_positive, wrap_rad, CirSample, Complex64, CoreError, CoreResult,
    SPEED_OF_LIGHT_AIR_MPS,
};
use candidates::{fallback_target, Candidates, RangeScale, Target};

/// Stage B and C's outcome for one capture.
#[derive(Debug, Clone, Copy)]
struct PhaseOutcome {
    phase_rad: f64,
    dphi_rad: f64,
    confidence: f64,
    /// `dphi_rad` if the phase term is used, NaN otherwise.
    dphi_used: f64,
}

/// Streaming ranger: stages A-D over captures of several channels.
#[derive(Debug, Clone)]
pub struct Ranger {
    stages: Stages,
    params: RangerParams,
    scale: RangeScale,
    channels: Vec<u8>,
    /// Per slot: LOS-referenced phase of the last capture that produced one (NaN: none).
    prev_phase_rad: Vec<f64>,
    /// Per slot: `target_pos - los_pos` of the last capture with a phase target, bins (NaN:
    /// none).
    prev_excess_bins: Vec<f64>,
    candidates: Candidates,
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
        check_channels(channels)?;
        let k = channels.len();
        check_len("center_frequencies_hz", k, center_frequencies_hz.len())?;
        for &f in center_frequencies_hz {
            check_positive("center_frequencies_hz", f)?;
        }
        check_positive("cir_sample_period_s", cir_sample_period_s)?;
        params.validate(k)?;
        let geometry = Geometry::new(tx_position_m, rx_position_m)?;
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
            None
        };
        Ok(Self {
            stages,
            params,
            scale: RangeScale {
                geometry,
                sample_period_s: cir_sample_period_s,
            },
            channels: channels.to_vec(),
            prev_phase_rad: vec![f64::NAN; k],
            prev_excess_bins: vec![f64::NAN; k],
            candidates: Candidates::new(),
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
        let slot = self.check_capture(fp_index, channel, t_s)?;
        let mut out = CaptureOutput::empty(t_s, channel);
        // --- A: upsampling, CFAR, LOS; candidates, the stage-A target ---
        let (los_cell, los_pos) = self.stage_a(cir, fp_index)?;
        let los_value = self.upsampled[los_cell];
        let (stage_a, detected) = self.choose_candidates(slot, los_pos);
        // --- D's prediction first: the phase association needs the predicted mean ---
        let predicted_m = self.predict(t_s)?;
        let target = self.associate(stage_a, predicted_m);
        // --- B and C: LOS-referenced phase of the phase target, its gate ---
        let phase = self.phase_and_gate(slot, &target, los_pos, los_value);
        out.los_position_bins = los_pos;
        out.target_position_bins = target.pos;
        out.detected = detected;
        out.snr_db = target.snr_db;
        out.coarse_distance_m = stage_a.coarse_m;
        out.phase_rad = phase.phase_rad;
        out.dphi_rad = phase.dphi_rad;
        out.confidence = phase.confidence;
        // --- D: update (or delayed initialisation) ---
        if self.filter.is_some() {
            self.update_filter(slot, t_s, phase.dphi_used, &mut out)?;
        } else {
            out.distance_m = stage_a.coarse_m;
        }
        Ok(out)
    }

    /// The capture's slot; checks the time and the first-path index.
    fn check_capture(&self, fp_index: f64, channel: u8, t_s: f64) -> CoreResult<usize> {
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
        Ok(slot)
    }

    /// Stage A's signal processing: upsampling, CFAR and the LOS peak; returns the LOS cell
    /// and its position in bins.
    fn stage_a<T: CirSample>(&mut self, cir: &[T], fp_index: f64) -> CoreResult<(usize, f64)> {
        let f = self.params.upsample_factor;
        let n_up = upsampled_len(cir.len(), f)?;
        if self.upsampled.len() != n_up {
            self.upsampled.resize(n_up, Complex64::new(0.0, 0.0));
        }
        self.upsampler.upsample_into(cir, f, &mut self.upsampled)?;
        self.cfar.run(&self.upsampled, f, &self.params.cfar)?;
        find_los(self.cfar.magnitude(), f, fp_index, &self.params.los)
    }

    /// Qualifying candidates, the range candidates and their weights; returns the stage-A
    /// target (the highest-SNR qualifying candidate, or the fallback at the channel's previous
    /// excess delay) and whether a candidate qualified.
    fn choose_candidates(&mut self, slot: usize, los_pos: f64) -> (Target, bool) {
        let p = &self.params;
        let det = &self.cfar.detections;
        let cands = &mut self.candidates;
        cands.qualify(
            det,
            los_pos,
            p.los_exclusion_bins,
            p.max_distance_m,
            &self.scale,
        );
        cands.rank(det, p.range_candidates);
        let stage_a = match cands.best() {
            Some((i, d)) => Target::of_detection(det, i, d),
            None => fallback_target(
                self.prev_excess_bins[slot],
                los_pos,
                p.upsample_factor,
                &self.cfar,
                &self.upsampled,
                &self.scale,
            ),
        };
        let detected = cands.best().is_some();
        let (slope, midpoint) = (
            p.confidence_slope_per_db[slot],
            p.confidence_midpoint_db[slot],
        );
        cands.weigh(det, slope, midpoint, stage_a.coarse_m);
        (stage_a, detected)
    }

    /// Stage D's prediction to `t_s` when the filter runs; returns the predicted mean when the
    /// phase association reads it (NaN otherwise).
    fn predict(&mut self, t_s: f64) -> CoreResult<f64> {
        let gate = self.params.phase_association_gate_m;
        let last_t_s = self.last_t_s;
        match self.filter.as_mut() {
            Some(pf) if pf.is_initialized() => {
                pf.predict(t_s - last_t_s)?;
                // (a pass over the particles: only the association gate reads it)
                Ok(if gate > 0.0 { pf.mean_d_m() } else { f64::NAN })
            }
            _ => Ok(f64::NAN),
        }
    }

    /// The phase target: the qualifying candidate nearest the predicted mean if within the
    /// association gate, otherwise the stage-A target.
    fn associate(&self, stage_a: Target, predicted_m: f64) -> Target {
        let gate = self.params.phase_association_gate_m;
        if !(gate > 0.0 && predicted_m.is_finite()) {
            return stage_a;
        }
        match self.candidates.nearest(predicted_m) {
            // coarse_m not used: coarse_distance_m is stage A's
            Some((i, e)) if e <= gate => Target::of_detection(&self.cfar.detections, i, f64::NAN),
            _ => stage_a,
        }
    }

    /// Stage B (`phi = angle(u_t conj(u_los))`, `dphi = wrap(phi - phi_prev)` per channel) and
    /// stage C (sigmoid confidence, threshold and continuity) for the phase target.
    fn phase_and_gate(
        &mut self,
        slot: usize,
        target: &Target,
        los_pos: f64,
        los_value: Complex64,
    ) -> PhaseOutcome {
        // continuity: |excess - excess_prev| <= continuity_bins (NaN jump, no previous phase
        // target: continuous)
        let excess = target.pos - los_pos;
        let jump = (excess - self.prev_excess_bins[slot]).abs();
        let continuous = jump.is_nan() || jump <= self.params.phase_continuity_bins;
        if target.pos.is_finite() {
            self.prev_excess_bins[slot] = excess;
        }
        let (phase_rad, dphi_rad) = if target.pos.is_finite() {
            let phi = (target.value * los_value.conj()).arg();
            let prev = self.prev_phase_rad[slot];
            self.prev_phase_rad[slot] = phi;
            (phi, wrap_rad(phi - prev))
        } else {
            (f64::NAN, f64::NAN)
        };
        // confidence = 1 / (1 + exp(-slope (snr - midpoint)))
        let confidence = confidence_scalar(
            target.snr_db,
            self.params.confidence_slope_per_db[slot],
            self.params.confidence_midpoint_db[slot],
        );
        let gate_open = !self.stages.uses_gating()
            || (confidence >= self.params.confidence_threshold && continuous);
        let use_phase = self.stages.uses_phase() && gate_open;
        PhaseOutcome {
            phase_rad,
            dphi_rad,
            confidence,
            dphi_used: if use_phase { dphi_rad } else { f64::NAN },
        }
    }

    /// Stage D: the measurement update of a running filter, or the (delayed) initialisation;
    /// fills the filter's outputs.
    fn update_filter(
        &mut self,
        slot: usize,
        t_s: f64,
        dphi_used: f64,
        out: &mut CaptureOutput,
    ) -> CoreResult<()> {
        let running = self.filter_initialized();
        if !running && !self.start_filter(slot, t_s, out)? {
            return Ok(()); // nothing to start the filter from yet
        }
        let Some(pf) = self.filter.as_mut() else {
            return Ok(());
        };
        if running {
            let c = &self.candidates;
            out.ess = pf.update_candidates(slot, c.ranges_m(), c.weights(), dphi_used)?;
            out.phase_used = dphi_used.is_finite();
        }
        self.last_t_s = t_s;
        let est = pf.estimate();
        out.distance_m = est.mean_d_m;
        out.velocity_mps = est.mean_v_mps;
        out.std_m = est.std_d_m;
        out.resampled = pf.resample_if_needed();
        Ok(())
    }

    /// Starts the filter when the acquisition has a start value; returns whether it started.
    /// The initialising capture applies no weight (its range already placed the cloud) but
    /// stores `prev_d[slot] = d`, so the next capture of the channel has a phase reference.
    fn start_filter(&mut self, slot: usize, t_s: f64, out: &mut CaptureOutput) -> CoreResult<bool> {
        let start_m = self.start_value(t_s, out.detected, out.coarse_distance_m);
        let Some(pf) = self.filter.as_mut() else {
            return Ok(false);
        };
        if !start_m.is_finite() {
            return Ok(false);
        }
        pf.initialize(start_m, 0.0)?;
        out.ess = pf.update(slot, f64::NAN, f64::NAN)?;
        self.init_z_m.clear();
        Ok(true)
    }

    /// The start value: with `init_window_s > 0` the densest stage-A coarse distance of the
    /// detected captures once `t - t_first >= window` (NaN before); otherwise (the paper) the
    /// capture's own coarse distance.
    fn start_value(&mut self, t_s: f64, detected: bool, coarse_m: f64) -> f64 {
        let window_s = self.params.init_window_s;
        if window_s <= 0.0 {
            return coarse_m;
        }
        if detected {
            if self.init_z_m.is_empty() {
                self.init_t0_s = t_s;
            }
            self.init_z_m.push(coarse_m);
        }
        if self.init_z_m.is_empty() || t_s - self.init_t0_s < window_s {
            return f64::NAN;
        }
        let radius = self.params.filter.range_std_m;
        densest_value(&self.init_z_m, radius, &mut self.init_scratch)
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

/// At least one channel, all distinct.
fn check_channels(channels: &[u8]) -> CoreResult<()> {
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
    Ok(())
}

#[cfg(test)]
mod tests;
