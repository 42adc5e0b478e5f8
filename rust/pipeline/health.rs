//! Track health: is the filter still on its reflection?
//!
//! Each capture the filter runs on, the qualifying candidate nearest the predicted distance is
//! the association; it is a hit when `|z - d_pred| <= gate`, `gate = GATE_SIGMAS sqrt(
//! range_std^2 + std_pred^2)` (at least [`MIN_GATE_M`]): the normalised coarse-range
//! innovation test. A track with a recent hit is tracking; without one it is coasting (no
//! usable measurement: the prediction goes on). It is lost, and the acquisition starts again
//! from the recent captures, after a time jump, with no hit for `lost_after_s`, or when over
//! the last `lost_after_s` fewer than `min_support` of the captures of every channel were
//! hits: in a cluttered room some candidate falls inside the gate of a wrong track now and
//! then (with 8 candidates over 7 m, about every other capture, on every channel alike), but
//! the tracked plate is detected in most captures of at least one channel (a floor-bounce
//! fade can hide it on one channel for seconds), so the best channel's hit rate, not a single
//! hit, tells the two apart.
//!
//! The tracked reflection's strength is remembered (an average of its SNR over hits), so that
//! a re-acquisition prefers a reflection as strong as the one that was lost: during an
//! occlusion the clutter that remains is weaker than the target, and the tracker waits for
//! the target instead of settling on clutter. After [`FORGET_STRENGTH_S`] lost, any
//! reflection with enough support is taken (the scene may have changed).
//!
//! A re-acquisition on a reflection more than [`PROVISIONAL_MARGIN_DB`] weaker than the lost
//! one is provisional for [`PROVISIONAL_S`]: it may be clutter that was left when the target
//! was hidden. So is one that starts over [`PROVISIONAL_JUMP_M`] from where the lost track's
//! last estimate predicts it (`d + v (t - t_lost)`): it may be another reflector that took
//! the stage while the target was out of sight. The lost one's strength here is a peak-hold of
//! the average that decays by [`STRENGTH_DECAY_DB_PER_S`] (the average itself follows the
//! target into a fade or behind an occluder before the loss is declared, and would forget how
//! strong it was). Every [`PROVISIONAL_CHECK_S`] the ranger fits the window again; a line
//! outside the track's gate takes over when it is as strong as the lost target (within
//! [`STRENGTH_MARGIN_DB`]) and either [`PROVISIONAL_MARGIN_DB`] stronger than the provisional
//! reflection, or nearer that prediction than the track is (and not [`PROVISIONAL_MARGIN_DB`]
//! weaker): the target is back.
//!
//! A track need not be lost to be on the wrong reflection: through an occlusion it can coast
//! on scattered junk hits onto clutter that then moves with the robot like the plate. A running
//! track whose recent strength (the average above) has fallen over [`DOUBT_MARGIN_DB`] below
//! its long-term strength (a slower average, [`LONG_STRENGTH_TAU_S`]) is doubtful, and looks
//! too: a line outside its gate [`PROVISIONAL_MARGIN_DB`] stronger than the track is now, and
//! within [`STRENGTH_MARGIN_DB`] of the long-term strength, takes over.
//!
//! Nor need a wrong track ever weaken: a start on clutter after the lost target is forgotten
//! (no reference to call it provisional), held by that clutter's steady hits, is neither. So
//! a running track also averages its rival, the strongest candidate outside its gate in each
//! capture (the track's own hit when there is none). A track whose rival is
//! [`CHALLENGE_MARGIN_DB`] stronger than it (ten times its power: more than a reflector of the
//! plate's own order, 1-2x its amplitude, gives) is challenged, and looks every
//! [`CHALLENGE_CHECK_S`]: a line outside its gate that much stronger takes over. The stage-A
//! premise is the same one: the target is the strongest reflection the radar sees. (The rival
//! only decides when to fit: a fit costs about as much as 60 captures.)

/// The state a capture leaves the track in (the `state` column).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum TrackState {
    /// No estimate: collecting captures for a fit (the first, or after a loss).
    Acquiring = 0,
    /// The filter follows a reflection that keeps being detected.
    Tracking = 1,
    /// No usable measurement for a short while: the estimate is a prediction.
    Coasting = 2,
    /// The capture at which the reflection was declared lost (or time jumped): no estimate;
    /// the next captures re-acquire (acquiring).
    Lost = 3,
}

