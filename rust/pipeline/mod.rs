//! One capture through stages A-D, and a batch loop over captures.
//!
//! [`Ranger::process`] runs the stages of docs/architecture.md in order, each a function of
//! its own: stage A ([`Ranger::stage_a`]: upsampling, CFAR, LOS), candidate qualification,
//! top-K and fallback ([`candidates`]), the filter's prediction, the phase target's
//! association, stage B's phase and stage C's gate ([`Ranger::phase_and_gate`]), and stage D's
//! update or acquisition ([`Ranger::update_filter`], [`acquisition`]).
//!
//! Robustness (docs/robustness.md): the [`acquisition`] fits distance and velocity to the
//! recent captures' candidates, [`health`] watches the associations and declares a track lost,
//! and the filter's likelihoods carry outlier components.
//!
//! Per channel slot the [`Ranger`] keeps the previous LOS-referenced phase and the previous
//! excess delay; it owns its [`Upsampler`], CFAR workspace and the upsampled buffer, so
//! [`Ranger::process`] does not allocate once its buffers have grown: after the first capture
//! of a given CIR length and the filter's start-up window (rust/tests/hot_loop_allocations.rs).

pub mod acquisition;
mod candidates;
pub mod clock;
pub mod companions;
pub mod fixed_echoes;
pub mod health;
pub mod los_anchor;
pub mod merged;
mod occupancy;
pub mod output;
pub mod params;
pub mod self_echoes;
pub mod stages;
pub mod velocity_check;

pub use acquisition::{Acquisition, AcquisitionParams, Fit};
pub use clock::CaptureClock;
pub use companions::Companions;
pub use fixed_echoes::FixedEchoes;
pub use health::{Health, TrackState};
pub use los_anchor::LosAnchor;
pub use merged::MergedEchoes;
pub use output::{BatchOutput, CaptureOutput, Column, Value, CAPTURE_FIELDS};
pub use params::RangerParams;
pub use self_echoes::SelfEchoes;
pub use stages::Stages;
pub use velocity_check::VelocityCheck;

use crate::cfar::CfarWorkspace;
use crate::filter::likelihood::MAX_RANGE_CANDIDATES;
use crate::filter::{Outliers, ParticleFilter, StateBounds};
use crate::geometry::Geometry;
use crate::math::ema_step;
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

/// How the filter starts.
#[derive(Debug, Clone, Copy)]
enum Start {
    /// At a distance with velocity 0 and the configured spreads (the paper).
    Fixed(f64),
    /// At the acquisition's fitted line.
    Fitted(Fit),
}

/// Candidates per capture the acquisition keeps (at least: the range term may take more; the
/// target is not the strongest echo in every capture).
const ACQUISITION_CANDIDATES: usize = 4;
/// A running track is kept while this fraction of the acquisition's support is met (hysteresis:
/// harder to acquire than to keep).
const KEEP_SUPPORT: f64 = 0.75;
/// The radar's own echoes (the LOS's floor bounce and sidelobes, the mount) lie within this many
/// bins after the LOS (a 25 cm mount height puts the floor bounce ~1.5 bins late).
const NEAR_ECHO_BINS: f64 = 3.0;
/// The range term's validation gate, in standard deviations of the predicted range.
const RANGE_GATE_SIGMAS: f64 = 5.0;
/// The validation gate is at least this wide, m (about 1.7 CIR bins of distance).
const MIN_RANGE_GATE_M: f64 = 0.25;
/// The acquisition window when `init_window_s = 0` (re-acquisition only), s.
const DEFAULT_ACQUISITION_WINDOW_S: f64 = 0.5;
/// The fit starts once the window spans this fraction of its length.
const FULL_WINDOW: f64 = 0.9;
/// The fit's velocity grid covers at most this speed, m/s.
const MAX_FIT_SPEED_MPS: f64 = 10.0;
/// The fit's inlier tolerance is at least this, m.
const MIN_FIT_TOL_M: f64 = 0.05;
/// Start spreads of the velocity from a fit, m/s: wide enough for the fit's error, narrow
/// enough to stay inside one phase-alias interval (lambda / (2 dt) = 1.17 m/s on channel 9
/// at 62.5 captures/s per channel; at 30 per channel, 0.56 m/s, it is not: there a start
/// while braking needs the window's end velocity, `Ranger::start_fit`; a cap at a third of
/// the interval changed nothing, docs/robustness.md).
const MIN_START_SPEED_STD_MPS: f64 = 0.1;
const MAX_START_SPEED_STD_MPS: f64 = 0.4;
/// The uniform range outlier term spans at least this, m.
const MIN_OUTLIER_SPAN_M: f64 = 1.0;
/// Soft gating keeps at least this inlier probability (the hard gate has passed).
const MIN_PHASE_INLIER: f64 = 0.05;
/// Time constant of the tracked echo's level, s (50 captures at 125 captures/s; a hit weighs
/// the capture interval, [`clock`]).
const LEVEL_TAU_S: f64 = 0.4;