/// Innovation gate in standard deviations.
pub const GATE_SIGMAS: f64 = 3.0;
/// Smallest gate, m (half a CIR bin of distance: a coarse range is no finer).
pub const MIN_GATE_M: f64 = 0.15;
/// Time constant of the strength average, s (50 captures at 125 captures/s; each hit weighs
/// the capture interval it was seen in, [`super::clock`]).
pub const STRENGTH_TAU_S: f64 = 0.4;
/// Time constant of the long-term strength average, s (1000 captures at 125 captures/s: a
/// drop of ~8 dB from the short average then shows for a second).
pub const LONG_STRENGTH_TAU_S: f64 = 8.0;
/// A running track looks this often for a much stronger line elsewhere, s.
pub const CHALLENGE_CHECK_S: f64 = 0.5;
/// A line this much stronger than a running track takes it over, dB.
pub const CHALLENGE_MARGIN_DB: f64 = 10.0;
/// A running track this much weaker than its long-term strength is doubtful, dB.
pub const DOUBT_MARGIN_DB: f64 = 6.0;
/// A re-acquired reflection may be this much weaker than the lost one, dB.
pub const STRENGTH_MARGIN_DB: f64 = 6.0;
/// Lost this long, the remembered strength is forgotten, s.
pub const FORGET_STRENGTH_S: f64 = 3.0;
/// A re-acquired reflection this much weaker than the lost one is provisional, dB.
pub const PROVISIONAL_MARGIN_DB: f64 = 3.0;
/// A re-acquisition this far from the lost track's prediction is provisional, m (about three
/// CIR bins of distance).
pub const PROVISIONAL_JUMP_M: f64 = 0.5;
/// How long a provisional track keeps looking for the lost target, s.
pub const PROVISIONAL_S: f64 = 3.0;
/// How often a provisional track looks, s.
pub const PROVISIONAL_CHECK_S: f64 = 0.25;
/// The peak-hold of the strength decays this fast, dB/s (spreading alone changes a target
/// at 2 m moving at 1 m/s by ~3.5 dB/s; the hold only needs to outlast a fade).
pub const STRENGTH_DECAY_DB_PER_S: f64 = 2.0;
/// The support test waits until the window spans this fraction of `lost_after_s`.
const FULL: f64 = 0.9;
/// Most captures the support window keeps (8 s at 125 captures/s, 2 s at 500; a window at
/// capacity counts as full).
const RECENT_CAPACITY: usize = 1024;
/// Channel slots told apart by the support test (more share the last count).
const MAX_SLOTS: usize = 8;

use std::collections::VecDeque;

use crate::math::{ema_step, ema_weight};

/// Health bookkeeping of one track.
#[derive(Debug, Clone)]
pub struct Health {
    state: TrackState,
    lost_after_s: f64,
    min_support: f64,
    /// `(time, channel slot, hit)` of the running track's captures over the last
    /// `lost_after_s`.
    recent: VecDeque<(f64, usize, bool)>,
    last_hit_s: f64,
    /// When the track was last lost (NaN: running, or never started).
    lost_since_s: f64,
    /// A track has run (the first start is behind).
    ever_started: bool,
    /// This capture is the first after a declared loss.
    first_acquiring: bool,
    /// Average SNR of the tracked reflection's hits, dB (NaN: none yet).
    strength_db: f64,
    /// Peak-hold of the average (dB) and when it was set (s).
    peak: (f64, f64),
    /// The peak-hold when the track was last lost, dB (NaN: never lost).
    lost_db: f64,
    /// The lost track's last estimate: distance (m), velocity (m/s), time (s); NaN: unknown
    /// (never lost, or lost to a time jump).
    lost_track: (f64, f64, f64),
    /// A provisional track (None: the track is not provisional).
    provisional: Option<Provisional>,
    /// Long-term average SNR of the running track's hits, dB (NaN: none).
    long_strength_db: f64,
    /// A doubtful track's next look, s.
    next_doubt_check_s: f64,
    /// A running track's next challenge, s.
    next_challenge_s: f64,
    /// Average SNR of the strongest echo outside the track's gate, dB (NaN: none yet).
    rival_db: f64,
}