/// The velocity spread a start from `fit` gets, m/s: its standard error, widened (the filter
/// refines what the fit gives), within [`MIN_START_SPEED_STD_MPS`]..[`MAX_START_SPEED_STD_MPS`]
/// (a NaN standard error gives the widest spread, not NaN).
fn start_speed_std_mps(fit: &Fit) -> f64 {
    let se_v = 2.0 * fit.v_std_mps;
    if se_v.is_finite() {
        se_v.clamp(MIN_START_SPEED_STD_MPS, MAX_START_SPEED_STD_MPS)
    } else {
        MAX_START_SPEED_STD_MPS
    }
}

/// The acquisition window: `init_window_s`, or [`DEFAULT_ACQUISITION_WINDOW_S`] when 0.
fn acquisition_window_s(p: &RangerParams) -> f64 {
    if p.init_window_s > 0.0 {
        p.init_window_s
    } else {
        DEFAULT_ACQUISITION_WINDOW_S
    }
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
    /// Per slot: the time of that capture, s (NaN: none).
    prev_excess_t_s: Vec<f64>,
    candidates: Candidates,
    filter: Option<ParticleFilter>,
    /// Time of the last capture processed by the filter (NaN: none).
    last_t_s: f64,
    /// The mean interval between captures, of all channels and per slot: what the averages'
    /// time constants are turned into weights with ([`clock`]).
    clock: CaptureClock,
    slot_clocks: Vec<CaptureClock>,
    /// Recent captures' ranked candidates, for the (re-)acquisition's fit.
    acquisition: Acquisition,
    health: Health,
    fixed_echoes: FixedEchoes,
    velocity_check: VelocityCheck,
    /// Echoes at a steady offset from the track (not the target: kept out of the range term).
    companions: Companions,
    /// The radar's own echoes, learnt per channel and subtracted after the LOS, and where the
    /// LOS follows the first-path index.
    self_echoes: SelfEchoes,
    los_anchor: LosAnchor,
    /// The learned pulse width per channel and the resolution of merged echoes.
    merged: MergedEchoes,
    /// Last posterior (mean d, mean v, std d) of the filter: the health's prediction.
    last_estimate: (f64, f64, f64),
    /// The tracked echo's amplitude relative to the LOS's, averaged over its hits, dB (NaN:
    /// none yet): the unmasking in its gate takes only a peak this strong (within the
    /// re-acquisition's margin).
    track_level_db: f64,
    /// Observable distances: the geometry's least, and the window's far end (the latest
    /// capture's), m.
    d_min_m: f64,
    d_max_m: f64,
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
            None
        };
        Ok(Self {
            stages,
            scale: RangeScale {
                geometry,
                sample_period_s: cir_sample_period_s,
                offset_m: 0.0,
            },
            channels: channels.to_vec(),
            prev_phase_rad: vec![f64::NAN; k],
            prev_excess_bins: vec![f64::NAN; k],
            prev_excess_t_s: vec![f64::NAN; k],
            candidates: Candidates::new(),
            filter,
            last_t_s: f64::NAN,
            clock: CaptureClock::new(),
            slot_clocks: vec![CaptureClock::new(); k],
            acquisition: Acquisition::new(AcquisitionParams {
                window_s: acquisition_window_s(&params),
                max_speed_mps: params.max_speed_mps.min(MAX_FIT_SPEED_MPS),
                tol_m: params.filter.range_std_m.max(MIN_FIT_TOL_M),
                min_support: params.acquisition_min_support,
            }),
            health: Health::new(
                params.lost_after_s,
                KEEP_SUPPORT * params.acquisition_min_support,
            ),
            last_estimate: (f64::NAN, f64::NAN, f64::NAN),
            track_level_db: f64::NAN,
            fixed_echoes: FixedEchoes::new(),
            velocity_check: VelocityCheck::new(),
            companions: Companions::new(),
            self_echoes: SelfEchoes::new(k, params.upsample_factor),
            los_anchor: LosAnchor::new(k),
            merged: MergedEchoes::new(k),
            // the plate cannot be nearer than the antennas: d(L) at L = |tx - rx|
            d_min_m: geometry.distance_m(geometry.direct_path_m()),
            d_max_m: f64::INFINITY,
            upsampler: Upsampler::new(),
            upsampled: Vec::new(),
            cfar: CfarWorkspace::new(),
            params,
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

    /// Processes one capture. Errors (unknown channel, non-finite CIR or time, fewer than 2
    /// CIR samples; time going backwards for the filter without track recovery) leave the
    /// state unchanged. With track recovery, time going backwards or jumping re-acquires.
    pub fn process<T: CirSample>(
        &mut self,
        cir: &[T],
        fp_index: f64,
        channel: u8,
        t_s: f64,
    ) -> CoreResult<CaptureOutput> {
        let slot = self.check_capture(fp_index, channel, t_s)?;
        let mut out = CaptureOutput::empty(t_s, channel);
        // (committed once stage A has taken the capture: an error leaves the clocks as well)
        let (clock, slot_clock) = (self.clock, self.slot_clocks[slot]);
        self.clock = clock.ticked(t_s);
        self.slot_clocks[slot] = slot_clock.ticked(t_s);
        // the running track's prediction and gate, once: stage A's unmasking, the health's
        // association, the range term's validation gate and a look all read it
        let track = self.track_gate(t_s);
        // --- A: upsampling, CFAR, LOS; candidates, the stage-A target ---
        let (los_cell, los_pos) = match self.stage_a(cir, fp_index, slot, track) {
            Ok(los) => los,
            Err(e) => {
                (self.clock, self.slot_clocks[slot]) = (clock, slot_clock);
                return Err(e);
            }
        };
        let los_value = self.upsampled[los_cell];
        let (stage_a, detected) = self.choose_candidates(slot, los_pos);
        // (after the candidates: the scale carries this capture's channel offset now)
        self.d_max_m = self.window_end_m(cir.len(), los_pos);
        // lost at the capture that declared it; acquiring from the next one
        self.health.next_capture();
        self.watch_time(t_s);
        self.remember(t_s);
        // --- D's prediction first: the phase association needs the predicted mean ---
        let hit_snr_db = self.health_association(track, los_cell);
        let predicted_m = self.predict(t_s)?;
        let target = self.associate(stage_a, predicted_m);
        // --- B and C: LOS-referenced phase of the phase target, its gate ---
        let phase = self.phase_and_gate(slot, &target, (los_pos, los_value), (t_s, track));
        out.los_position_bins = los_pos;
        out.target_position_bins = target.pos;
        out.detected = detected;
        out.snr_db = target.snr_db;
        out.coarse_distance_m = stage_a.coarse_m;
        out.phase_rad = phase.phase_rad;
        out.dphi_rad = phase.dphi_rad;
        out.confidence = phase.confidence;
        // --- D: update (or acquisition), then the track's health ---
        if self.filter.is_some() {
            self.update_filter(slot, t_s, &phase, (hit_snr_db, track), &mut out)?;
        } else {
            out.distance_m = stage_a.coarse_m;
            out.state = if detected {
                TrackState::Tracking
            } else {
                TrackState::Coasting
            } as u8;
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
        if !self.params.track_recovery && self.filter_initialized() && t_s < self.last_t_s {
            return Err(CoreError::invalid(
                "t_s",
                format!("a time >= the previous capture's {} s", self.last_t_s),
                t_s,
            ));
        }
        Ok(slot)
    }

    /// With track recovery: time going backwards, or a gap over `max_gap_s` since the last
    /// capture the filter saw, loses the track (a prediction over a gap is a guess, and the
    /// window's old captures say nothing of now).
    fn watch_time(&mut self, t_s: f64) {
        let gap = t_s - self.last_t_s;
        if self.params.track_recovery && (gap < 0.0 || gap > self.params.max_gap_s) {
            self.acquisition.clear();
            self.lose_track(t_s);
        }
    }

    /// Declares the track lost (the state lost at this capture, acquiring from the next until
    /// a fit is taken) and stops the filter.
    fn lose_track(&mut self, t_s: f64) {
        self.health.lose(t_s);
        if let Some(pf) = self.filter.as_mut() {
            pf.reset();
        }
        self.last_t_s = f64::NAN;
    }

    /// The far end of the window as a distance: the coarse distance of the last CIR sample,
    /// capped by `max_distance_m`.
    fn window_end_m(&self, m: usize, los_pos: f64) -> f64 {
        let end = self.scale.coarse_distance_m(m as f64 - 1.0 - los_pos);
        if self.params.max_distance_m < end {
            self.params.max_distance_m
        } else {
            end // also for NaN max_distance_m (no limit)
        }
    }

    /// The running track's predicted distance `d + v dt` (the last posterior) and its
    /// innovation gate ([`Health::gate_m`]), m; None without a track, or (with recovery) when
    /// the time since its last capture is a jump, not a prediction.
    fn track_gate(&self, t_s: f64) -> Option<(f64, f64)> {
        let (d, v, std) = self.last_estimate;
        if !self.filter_initialized() || !d.is_finite() {
            return None;
        }
        let dt = t_s - self.last_t_s;
        if self.params.track_recovery && !(dt >= 0.0 && dt <= self.params.max_gap_s) {
            return None;
        }
        Some((
            d + v * dt,
            Health::gate_m(self.params.filter.range_std_m, std),
        ))
    }

    /// The upsampled cell (fractional) of the distance `d_m` on this capture's channel (its
    /// calibrated offset) after the LOS at `los_pos`: excess delay `(L(d + offset) - |tx -
    /// rx|) / (c_air Ts)`, the plane kept beyond the antennas.
    fn distance_cell(&self, slot: usize, los_pos: f64, d_m: f64) -> f64 {
        // (the slot's own offset: the scale carries the previous capture's until the candidates)
        let offset = self.params.range_offset_m[slot];
        let excess = self.scale.excess_bins(d_m, offset, self.d_min_m);
        (los_pos + excess) * self.params.upsample_factor as f64
    }

    /// The upsampled cells `[lo, hi]` of the distances `predicted +- gate`
    /// ([`Self::distance_cell`]).
    fn gate_cells(
        &self,
        slot: usize,
        los_pos: f64,
        (predicted, gate): (f64, f64),
    ) -> (usize, usize) {
        let cell = |d: f64| self.distance_cell(slot, los_pos, d);
        // (float to usize saturates: NaN and negatives are 0)
        (
            cell(predicted - gate).floor() as usize,
            cell(predicted + gate).ceil() as usize,
        )
    }

    /// Stage A's signal processing: upsampling, the LOS peak (with `subtract_own_echoes` the
    /// radar's own echoes subtracted after it near a running track, [`self_echoes`]) and CFAR
    /// (with the side test of `cfar_side_ratio` against masking, and with it and track
    /// recovery the unmasking of the tracked echo's peak in the running track's gate; with
    /// `resolve_merged_echoes` the wide peaks split into two pulses, [`merged`]); returns the
    /// LOS cell and its position.
    fn stage_a<T: CirSample>(
        &mut self,
        cir: &[T],
        fp_index: f64,
        slot: usize,
        gate: Option<(f64, f64)>,
    ) -> CoreResult<(usize, f64)> {
        let f = self.params.upsample_factor;
        let n_up = upsampled_len(cir.len(), f)?;
        if self.upsampled.len() != n_up {
            self.upsampled.resize(n_up, Complex64::new(0.0, 0.0));
        }
        self.upsampler.upsample_into(cir, f, &mut self.upsampled)?;
        self.cfar.prepare(&self.upsampled, f, &self.params.cfar)?;
        let mut los = find_los(self.cfar.magnitude(), f, fp_index, &self.params.los)?;
        if self.params.subtract_own_echoes {
            let subtracted;
            (los, subtracted) = self.subtract_own_echoes(slot, fp_index, los, gate);
            if subtracted {
                self.cfar.prepare(&self.upsampled, f, &self.params.cfar)?;
            }
        }
        let (los_cell, los_pos) = los;
        self.cfar.choose_sides(self.params.cfar_side_ratio);
        // (the masking remedies are off with the side test, as in the paper)
        let unmask = self.params.track_recovery && self.params.cfar_side_ratio > 1.0;
        if let Some(gate) = gate.filter(|_| unmask) {
            // the tracked echo is not measured against a stronger one beside it
            let (lo, hi) = self.gate_cells(slot, los_pos, gate);
            // a >= a_los 10^((level - margin) / 20)
            let a_los = self.cfar.amplitude()[los_cell];
            let min_db = self.track_level_db - health::STRENGTH_MARGIN_DB;
            self.cfar
                .smallest_of_in(lo, hi, a_los * 10f64.powf(min_db / 20.0));
        }
        self.cfar
            .detect(&self.upsampled, f, self.params.cfar.threshold);
        if self.params.resolve_merged_echoes {
            // the single pulse's width from the LOS's leading side, then the wide peaks where
            // targets may be split into their two echoes
            // (only with a running track, in its gate: the common capture fits nothing)
            let track = gate.filter(|_| self.params.track_recovery).map(|(d, _)| {
                let (lo, hi) = self.gate_cells(slot, los_pos, (d, self.range_gate_m()));
                (lo, hi, self.distance_cell(slot, los_pos, d))
            });
            let m = &mut self.merged;
            let dt = self.slot_clocks[slot].interval_s();
            m.learn_width(slot, self.cfar.magnitude(), (los_cell, los_pos), f, dt);
            let min_pos = los_pos + self.params.los_exclusion_bins;
            let test = (f, los_cell, min_pos, self.params.cfar.threshold);
            m.resolve(slot, &mut self.cfar, &self.upsampled, test, track);
        }
        Ok((los_cell, los_pos))
    }

    /// The radar's own echoes ([`self_echoes`]): a capture with a clean LOS ([`los_anchor`])
    /// is learnt into the channel's template while the track moves; with a running track whose
    /// predicted distance (`gate`, [`Self::track_gate`]) lies within the template, a LOS peak
    /// merged with a later echo is put where the LOS follows the first-path index and the
    /// template is subtracted after the LOS (far from it, the radar's own echoes mask nothing
    /// the track needs, and unmasking static clutter just beyond them let a coasting track
    /// settle on it). Returns the LOS (cell, position in bins) and whether it subtracted (the
    /// CFAR's magnitude must then be prepared again).
    fn subtract_own_echoes(
        &mut self,
        slot: usize,
        fp_index: f64,
        los: (usize, f64),
        gate: Option<(f64, f64)>,
    ) -> ((usize, f64), bool) {
        let f = self.params.upsample_factor as f64;
        let dt = self.slot_clocks[slot].interval_s();
        let anchored = self.los_anchor.observe(slot, (los.1, fp_index), dt);
        if anchored.is_none() {
            // (the previous capture's state and velocity: this capture's come after stage A)
            let speed = if self.health.state() == TrackState::Tracking {
                self.last_estimate.1
            } else {
                f64::NAN
            };
            self.self_echoes
                .learn(slot, &self.upsampled, (los.0, los.1 * f), speed, dt);
        }
        let reach = (los.0 + self.self_echoes.cells()) as f64;
        let near = gate.is_some_and(|(d, _)| self.distance_cell(slot, los.1, d) < reach);
        if !near {
            return (los, false);
        }
        let los = match anchored {
            // (float to usize saturates: negatives are 0)
            Some(pos) => (
                ((pos * f).round() as usize).min(self.upsampled.len().saturating_sub(1)),
                pos,
            ),
            None => los,
        };
        let at = (los.0, los.1 * f);
        (
            los,
            self.self_echoes.subtract(slot, &mut self.upsampled, at),
        )
    }

    /// Qualifying candidates, the ranked candidates and their weights; returns the stage-A
    /// target (the highest-SNR qualifying candidate, or the fallback at the channel's previous
    /// excess delay) and whether a candidate qualified.
    fn choose_candidates(&mut self, slot: usize, los_pos: f64) -> (Target, bool) {
        self.scale.offset_m = self.params.range_offset_m[slot];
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
        let k_ranked = p.range_candidates.max(ACQUISITION_CANDIDATES);
        cands.rank(det, k_ranked, p.range_candidates);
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
        cands.weigh(det, los_pos, slope, midpoint, stage_a.coarse_m);
        (stage_a, detected)
    }

    /// The ranked candidates into the acquisition's window, less those on fixed echoes, and
    /// into the fixed-echo map while the track moves.
    fn remember(&mut self, t_s: f64) {
        let (z, w, snr, excess) = self.candidates.ranked();
        let speed = if self.health.state() == TrackState::Tracking {
            self.last_estimate.1
        } else {
            f64::NAN
        };
        self.fixed_echoes
            .learn(excess, speed, self.clock.interval_s());
        let mut keep = [(0.0, 0.0, 0.0); MAX_RANGE_CANDIDATES];
        let mut n = 0;
        for k in 0..z.len() {
            if !self.fixed_echoes.is_fixed(excess[k]) {
                keep[n] = (z[k], w[k], snr[k]);
                n += 1;
            }
        }
        self.acquisition.push(t_s, &keep[..n]);
    }

    /// The health's association: the SNR of the qualifying candidate nearest the track's
    /// prediction `d + v dt` if within the innovation gate (`track`, [`Self::track_gate`];
    /// NaN: no hit, or no track). A hit updates the tracked echo's level `20 log10(a /
    /// a_los)`; the strongest ranked candidate outside the gate is the track's rival.
    fn health_association(&mut self, track: Option<(f64, f64)>, los_cell: usize) -> f64 {
        let Some((predicted, gate)) = track else {
            return f64::NAN;
        };
        let dt = self.clock.interval_s();
        let hit_snr_db = match self.candidates.nearest(predicted) {
            Some((i, hit_m)) if (hit_m - predicted).abs() <= gate => {
                let det = &self.cfar.detections;
                let level_db = 20.0 * (det.amplitude[i] / self.cfar.amplitude()[los_cell]).log10();
                // level <- (1 - alpha) level + alpha hit, alpha = 1 - exp(-dt / tau) (a zero
                // amplitude teaches nothing)
                if level_db.is_finite() {
                    let alpha = self.clock.weight(LEVEL_TAU_S);
                    self.track_level_db = ema_step(self.track_level_db, level_db, alpha);
                }
                // the other echoes seen with the track's own: their offsets from it (echo to
                // echo, so a cloud drifting off does not move them)
                let others = self.candidates.ranked_other_than(i);
                self.companions.learn(others.map(|d| d - hit_m), dt);
                det.snr_db[i]
            }
            _ => f64::NAN,
        };
        let rival_snr_db = self.candidates.strongest_outside(predicted, gate);
        self.health.observe_rival(rival_snr_db, hit_snr_db, dt);
        hit_snr_db
    }

    /// Stage D's prediction to `t_s` when the filter runs (with track recovery the particles
    /// are then kept in the observable state); returns the predicted mean when the phase
    /// association reads it (NaN otherwise).
    fn predict(&mut self, t_s: f64) -> CoreResult<f64> {
        let gate = self.params.phase_association_gate_m;
        let last_t_s = self.last_t_s;
        let bounds = self.params.track_recovery.then_some(StateBounds {
            d_min_m: self.d_min_m,
            d_max_m: self.d_max_m,
            v_max_mps: self.params.max_speed_mps,
        });
        match self.filter.as_mut() {
            Some(pf) if pf.is_initialized() => {
                pf.predict_within(t_s - last_t_s, bounds)?;
                // (a pass over the particles: only the association gate reads it)
                Ok(if gate > 0.0 { pf.mean_d_m() } else { f64::NAN })
            }
            _ => Ok(f64::NAN),
        }
    }

    /// The phase target: with the association gate and a running filter, the qualifying
    /// candidate nearest the predicted mean if within the gate, and none otherwise (a phase
    /// read off another reflection would steer the filter with that reflection's motion);
    /// without the gate (the paper), the stage-A target.
    fn associate(&self, stage_a: Target, predicted_m: f64) -> Target {
        let gate = self.params.phase_association_gate_m;
        if !(gate > 0.0 && predicted_m.is_finite()) {
            return stage_a;
        }
        match self.candidates.nearest(predicted_m) {
            // coarse_m not used: coarse_distance_m is stage A's
            Some((i, d)) if (d - predicted_m).abs() <= gate => {
                Target::of_detection(&self.cfar.detections, i, f64::NAN)
            }
            _ => Target::NONE,
        }
    }

    /// Stage B (`phi = angle(u_t conj(u_los))`, `dphi = wrap(phi - phi_prev)` per channel) and
    /// stage C (sigmoid confidence, threshold and continuity) for the phase target; `track` is
    /// the running track's prediction at `t_s` ([`Self::track_gate`]).
    fn phase_and_gate(
        &mut self,
        slot: usize,
        target: &Target,
        (los_pos, los_value): (f64, Complex64),
        (t_s, track): (f64, Option<(f64, f64)>),
    ) -> PhaseOutcome {
        // continuity: |excess - excess_prev - moved| <= continuity_bins, `moved` the track's
        // predicted change since (NaN jump, no previous phase target: continuous)
        let excess = target.pos - los_pos;
        let moved = self.predicted_excess_change_bins(slot, t_s, track);
        let jump = (excess - self.prev_excess_bins[slot] - moved).abs();
        let continuous = jump.is_nan() || jump <= self.params.phase_continuity_bins;
        if target.pos.is_finite() {
            self.prev_excess_bins[slot] = excess;
            self.prev_excess_t_s[slot] = t_s;
        }
        let (phase_rad, dphi_rad) = if target.pos.is_finite() {
            let phi = (target.value * los_value.conj()).arg();
            let prev = self.prev_phase_rad[slot];
            self.prev_phase_rad[slot] = phi;
            (phi, wrap_rad(phi - prev))
        } else {
            // no phase target: the next dphi of this channel would span two intervals while
            // the filter's prev_d spans one, so the phase restarts
            self.prev_phase_rad[slot] = f64::NAN;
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

    /// The change of the excess delay that the running track predicts since `slot`'s previous
    /// phase target: `excess(d) - excess(d - v dt)`, `d` the prediction at `t_s` (`track`), `v`
    /// the last velocity, `dt` the time since that target (0 without a track). The continuity
    /// test then allows `continuity_bins` of scatter beyond the motion, whatever the capture
    /// rate: a reflection moving at 2.5 m/s moves 0.27 bins between a channel's captures at
    /// 62.5 per channel, 0.55 at 30, and without this its phase was refused in most captures.
    fn predicted_excess_change_bins(
        &self,
        slot: usize,
        t_s: f64,
        track: Option<(f64, f64)>,
    ) -> f64 {
        let v = self.last_estimate.1;
        let dt = t_s - self.prev_excess_t_s[slot];
        match track {
            Some((d, _)) if v.is_finite() && dt.is_finite() => {
                let offset = self.params.range_offset_m[slot];
                let excess = |x: f64| self.scale.excess_bins(x, offset, self.d_min_m);
                excess(d) - excess(d - v * dt)
            }
            _ => 0.0,
        }
    }

    /// Stage D: the measurement update of a running filter, or the acquisition; fills the
    /// filter's outputs and the track state.
    fn update_filter(
        &mut self,
        slot: usize,
        t_s: f64,
        phase: &PhaseOutcome,
        (hit_snr_db, track): (f64, Option<(f64, f64)>),
        out: &mut CaptureOutput,
    ) -> CoreResult<()> {
        let mut running = self.filter_initialized();
        if running {
            let hit = (hit_snr_db, self.clock.interval_s());
            let state = self
                .health
                .observe(t_s, slot, hit, self.params.track_recovery);
            if state == TrackState::Lost {
                let (d, v, _) = self.last_estimate;
                self.health.remember_lost_track(d, v, self.last_t_s);
                self.lose_track(t_s);
                out.state = state as u8;
                return Ok(());
            }
            if let Some(fit) = self.takeover(t_s, track) {
                self.begin(slot, t_s, Start::Fitted(fit), out)?;
                running = false; // this capture started the filter: no update
            }
        } else if !self.start_filter(slot, t_s, out)? {
            out.state = self.health.state() as u8;
            return Ok(()); // nothing to start the filter from yet
        }
        let outliers = self.outliers(phase.confidence);
        let (z, w, n) = self.gated_ranges(track, outliers.range_weight);
        let Some(pf) = self.filter.as_mut() else {
            return Ok(());
        };
        if running {
            out.ess = pf.update_robust(slot, &z[..n], &w[..n], phase.dphi_used, outliers)?;
            out.phase_used = phase.dphi_used.is_finite();
        }
        self.last_t_s = t_s;
        let est = pf.estimate();
        self.last_estimate = (est.mean_d_m, est.mean_v_mps, est.std_d_m);
        out.distance_m = est.mean_d_m;
        out.velocity_mps = est.mean_v_mps;
        // the reported spread adds the coarse ranges' systematic error, which the cloud (fed
        // captures as if independent) cannot know: std = sqrt(std_cloud^2 + bias^2); the
        // gates keep the cloud's own (last_estimate)
        out.std_m = est.std_d_m.hypot(self.params.range_bias_std_m);
        out.resampled = pf.resample_if_needed();
        out.state = self.health.state() as u8;
        Ok(())
    }

    /// The range term's candidates. With an outlier component, those outside the validation
    /// gate `|z - (d + v dt)| <= RANGE_GATE_SIGMAS sqrt(range_std^2 + std^2)` (at least
    /// [`MIN_RANGE_GATE_M`]; `d + v dt` is `track`'s prediction) are left to it: a heavy-tailed
    /// kernel around an echo half a metre off still pulls the cloud, capture after capture,
    /// while the target's own echo is missed.
    fn gated_ranges(
        &self,
        track: Option<(f64, f64)>,
        outlier_weight: f64,
    ) -> (
        [f64; MAX_RANGE_CANDIDATES],
        [f64; MAX_RANGE_CANDIDATES],
        usize,
    ) {
        let c = &self.candidates;
        let (z, w) = (c.ranges_m(), c.weights());
        let (mut zs, mut ws) = ([0.0; MAX_RANGE_CANDIDATES], [0.0; MAX_RANGE_CANDIDATES]);
        let predicted = track.map_or(f64::NAN, |t| t.0);
        let gate = self.range_gate_m();
        let gating = outlier_weight > 0.0 && predicted.is_finite() && gate.is_finite();
        let det_idx = c.range_detections();
        let mut n = 0;
        for (k, (&zk, &wk)) in z.iter().zip(w).enumerate() {
            // a wide peak left whole biases the range, the farther pulse of a split pair is the
            // other echo: the phase carries the track (acquisition and health still see them)
            let merged = gating && det_idx.get(k).is_some_and(|&i| self.merged.is_merged(i));
            // a steady second echo beside the target walks the cloud onto it
            if merged || (gating && self.companions.claims(zk - predicted)) {
                continue;
            }
            if !gating || (zk - predicted).abs() <= gate {
                zs[n] = zk;
                ws[n] = wk;
                n += 1;
            }
        }
        (zs, ws, n)
    }

    /// The range term's validation gate `max(RANGE_GATE_SIGMAS sqrt(range_std^2 + std^2),
    /// MIN_RANGE_GATE_M)` about the prediction, m (NaN without a posterior spread).
    fn range_gate_m(&self) -> f64 {
        let s = self.params.filter.range_std_m.hypot(self.last_estimate.2);
        if s.is_finite() {
            (RANGE_GATE_SIGMAS * s).max(MIN_RANGE_GATE_M)
        } else {
            f64::NAN
        }
    }

    /// The outlier components of this capture's update: the uniform range term over the
    /// observable distances, and the phase's inlier probability (soft gating: the phase
    /// target's confidence).
    fn outliers(&self, confidence: f64) -> Outliers {
        let p = &self.params;
        let span_m = (self.d_max_m - self.d_min_m).max(MIN_OUTLIER_SPAN_M);
        let mut p_in = 1.0 - p.phase_outlier_weight;
        if p.phase_soft_gating && confidence.is_finite() {
            p_in *= confidence.max(MIN_PHASE_INLIER);
        }
        Outliers {
            range_weight: p.range_outlier_weight,
            range_density_per_m: 1.0 / span_m,
            phase_inlier_probability: p_in,
        }
    }

    /// Starts the filter when the acquisition has a start; returns whether it started. The
    /// initialising capture applies no weight (its range already placed the cloud) but
    /// stores `prev_d[slot] = d`, so the next capture of the channel has a phase reference.
    fn start_filter(&mut self, slot: usize, t_s: f64, out: &mut CaptureOutput) -> CoreResult<bool> {
        let Some(start) = self.start_value(t_s, out.coarse_distance_m) else {
            return Ok(false);
        };
        self.begin(slot, t_s, start, out)
    }

    /// A provisional, doubtful or challenged track's look ([`Health::looks`]): the window's
    /// best line, if it lies outside the track's gate (`track`, [`Self::track_gate`]) and is
    /// strong enough to take the track over; without one, the velocity check.
    fn takeover(&mut self, t_s: f64, track: Option<(f64, f64)>) -> Option<Fit> {
        if !self.params.track_recovery {
            return None;
        }
        if !self.health.looks(t_s) {
            return self.velocity_takeover(t_s, track);
        }
        let (predicted, gate) = track?;
        let fit = self.fit_window(t_s)?;
        let elsewhere = (fit.d_m - predicted).abs() > gate;
        let takes_over = self.health.takes_over(t_s, fit.snr_db, fit.d_m, predicted);
        (elsewhere && takes_over).then_some(fit)
    }

    /// A troubled track's velocity check ([`velocity_check`]): the window's best line, if it
    /// is near the track, as strong as its target and moving at another velocity.
    fn velocity_takeover(&mut self, t_s: f64, track: Option<(f64, f64)>) -> Option<Fit> {
        let (predicted, gate) = track?;
        // only a coasting track looks: the rest reads the candidates and the recent window
        let coasting = self.health.state() == TrackState::Coasting;
        if !coasting {
            return None;
        }
        let support = self.health.best_support();
        let long_db = self.health.long_strength_db();
        let near_db = self
            .candidates
            .strongest_between(predicted, gate, velocity_check::NEAR_M);
        if !self
            .velocity_check
            .looks(t_s, (support, coasting), near_db, long_db)
        {
            return None;
        }
        let fit = self.fit_window(t_s)?;
        let v_mps = self.last_estimate.1;
        // how much of the window the track's own line explains, against what any line needs
        let track_support = self.acquisition.line_support(t_s, predicted, v_mps);
        let support = (track_support, self.params.acquisition_min_support);
        VelocityCheck::takes_over(&fit, (predicted, v_mps), support, long_db).then_some(fit)
    }

    /// Starts (or restarts) the filter at `start`; returns whether it started.
    fn begin(
        &mut self,
        slot: usize,
        t_s: f64,
        start: Start,
        out: &mut CaptureOutput,
    ) -> CoreResult<bool> {
        let Some(pf) = self.filter.as_mut() else {
            return Ok(false);
        };
        self.merged.forget_track();
        self.companions.clear();
        match start {
            Start::Fixed(d) => pf.initialize(d, 0.0)?,
            Start::Fitted(fit) => {
                let fp = pf.params();
                // the fit's standard errors, widened: the filter refines what the fit gives
                // (max/min, not clamp: the configured bounds may cross)
                let sd = (2.0 * fit.d_std_m)
                    .min(fp.init_std_m)
                    .max(0.25 * fp.range_std_m);
                let sv = start_speed_std_mps(&fit);
                pf.initialize_with_spread(fit.d_m, fit.v_mps, sd, sv)?;
            }
        }
        out.ess = pf.update(slot, f64::NAN, f64::NAN)?;
        let (snr, d) = match start {
            Start::Fitted(fit) => (fit.snr_db, fit.d_m),
            Start::Fixed(d) => (out.snr_db, d),
        };
        self.health.started(t_s, snr, d);
        Ok(true)
    }

    /// The start: at the first capture (the paper, `init_window_s = 0`) its own coarse
    /// distance; otherwise the acquisition's fit of distance and velocity once its window is
    /// full, for a lost track only a fit as strong as the lost reflection
    /// ([`Health::accepts`]).
    fn start_value(&mut self, t_s: f64, coarse_m: f64) -> Option<Start> {
        let first = !self.health.ever_started();
        if self.health.first_acquiring() {
            return None; // lost, then acquiring for at least this capture, then tracking
        }
        if first && self.params.init_window_s <= 0.0 {
            return coarse_m.is_finite().then_some(Start::Fixed(coarse_m));
        }
        if self.acquisition.span_s() < FULL_WINDOW * acquisition_window_s(&self.params) {
            return None;
        }
        let fit = self.start_fit(t_s)?;
        self.health
            .accepts(t_s, fit.snr_db)
            .then_some(Start::Fitted(fit))
    }

    /// The fit a start takes: the acquisition's line, or its fit at the window's end
    /// ([`Acquisition::fit_with_end`]) where the line's start would reach half a phase-alias
    /// interval from it. A channel's phase fixes the velocity modulo `A_c = lambda_c / (2
    /// dt_c)` (`dt_c` its capture interval, [`clock`]): a cloud whose velocity is off by more
    /// than `A_c / 2` is pulled onto the alias, not the truth. The line is off by about `D`,
    /// its difference from the end fit, and spread by `sv`, so the end fit starts where
    /// `|D| + sv >= min_c A_c / 2`. At 125 captures/s (62.5 per channel, `A` 1.17 m/s on
    /// channel 9) a line through a braking window stays inside; at 30 per channel (0.56 m/s)
    /// it did not (docs/robustness.md).
    fn start_fit(&mut self, t_s: f64) -> Option<Fit> {
        let d_near_m = self.scale.coarse_distance_m(NEAR_ECHO_BINS);
        let (line, end) =
            self.acquisition
                .fit_with_end(t_s, self.d_min_m, self.d_max_m, d_near_m)?;
        let Some(pf) = self.filter.as_ref() else {
            return Some(line); // (no filter to start)
        };
        let wavelengths_m = pf.wavelengths_m();
        // (a slot without a known interval yet gives NaN, which min passes over)
        let half_alias_mps = wavelengths_m
            .iter()
            .zip(&self.slot_clocks)
            .map(|(lambda, c)| lambda / (4.0 * c.interval_s()))
            .fold(f64::INFINITY, f64::min);
        let off_mps = (end.v_mps - line.v_mps).abs() + start_speed_std_mps(&line);
        Some(if off_mps >= half_alias_mps { end } else { line })
    }

    /// The acquisition's best line over the observable distances at `t_s`; a static one
    /// within [`NEAR_ECHO_BINS`] of the LOS, where the radar's own echoes sit, gives way to a
    /// supported one elsewhere ([`Acquisition::fit`]).
    fn fit_window(&mut self, t_s: f64) -> Option<Fit> {
        let d_near_m = self.scale.coarse_distance_m(NEAR_ECHO_BINS);
        self.acquisition
            .fit(t_s, self.d_min_m, self.d_max_m, d_near_m)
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
        // every sample before any capture runs: a bad row must not leave the state advanced
        // through the rows before it with their outputs lost
        if let Some(k) = cir.iter().position(|s| {
            let z = s.to_c64();
            !(z.re.is_finite() && z.im.is_finite())
        }) {
            return Err(CoreError::invalid(
                "cir",
                "finite samples",
                format!("{} at row {}, sample {}", cir[k].to_c64(), k / m, k % m),
            ));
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