/// What a provisional track remembers.
#[derive(Debug, Clone, Copy)]
struct Provisional {
    /// Strength of the reflection it started on, dB.
    start_db: f64,
    /// It looks until then, s; next at `next_check_s`.
    until_s: f64,
    next_check_s: f64,
}

impl Health {
    pub fn new(lost_after_s: f64, min_support: f64) -> Self {
        Self {
            state: TrackState::Acquiring,
            lost_after_s,
            min_support,
            recent: VecDeque::with_capacity(RECENT_CAPACITY),
            last_hit_s: f64::NAN,
            lost_since_s: f64::NAN,
            ever_started: false,
            first_acquiring: false,
            strength_db: f64::NAN,
            peak: (f64::NAN, f64::NAN),
            lost_db: f64::NAN,
            lost_track: (f64::NAN, f64::NAN, f64::NAN),
            provisional: None,
            long_strength_db: f64::NAN,
            next_doubt_check_s: f64::NEG_INFINITY,
            next_challenge_s: f64::NEG_INFINITY,
            rival_db: f64::NAN,
        }
    }

    pub fn state(&self) -> TrackState {
        self.state
    }

    /// Long-term average SNR of the running track's hits, dB (NaN: none).
    pub fn long_strength_db(&self) -> f64 {
        self.long_strength_db
    }

    /// Whether a track has run before (false until the first start).
    pub fn ever_started(&self) -> bool {
        self.ever_started
    }

    /// A new capture: after the capture that declared a loss, the re-acquisition's
    /// (acquiring while its window fills and until a fit is taken).
    pub fn next_capture(&mut self) {
        self.first_acquiring = self.state == TrackState::Lost;
        if self.first_acquiring {
            self.state = TrackState::Acquiring;
        }
    }

    /// Whether this capture is the first after a declared loss: it is reported acquiring
    /// and no fit is taken yet, so that the state always goes lost, acquiring, tracking.
    pub fn first_acquiring(&self) -> bool {
        self.first_acquiring
    }

    /// The innovation gate for a predicted spread `std_pred_m`.
    pub fn gate_m(range_std_m: f64, std_pred_m: f64) -> f64 {
        let s = (range_std_m * range_std_m + std_pred_m * std_pred_m).sqrt();
        (GATE_SIGMAS * s).max(MIN_GATE_M)
    }

    /// The filter (re)started at `t_s` on a reflection of strength `snr_db` at `d_m`. A
    /// re-acquisition over [`PROVISIONAL_MARGIN_DB`] weaker than the lost one, or over
    /// [`PROVISIONAL_JUMP_M`] from the lost track's prediction, is provisional.
    pub fn started(&mut self, t_s: f64, snr_db: f64, d_m: f64) {
        // (after a takeover too: the lost strength and track stay the reference)
        let weaker = self.lost_db.is_finite() && snr_db < self.lost_db - PROVISIONAL_MARGIN_DB;
        let far = (d_m - self.lost_prediction_m(t_s)).abs() > PROVISIONAL_JUMP_M;
        self.provisional = (weaker || far).then_some(Provisional {
            start_db: snr_db,
            until_s: t_s + PROVISIONAL_S,
            next_check_s: t_s + PROVISIONAL_CHECK_S,
        });
        if self.provisional.is_none() {
            self.forget_lost_track();
        }
        self.long_strength_db = snr_db;
        self.rival_db = f64::NAN;
        self.state = TrackState::Tracking;
        self.recent.clear();
        self.last_hit_s = t_s;
        self.lost_since_s = f64::NAN;
        self.peak = (snr_db, t_s);
        self.ever_started = true;
        if snr_db.is_finite() && !self.strength_db.is_finite() {
            self.strength_db = snr_db;
        }
    }

    /// The peak-hold at `t_s`: `peak - STRENGTH_DECAY_DB_PER_S (t_s - t_peak)` (NaN: none).
    fn held_strength_db(&self, t_s: f64) -> f64 {
        self.peak.0 - STRENGTH_DECAY_DB_PER_S * (t_s - self.peak.1)
    }

    /// Whether a provisional track looks for the lost target at `t_s` (every
    /// [`PROVISIONAL_CHECK_S`], for [`PROVISIONAL_S`]), a doubtful one for a stronger line
    /// (every [`PROVISIONAL_CHECK_S`] while doubtful), or a challenged one for a much
    /// stronger one (every [`CHALLENGE_CHECK_S`] while its rival is that strong).
    pub fn looks(&mut self, t_s: f64) -> bool {
        let Some(p) = self.provisional.as_mut() else {
            if self.doubtful() && t_s >= self.next_doubt_check_s {
                self.next_doubt_check_s = t_s + PROVISIONAL_CHECK_S;
                return true;
            }
            if self.challenged() && t_s >= self.next_challenge_s {
                self.next_challenge_s = t_s + CHALLENGE_CHECK_S;
                return true;
            }
            return false;
        };
        if t_s > p.until_s {
            self.provisional = None;
            self.forget_lost_track();
            return false;
        }
        if t_s < p.next_check_s {
            return false;
        }
        p.next_check_s = t_s + PROVISIONAL_CHECK_S;
        true
    }

    /// A running track over [`DOUBT_MARGIN_DB`] weaker than its long-term strength.
    fn doubtful(&self) -> bool {
        matches!(self.state, TrackState::Tracking | TrackState::Coasting)
            && self.strength_db < self.long_strength_db - DOUBT_MARGIN_DB
    }

    /// A running track whose rival (the strongest echo outside its gate, on average) is
    /// [`CHALLENGE_MARGIN_DB`] stronger than the track.
    fn challenged(&self) -> bool {
        matches!(self.state, TrackState::Tracking | TrackState::Coasting)
            && self.rival_db >= self.strength_db + CHALLENGE_MARGIN_DB
    }

    /// One capture's rival of a running track: the SNR of the strongest candidate outside the
    /// track's gate (NaN: none), and of the track's own hit (NaN: no hit); `interval_s` is the
    /// mean interval between captures ([`super::clock`]).
    pub fn observe_rival(&mut self, rival_snr_db: f64, hit_snr_db: f64, interval_s: f64) {
        // rival <- (1 - alpha) rival + alpha x, x the rival's SNR, or the hit's when there is
        // none (nothing stronger elsewhere); neither: unchanged; alpha = 1 - exp(-dt / tau)
        let x = if rival_snr_db.is_finite() {
            rival_snr_db
        } else {
            hit_snr_db
        };
        if x.is_finite() {
            self.rival_db = ema_step(self.rival_db, x, ema_weight(interval_s, STRENGTH_TAU_S));
        }
    }

    /// The lost track is confirmed gone (or back): nothing to compare a start with.
    fn forget_lost_track(&mut self) {
        self.lost_db = f64::NAN;
        self.lost_track = (f64::NAN, f64::NAN, f64::NAN);
    }

    /// Where the lost track's last estimate puts the target at `t_s`: `d + v (t_s - t_lost)`
    /// (NaN: unknown).
    fn lost_prediction_m(&self, t_s: f64) -> f64 {
        let (d, v, t) = self.lost_track;
        d + v * (t_s - t)
    }

    /// Whether a line (strength `snr_db`, at `d_m`) takes a provisional track (now at
    /// `track_m`) over at `t_s`: as strong as the lost target, and either stronger than the
    /// provisional reflection or nearer the lost track's prediction (see the module's text).
    pub fn takes_over(&self, t_s: f64, snr_db: f64, d_m: f64, track_m: f64) -> bool {
        let Some(p) = self.provisional else {
            // a doubtful track: stronger than it is now, as strong as it was; any track: a
            // line an order of magnitude stronger
            let doubt = self.doubtful()
                && snr_db >= self.strength_db + PROVISIONAL_MARGIN_DB
                && snr_db >= self.long_strength_db - STRENGTH_MARGIN_DB;
            return doubt || snr_db >= self.strength_db + CHALLENGE_MARGIN_DB;
        };
        // (no lost strength: any)
        let strong_enough = self.lost_db.is_nan() || snr_db >= self.lost_db - STRENGTH_MARGIN_DB;
        let stronger = snr_db >= p.start_db + PROVISIONAL_MARGIN_DB;
        let pred = self.lost_prediction_m(t_s);
        let nearer = (d_m - pred).abs() + MIN_GATE_M < (track_m - pred).abs()
            && snr_db >= p.start_db - PROVISIONAL_MARGIN_DB;
        strong_enough && (stronger || nearer)
    }

    /// The lost track's last estimate (distance, velocity at `t_s`): what a provisional
    /// re-acquisition is compared with.
    pub fn remember_lost_track(&mut self, d_m: f64, v_mps: f64, t_s: f64) {
        self.lost_track = (d_m, v_mps, t_s);
    }

    /// One capture of a running track: `hit_snr_db` is the SNR of the associated candidate
    /// (NaN: no hit), `interval_s` the mean interval between captures ([`super::clock`]).
    /// Returns the new state; `Lost` when no hit came for `lost_after_s`.
    pub fn observe(
        &mut self,
        t_s: f64,
        slot: usize,
        (hit_snr_db, interval_s): (f64, f64),
        recovery: bool,
    ) -> TrackState {
        let hit = hit_snr_db.is_finite();
        while self
            .recent
            .front()
            .is_some_and(|r| r.0 < t_s - self.lost_after_s)
            || self.recent.len() >= RECENT_CAPACITY
        {
            self.recent.pop_front();
        }
        self.recent.push_back((t_s, slot, hit));
        if recovery && self.support_too_low(t_s) {
            self.lose(t_s);
            return self.state;
        }
        if hit {
            self.last_hit_s = t_s;
            // strength <- (1 - alpha) strength + alpha snr, alpha = 1 - exp(-dt / tau); the
            // long-term one likewise
            let alpha = ema_weight(interval_s, STRENGTH_TAU_S);
            self.strength_db = ema_step(self.strength_db, hit_snr_db, alpha);
            let alpha_long = ema_weight(interval_s, LONG_STRENGTH_TAU_S);
            self.long_strength_db = ema_step(self.long_strength_db, hit_snr_db, alpha_long);
            // (a NaN hold is replaced)
            let held = self.held_strength_db(t_s);
            if held.is_nan() || held < self.strength_db {
                self.peak = (self.strength_db, t_s);
            }
            self.state = TrackState::Tracking;
        } else if recovery && t_s - self.last_hit_s > self.lost_after_s {
            self.lose(t_s);
        } else {
            self.state = TrackState::Coasting;
        }
        self.state
    }

    /// (captures, hits) per channel slot over the recent window.
    fn slot_counts(&self) -> [(usize, usize); MAX_SLOTS] {
        let mut counts = [(0usize, 0usize); MAX_SLOTS];
        for &(_, slot, hit) in &self.recent {
            let c = &mut counts[slot.min(MAX_SLOTS - 1)];
            c.0 += 1;
            c.1 += usize::from(hit);
        }
        counts
    }

    /// The best channel's fraction of hits over the recent window (NaN: no capture).
    pub fn best_support(&self) -> f64 {
        self.slot_counts()
            .iter()
            .filter(|c| c.0 > 0)
            .map(|&(n, h)| h as f64 / n as f64)
            .fold(f64::NAN, f64::max)
    }

    /// Over a full window (the track is at least `lost_after_s` old), fewer than
    /// `min_support` of the captures of every channel were hits.
    fn support_too_low(&self, t_s: f64) -> bool {
        // (at capacity the window is the last RECENT_CAPACITY captures: a fast radar with a
        // long `lost_after_s` would otherwise never fill it, and never test its support)
        let full = self.recent.len() >= RECENT_CAPACITY
            || self
                .recent
                .front()
                .is_some_and(|r| t_s - r.0 >= FULL * self.lost_after_s);
        if !full {
            return false;
        }
        !self
            .slot_counts()
            .iter()
            .any(|&(n, h)| n > 0 && h as f64 >= self.min_support * n as f64)
    }

    /// Declares a running track lost at `t_s` (no track running: nothing to lose, the state
    /// stays acquiring).
    pub fn lose(&mut self, t_s: f64) {
        self.provisional = None;
        if matches!(self.state, TrackState::Tracking | TrackState::Coasting) {
            self.lost_since_s = t_s;
            self.lost_db = self.held_strength_db(t_s);
            self.lost_track = (f64::NAN, f64::NAN, f64::NAN);
            self.state = TrackState::Lost;
        }
    }

    /// Whether a re-acquisition on a reflection of strength `snr_db` is taken at `t_s`.
    pub fn accepts(&self, t_s: f64, snr_db: f64) -> bool {
        // (lost_since_s NaN: not re-acquiring, nothing remembered)
        let remembered =
            self.strength_db.is_finite() && t_s - self.lost_since_s < FORGET_STRENGTH_S;
        !remembered || snr_db >= self.strength_db - STRENGTH_MARGIN_DB
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The capture interval of the tests' streams, s (125 captures/s).
    const DT: f64 = 0.008;

    #[test]
    fn hits_track_misses_coast_then_lose() {
        let mut h = Health::new(0.5, 0.3);
        assert_eq!(h.state(), TrackState::Acquiring);
        h.started(0.0, 20.0, f64::NAN);
        assert_eq!(h.observe(0.1, 0, (21.0, DT), true), TrackState::Tracking);
        assert_eq!(
            h.observe(0.4, 0, (f64::NAN, DT), true),
            TrackState::Coasting
        );
        assert_eq!(h.observe(0.45, 0, (21.0, DT), true), TrackState::Tracking);
        assert_eq!(
            h.observe(0.5, 0, (f64::NAN, DT), true),
            TrackState::Coasting
        );
        // 1 hit in the last 4 captures of a full window: under 30 %
        assert_eq!(h.observe(0.9, 0, (f64::NAN, DT), true), TrackState::Lost);
        // without recovery (the paper) it coasts for ever
        let mut p = Health::new(0.5, 0.3);
        p.started(0.0, 20.0, f64::NAN);
        assert_eq!(
            p.observe(10.0, 0, (f64::NAN, DT), false),
            TrackState::Coasting
        );
    }

    #[test]
    fn occasional_hits_of_clutter_do_not_keep_a_wrong_track_alive() {
        let mut h = Health::new(0.5, 0.3);
        h.started(0.0, 20.0, f64::NAN);
        let mut state = TrackState::Tracking;
        // one hit in four captures (junk falling into the gate) for a second
        for i in 0..125 {
            let snr = if i % 4 == 0 { 12.0 } else { f64::NAN };
            state = h.observe(0.008 * i as f64, 0, (snr, DT), true);
            if state == TrackState::Lost {
                assert!(
                    0.008 * i as f64 >= 0.45,
                    "lost only once the window is full"
                );
                break;
            }
        }
        assert_eq!(state, TrackState::Lost);
        // a detected target (3 hits in 4) stays tracked
        let mut h = Health::new(0.5, 0.3);
        h.started(0.0, 20.0, f64::NAN);
        for i in 0..250 {
            let snr = if i % 4 != 0 { 20.0 } else { f64::NAN };
            assert_ne!(
                h.observe(0.008 * i as f64, 0, (snr, DT), true),
                TrackState::Lost
            );
        }
    }

    #[test]
    fn one_channel_in_a_fade_keeps_the_track() {
        // channel 0 detects the target in every capture, channel 1 never (a fade)
        let mut h = Health::new(0.5, 0.45);
        h.started(0.0, 20.0, f64::NAN);
        for i in 0..250 {
            let (slot, snr) = if i % 2 == 0 { (0, 20.0) } else { (1, f64::NAN) };
            assert_ne!(
                h.observe(0.008 * i as f64, slot, (snr, DT), true),
                TrackState::Lost
            );
        }
        // junk on both channels at 40 %: lost
        let mut h = Health::new(0.5, 0.45);
        h.started(0.0, 20.0, f64::NAN);
        let lost = (0..250).any(|i| {
            let snr = if i % 5 < 2 { 12.0 } else { f64::NAN };
            h.observe(0.008 * i as f64, i % 2, (snr, DT), true) == TrackState::Lost
        });
        assert!(lost);
    }

    #[test]
    fn lost_for_the_declaring_capture_then_acquiring() {
        let mut h = Health::new(0.5, 0.3);
        h.lose(0.0); // nothing running: nothing lost
        assert_eq!(h.state(), TrackState::Acquiring);
        assert!(!h.ever_started());
        h.started(0.1, 20.0, f64::NAN);
        h.lose(0.2);
        assert_eq!(h.state(), TrackState::Lost);
        h.next_capture();
        assert_eq!(h.state(), TrackState::Acquiring);
        assert!(h.first_acquiring());
        h.next_capture();
        assert!(!h.first_acquiring());
        h.lose(0.3); // a time jump while re-acquiring: still acquiring, the loss time kept
        assert_eq!(h.state(), TrackState::Acquiring);
        assert!(!h.accepts(0.4, 10.0) && h.accepts(0.2 + FORGET_STRENGTH_S + 0.1, 10.0));
        h.started(0.5, 20.0, f64::NAN);
        assert!(h.ever_started() && h.accepts(0.6, 0.0));
    }

    #[test]
    fn a_lost_track_waits_for_a_reflection_as_strong_as_before_then_forgets() {
        let mut h = Health::new(0.5, 0.3);
        h.started(0.0, 20.0, f64::NAN);
        h.observe(0.1, 0, (20.0, DT), true);
        h.lose(1.0);
        assert!(!h.accepts(1.2, 10.0)); // 10 dB weaker: clutter
        assert!(h.accepts(1.2, 16.0));
        assert!(h.accepts(1.0 + FORGET_STRENGTH_S + 0.1, 10.0));
        assert!((Health::gate_m(0.07, 0.0) - 0.21).abs() < 1e-12);
        assert_eq!(Health::gate_m(0.01, 0.0), MIN_GATE_M);
    }

    #[test]
    fn a_weaker_re_acquisition_is_provisional_and_a_target_as_strong_as_before_takes_it_over() {
        let mut h = Health::new(0.5, 0.3);
        h.started(0.0, 20.0, f64::NAN);
        h.next_challenge_s = f64::INFINITY; // (the provisional looks alone)
        assert!(!h.looks(0.3)); // the first start is not provisional
        h.observe(0.1, 0, (20.0, DT), true);
        // the target fades (weak hits) before the loss: the peak-hold remembers 20 dB
        for k in 0..20 {
            h.observe(0.2 + 0.02 * k as f64, 0, (8.0, DT), true);
        }
        h.lose(1.0); // held: 20 - 2 dB/s x 0.9 s = 18.2 dB
        assert!((h.lost_db - 18.2).abs() < 1e-9, "{}", h.lost_db);
        h.started(1.2, 14.0, f64::NAN); // clutter, over 3 dB weaker
        assert!(!h.looks(1.3) && h.looks(1.2 + PROVISIONAL_CHECK_S));
        assert!(!h.looks(1.2 + PROVISIONAL_CHECK_S + 0.1));
        assert!(!h.takes_over(0.0, 16.5, f64::NAN, f64::NAN)); // not clearly stronger than the clutter
        assert!(h.takes_over(0.0, 17.5, f64::NAN, f64::NAN));
        // the takeover's start is as strong as the lost target: not provisional
        h.started(1.5, 17.5, f64::NAN);
        assert!(!h.looks(2.0) && !h.takes_over(0.0, 25.0, f64::NAN, f64::NAN));
        // a provisional track stops looking after PROVISIONAL_S
        h.lose(1.6); // held: 17.5 - 0.2
        h.started(1.7, 12.0, f64::NAN);
        assert!(h.looks(1.7 + PROVISIONAL_S - 0.01));
        assert!(
            !h.looks(1.7 + PROVISIONAL_S + 0.01) && !h.takes_over(0.0, 20.0, f64::NAN, f64::NAN)
        );
        // as strong, but a metre from where the lost track (2 m, static) would be: provisional;
        // a line back near 2 m takes over even a little weaker, one near the track does not
        h.lose(5.0);
        h.remember_lost_track(2.0, 0.0, 5.0);
        h.started(5.1, 17.0, 2.95);
        assert!(h.looks(5.1 + PROVISIONAL_CHECK_S));
        assert!(h.takes_over(5.4, 15.5, 2.02, 2.95));
        assert!(!h.takes_over(5.4, 17.0, 2.85, 2.95));
        assert!(!h.takes_over(5.4, 13.5, 2.02, 2.95)); // over 3 dB weaker than the track
    }

    #[test]
    fn a_track_that_weakens_far_below_its_long_term_strength_looks_for_a_stronger_line() {
        let mut h = Health::new(0.5, 0.3);
        h.started(0.0, 18.0, 2.0);
        for k in 1..400 {
            h.observe(0.008 * k as f64, k % 2, (18.0, DT), true);
        }
        // not doubtful: a line 7 dB stronger does not take over
        assert!(!h.doubtful() && !h.takes_over(3.3, 25.0, 4.0, 2.0));
        // junk hits at 8 dB (clutter after an occlusion): the short average falls first
        let mut t = 3.2;
        while !h.doubtful() {
            t += 0.008;
            h.observe(t, 0, (8.0, DT), true);
            assert!(t < 4.5, "never doubtful");
        }
        h.next_challenge_s = f64::INFINITY; // (the doubtful looks alone)
        assert!(h.looks(t) && !h.looks(t + 0.01) && h.looks(t + PROVISIONAL_CHECK_S));
        assert!(h.takes_over(t, 17.0, 4.0, 2.0)); // as strong as the track was
        assert!(!h.takes_over(t, 10.0, 4.0, 2.0)); // clutter no stronger than what it holds
                                                   // a track at its usual strength is not doubtful
        let mut g = Health::new(0.5, 0.3);
        g.started(0.0, 18.0, 2.0);
        for k in 1..400 {
            g.observe(0.008 * k as f64, 0, (18.0, DT), true);
        }
        assert!(!g.doubtful());
    }

    #[test]
    fn any_running_track_yields_to_a_line_an_order_of_magnitude_stronger() {
        let mut h = Health::new(0.5, 0.3);
        h.started(0.0, 7.0, 4.0); // a weak start (clutter), nothing lost to compare with
        for k in 1..200 {
            h.observe_rival(9.0, 7.0, DT); // a rival, but no stronger than the track's order
            h.observe(0.008 * k as f64, k % 2, (7.0, DT), true);
        }
        assert!(!h.looks(1.6));
        // a rival 20 dB stronger: challenged, it looks every CHALLENGE_CHECK_S, though neither
        // provisional nor doubtful
        let mut t = 1.6;
        while !h.challenged() {
            t += 0.008;
            h.observe_rival(27.0, 7.0, DT);
            h.observe(t, 0, (7.0, DT), true);
            assert!(t < 2.5, "never challenged");
        }
        assert!(!h.doubtful() && h.looks(t) && !h.looks(t + 0.01));
        assert!(h.looks(t + CHALLENGE_CHECK_S));
        assert!(h.takes_over(t, 7.0 + CHALLENGE_MARGIN_DB, 1.1, 4.0));
        assert!(!h.takes_over(t, 7.0 + CHALLENGE_MARGIN_DB - 1.0, 1.1, 4.0));
        // lost: no challenge (the acquisition starts it again)
        h.lose(2.0);
        assert!(!h.looks(2.0 + CHALLENGE_CHECK_S));
    }

    #[test]
    fn the_strength_average_forgets_in_seconds_at_any_capture_rate() {
        // hits at 20 dB, then at 10 dB for 0.4 s (one time constant): the average has come
        // down to 10 + 10 / e at 60 and at 250 captures/s alike (with per-capture weights it
        // was 10 + 10 exp(-24 / 50) at 60/s, 10 + 10 exp(-100 / 50) at 250)
        let after = |rate_hz: f64| {
            let dt = 1.0 / rate_hz;
            let mut h = Health::new(0.5, 0.3);
            h.started(0.0, 20.0, f64::NAN);
            let n = (0.4 * rate_hz).round() as usize;
            for k in 1..=n {
                h.observe(k as f64 * dt, 0, (10.0, dt), true);
            }
            h.strength_db
        };
        let expected = 10.0 + 10.0 * (-1.0f64).exp();
        for rate_hz in [60.0, 125.0, 250.0] {
            let s = after(rate_hz);
            assert!((s - expected).abs() < 0.05, "{rate_hz}: {s} vs {expected}");
        }
    }

    #[test]
    fn a_support_window_at_capacity_is_tested() {
        // 2000 captures/s with lost_after_s = 1 s: the window holds 1024 captures (0.51 s),
        // and junk at one hit in four still loses the track
        let mut h = Health::new(1.0, 0.3);
        h.started(0.0, 20.0, f64::NAN);
        let lost = (1..3000).any(|i| {
            let snr = if i % 4 == 0 { 12.0 } else { f64::NAN };
            h.observe(0.0005 * i as f64, 0, (snr, 0.0005), true) == TrackState::Lost
        });
        assert!(lost);
    }
}
