//! Tests of the whole per-capture step on synthetic captures.

use super::*;
use std::f64::consts::PI;

use crate::testing::{
    rover_ranger, synthetic_cir, FREQS_HZ as FREQS, RX_M as RX, TS_S as TS, TX_M as TX,
};

fn ranger(stages: Stages) -> Ranger {
    rover_ranger(stages, RangerParams::paper_defaults(2), 42)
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
    // a NaN sample in row 15: refused before row 0 runs
    let mut nan_row = cirs.clone();
    nan_row[15 * m + 3] = Complex64::new(f64::NAN, 0.0);
    let err = r.process_batch(&nan_row, m, &fp, &chans, &ts).unwrap_err();
    assert!(err.to_string().contains("row 15"), "{err}");
    // nothing was processed by the failed calls: the filter is still uninitialised
    assert!(!r.filter().unwrap().is_initialized());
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
        // nothing before the acquisition window (0.5 s) is nearly full, an estimate after
        if t < 0.44 {
            assert!(
                o.distance_m.is_nan() && o.state == TrackState::Acquiring as u8,
                "t {t}"
            );
        } else if t >= 0.5 {
            assert!(o.distance_m.is_finite(), "t {t}");
            assert_eq!(o.state, TrackState::Tracking as u8, "t {t}");
        }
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

#[test]
fn the_reported_spread_adds_the_range_bias_and_leaves_the_cloud_alone() {
    let with_bias = |b: f64| RangerParams {
        range_bias_std_m: b,
        ..RangerParams::defaults(2)
    };
    let mut plain = rover_ranger(Stages::ABCD, with_bias(0.0), 3);
    let mut biased = rover_ranger(Stages::ABCD, with_bias(0.02), 3);
    let mut compared = 0;
    for step in 0..120 {
        let (cir, ch, t) = capture_at(2.0 + 0.5 * step as f64 * 0.008, step);
        let a = plain.process(&cir, 10.0, ch, t).unwrap();
        let b = biased.process(&cir, 10.0, ch, t).unwrap();
        // the same cloud (gates and health read its own spread): the same track
        assert_eq!(
            a.distance_m.to_bits(),
            b.distance_m.to_bits(),
            "step {step}"
        );
        if a.std_m.is_finite() {
            // std = sqrt(std_cloud^2 + bias^2)
            assert!((b.std_m - a.std_m.hypot(0.02)).abs() < 1e-15, "step {step}");
            compared += 1;
        } else {
            assert!(b.std_m.is_nan(), "step {step}: no estimate, no spread");
        }
    }
    assert!(compared > 40, "{compared} estimates");
    for bad in [-0.01, f64::NAN, f64::INFINITY] {
        let params = with_bias(bad);
        assert!(Ranger::new(&[5, 9], &FREQS, TX, RX, TS, Stages::ABCD, params, 0).is_err());
    }
}

/// A capture of the synthetic target at `d` on the slot of step `step` (two channels
/// interleaved every 8 ms), or the LOS alone when `d` is NaN (the target hidden).
fn capture_at(d: f64, step: usize) -> (Vec<Complex64>, u8, f64) {
    let slot = step % 2;
    let t = step as f64 * 0.008;
    let cir = if d.is_nan() {
        synthetic_cir(40.0, slot, step as f64 * 0.77, 10.0, 50) // beyond the window
    } else {
        synthetic_cir(d, slot, step as f64 * 0.77, 10.0, 50)
    };
    (cir, [5u8, 9][slot], t)
}

/// Capture `step` with the LOS and the echoes `(distance m, gain)` (gain 1: the fixture's
/// target amplitude), each echo the fixture's CIR less its LOS-only CIR.
fn capture_with(echoes: &[(f64, f64)], step: usize) -> (Vec<Complex64>, u8, f64) {
    let (mut cir, ch, t) = capture_at(f64::NAN, step);
    for &(d, gain) in echoes {
        let (with, _, _) = capture_at(d, step);
        let (without, _, _) = capture_at(f64::NAN, step);
        for (c, (a, b)) in cir.iter_mut().zip(with.iter().zip(&without)) {
            *c += gain * (a - b);
        }
    }
    (cir, ch, t)
}

fn defaults() -> Ranger {
    rover_ranger(Stages::ABCD, RangerParams::defaults(2), 7)
}

#[test]
fn acquisition_started_at_speed_finds_the_velocity_not_an_alias() {
    // tracking starts while the target recedes at 2 m/s: the old start (v ~ 0, sharp phase)
    // locked onto a velocity alias (lambda / (2 dt) ~ 1.2-1.4 m/s away)
    for (d0, v_true) in [(3.6, -2.0), (2.0, 1.5)] {
        let mut r = defaults();
        let mut last = None;
        for step in 0..150 {
            let t = step as f64 * 0.008;
            let d = d0 + v_true * t;
            let (cir, ch, t) = capture_at(d, step);
            last = Some((d, r.process(&cir, 10.0, ch, t).unwrap()));
        }
        let (d, o) = last.unwrap();
        assert!(
            (o.velocity_mps - v_true).abs() < 0.15,
            "v {} vs {v_true}",
            o.velocity_mps
        );
        assert!((o.distance_m - d).abs() < 0.05, "d {} vs {d}", o.distance_m);
        assert_eq!(o.state, TrackState::Tracking as u8);
    }
}

#[test]
fn a_lost_track_is_declared_and_recovered() {
    // at 2.0 m, hidden for 1 s, back at 3.0 m: lost while hidden, tracking the new place after
    let mut r = defaults();
    let mut states = Vec::new();
    let mut last = None;
    for step in 0..500 {
        let t = step as f64 * 0.008;
        let d = if t < 1.5 {
            2.0
        } else if t < 2.5 {
            f64::NAN
        } else {
            3.0
        };
        let (cir, ch, t) = capture_at(d, step);
        let o = r.process(&cir, 10.0, ch, t).unwrap();
        states.push((t, o.state));
        last = Some(o);
    }
    let lost_at = states
        .iter()
        .find(|s| s.1 == TrackState::Lost as u8)
        .map(|s| s.0);
    assert!(
        lost_at.is_some_and(|t| t > 1.5 && t < 2.2),
        "lost at {lost_at:?}"
    );
    let back = states
        .iter()
        .find(|s| s.0 > 2.5 && s.1 == TrackState::Tracking as u8)
        .map(|s| s.0);
    assert!(back.is_some_and(|t| t < 3.1), "tracking again at {back:?}");
    let o = last.unwrap();
    assert!((o.distance_m - 3.0).abs() < 0.05, "{}", o.distance_m);
    // the sequence: lost at the capture that declares it, acquiring while re-acquiring, then
    // tracking (issue 11: lost, then acquiring, then tracking)
    let from = states
        .iter()
        .position(|s| s.1 == TrackState::Lost as u8)
        .unwrap();
    let mut seq: Vec<u8> = states[from..].iter().map(|s| s.1).collect();
    seq.dedup();
    let (lost, acq, trk) = (
        TrackState::Lost as u8,
        TrackState::Acquiring as u8,
        TrackState::Tracking as u8,
    );
    assert_eq!(seq[..3], [lost, acq, trk], "{seq:?}");
    assert_eq!(states[from + 1].1, acq, "lost for one capture only");
}

#[test]
fn a_time_jump_re_acquires_instead_of_extrapolating() {
    let mut r = defaults();
    for step in 0..125 {
        let (cir, ch, t) = capture_at(2.0 + 0.5 * step as f64 * 0.008, step);
        r.process(&cir, 10.0, ch, t).unwrap();
    }
    // 10 s later the target is at 4 m (a dead reckoning at 0.5 m/s would say 7.5 m)
    let mut o = None;
    for step in 0..125 {
        let (cir, ch, t) = capture_at(4.0, step);
        o = Some(r.process(&cir, 10.0, ch, 11.0 + t).unwrap());
        let now = o.unwrap();
        if step == 0 {
            assert_eq!(now.state, TrackState::Lost as u8);
            assert!(now.distance_m.is_nan());
        } else if step < 50 {
            // the emptied window fills: acquiring, no estimate
            assert_eq!(now.state, TrackState::Acquiring as u8, "step {step}");
            assert!(now.distance_m.is_nan());
        }
    }
    let o = o.unwrap();
    assert!((o.distance_m - 4.0).abs() < 0.05, "{}", o.distance_m);
    // time going backwards: lost again (not an error) with recovery on
    let (cir, ch, _) = capture_at(4.0, 0);
    assert_eq!(
        r.process(&cir, 10.0, ch, 0.5).unwrap().state,
        TrackState::Lost as u8
    );
}

#[test]
fn a_near_target_masked_by_the_los_is_found_by_the_side_test() {
    // 0.6 m: the echo 2.6 bins after the LOS, inside its CA reference window
    let near = |side_ratio: f64| {
        let params = RangerParams {
            cfar_side_ratio: side_ratio,
            ..RangerParams::paper_defaults(2)
        };
        let mut r = rover_ranger(Stages::A, params, 1);
        // a LOS 8 times the target's amplitude (four times the fixture's)
        let target = synthetic_cir(0.6, 0, 0.3, 10.0, 50);
        let los = synthetic_cir(40.0, 0, 0.3, 10.0, 50);
        let cir: Vec<Complex64> = target.iter().zip(&los).map(|(a, b)| a + 3.0 * b).collect();
        r.process(&cir, 10.0, 5, 0.0).unwrap().coarse_distance_m
    };
    assert!((near(4.0) - 0.6).abs() < 0.05, "side test: {}", near(4.0));
    // CA: nothing there (NaN), or something else
    let ca = near(0.0);
    assert!(ca.is_nan() || (ca - 0.6).abs() >= 0.05, "CA: {ca}");
}

#[test]
fn an_echo_outside_the_validation_gate_does_not_pull_a_coasting_track() {
    // a static target at 2.0 m, tracked; a weaker static echo appears at 2.45 m (3 bins of
    // path later); the target's echo then fades and the track coasts (looked at 0.2 s in,
    // before the health gives it up)
    let mut r = defaults();
    let mut last = None;
    for step in 0..216 {
        let target = if step >= 190 { 0.0 } else { 1.0 };
        let other = if step >= 120 { 0.6 } else { 0.0 };
        let (cir, ch, t) = capture_with(&[(2.0, target), (2.45, other)], step);
        last = Some(r.process(&cir, 10.0, ch, t).unwrap());
    }
    let o = last.unwrap();
    assert!((o.distance_m - 2.0).abs() < 0.03, "{}", o.distance_m);
}

#[test]
fn a_re_acquisition_on_clutter_while_the_target_is_hidden_gives_way_when_it_returns() {
    // a static target at 2.0 m beside a static clutter echo at 3.0 m of about the same
    // strength; the target is hidden from 1.0 s to 2.5 s: the track is lost and re-acquired on
    // the clutter (the only reflection left), provisionally; the target comes back
    let mut r = defaults();
    let mut track = Vec::new();
    for step in 0..625 {
        let t_s = step as f64 * 0.008;
        let target = if (1.0..2.5).contains(&t_s) { 0.0 } else { 1.0 };
        let (cir, ch, t) = capture_with(&[(2.0, target), (3.0, 0.9)], step);
        let o = r.process(&cir, 10.0, ch, t).unwrap();
        track.push((t, o.distance_m));
    }
    let at = |t0: f64| track.iter().find(|p| p.0 >= t0).unwrap().1;
    assert!((at(0.9) - 2.0).abs() < 0.05, "before: {}", at(0.9));
    assert!((at(2.4) - 3.0).abs() < 0.05, "hidden: {}", at(2.4));
    // back on the target within a second of its return, and it stays
    let back = track
        .iter()
        .find(|p| p.0 > 2.5 && (p.1 - 2.0).abs() < 0.05)
        .map(|p| p.0);
    assert!(back.is_some_and(|t| t < 3.5), "back at {back:?}");
    assert!((at(4.9) - 2.0).abs() < 0.05, "end: {}", at(4.9));
}

/// Tracks the scene of `echoes(t_s)` for 5 s; the distances at 0.9 s and at the end.
fn start_and_end(echoes: impl Fn(f64) -> Vec<(f64, f64)>) -> (f64, f64) {
    let mut r = defaults();
    let mut at_0_9 = f64::NAN;
    let mut last = f64::NAN;
    for step in 0..625 {
        let t_s = step as f64 * 0.008;
        let (cir, ch, t) = capture_with(&echoes(t_s), step);
        last = r.process(&cir, 10.0, ch, t).unwrap().distance_m;
        if at_0_9.is_nan() && t_s >= 0.9 {
            at_0_9 = last;
        }
    }
    (at_0_9, last)
}

#[test]
fn a_track_started_on_weak_clutter_yields_to_a_far_stronger_target() {
    // a weak static echo alone at first (the track starts on it, nothing lost to compare
    // with), then from 1 s a target 20 dB stronger: the track moves to it; one only 6 dB
    // stronger (a reflector of the target's own order) does not take a steady track
    let weak_then_strong = |t_s: f64| {
        let target = if t_s >= 1.0 { 1.0 } else { 0.0 };
        vec![(3.0, 0.1), (2.0, target)]
    };
    let (start, end) = start_and_end(weak_then_strong);
    assert!((start - 3.0).abs() < 0.05, "start: {start}");
    assert!((end - 2.0).abs() < 0.05, "end: {end}");
    let steady_then_other = |t_s: f64| {
        let other = if t_s >= 1.0 { 1.0 } else { 0.0 };
        vec![(3.0, 0.5), (2.0, other)]
    };
    let (start, end) = start_and_end(steady_then_other);
    assert!(
        (start - 3.0).abs() < 0.05 && (end - 3.0).abs() < 0.05,
        "{start} {end}"
    );
}

#[test]
fn a_second_echo_at_a_steady_offset_leaves_the_range_term() {
    // a target approaching at 0.5 m/s; from 0.8 s a stronger echo moves with it 0.34 m
    // behind (a reflector static in the same world): once seen beside the track's own echo for
    // a while it is a companion, and its candidates are left to the outlier term (the phase
    // sees only changes of d: a steady candidate in the gate would walk the cloud onto it)
    let mut r = defaults();
    let d_at = |step: usize| 3.5 - 0.5 * step as f64 * 0.008;
    let kept = |r: &mut Ranger, step: usize| -> (bool, bool) {
        let d = d_at(step);
        let other = if step >= 100 { 1.3 } else { 0.0 };
        let (cir, ch, t) = capture_with(&[(d, 1.0), (d + 0.34, other)], step);
        r.process(&cir, 10.0, ch, t).unwrap();
        let track = r.track_gate(t + 0.008);
        let (z, _, n) = r.gated_ranges(track, 0.05);
        let near = |x: f64| z[..n].iter().any(|&zk| (zk - x).abs() < 0.1);
        (near(d), near(d + 0.34))
    };
    for step in 0..101 {
        kept(&mut r, step);
    }
    // newly seen: still in the range term; then a companion, while the target stays in
    assert_eq!(kept(&mut r, 101), (true, true));
    for step in 102..200 {
        kept(&mut r, step);
    }
    assert_eq!(kept(&mut r, 200), (true, false));
    assert_eq!(r.health.state(), TrackState::Tracking);
}

#[test]
fn a_track_near_its_target_at_an_aliased_velocity_is_restarted_from_the_coarse_ranges() {
    // a target receding at 0.5 m/s, tracked; at 1.52 s the cloud is put 0.4 m beyond it,
    // coming back at -0.8 m/s, about where an occlusion's coast and the range term's pull leave
    // it (1.3 m/s off: both channels' phases nearly agree again there). The coasting track,
    // troubled and its own line explaining little of the window, sees its target near it, fits
    // the window and restarts at the target's velocity: off by over 0.2 m for 7 captures
    // (without the check the range term and the phase take 33)
    let mut r = defaults();
    let d_at = |step: usize| 2.0 + 0.5 * step as f64 * 0.008;
    let mut off = 0;
    let mut last = None;
    for step in 0..400 {
        if step == 190 {
            let pf = r.filter.as_mut().unwrap();
            pf.initialize_with_spread(d_at(step) + 0.4, -0.8, 0.01, 0.05)
                .unwrap();
        }
        let (cir, ch, t) = capture_at(d_at(step), step);
        let o = r.process(&cir, 10.0, ch, t).unwrap();
        off += usize::from(step > 190 && (o.distance_m - d_at(step)).abs() > 0.2);
        last = Some(o);
    }
    assert!(
        r.velocity_check.looked(),
        "the track never checked its velocity"
    );
    assert!(off <= 15, "{off} captures off by over 0.2 m");
    let o = last.unwrap();
    assert!((o.velocity_mps - 0.5).abs() < 0.15, "v {}", o.velocity_mps);
    assert!(
        (o.distance_m - d_at(399)).abs() < 0.05,
        "d {}",
        o.distance_m
    );
}

#[test]
fn a_fast_target_keeps_its_phase_at_60_captures_per_s() {
    // receding at 1.5 m/s, two channels interleaved at 60 captures/s: the excess delay moves
    // 0.33 bins between a channel's captures, beyond the 0.25 of the continuity test, which
    // refused the phase in most captures until it counted the track's predicted motion
    let mut r = defaults();
    let dt = 1.0 / 60.0;
    let (d0, v_true) = (2.0, 1.5);
    let (mut used, mut counted) = (0, 0);
    let mut last = None;
    for step in 0..150 {
        let t = step as f64 * dt;
        let d = d0 + v_true * t;
        let slot = step % 2;
        let cir = synthetic_cir(d, slot, step as f64 * 0.77, 10.0, 50);
        let o = r.process(&cir, 10.0, [5u8, 9][slot], t).unwrap();
        if t >= 1.5 {
            counted += 1;
            used += usize::from(o.phase_used);
        }
        last = Some((d, o));
    }
    let (d, o) = last.unwrap();
    assert!(
        used * 10 >= counted * 9,
        "phase used in {used} of {counted}"
    );
    assert!((o.distance_m - d).abs() < 0.05, "d {} vs {d}", o.distance_m);
    assert!(
        (o.velocity_mps - v_true).abs() < 0.1,
        "v {}",
        o.velocity_mps
    );
}

/// The first estimate `(t, velocity)` and the last `(t, distance, velocity)` of a target
/// approaching at 1 m/s and braking at 3 m/s^2 from 0.15 s to a stop at 0.48 s, two channels
/// interleaved at `rate_hz` captures/s; and the true `(distance, velocity)` at a time.
#[allow(clippy::type_complexity)]
fn braking_track(rate_hz: f64) -> ((f64, f64), (f64, f64, f64), impl Fn(f64) -> (f64, f64)) {
    let mut r = defaults();
    let (t1, a, d0) = (0.15, 3.0, 3.0);
    let truth = move |t: f64| {
        let tb = (t - t1).clamp(0.0, 1.0 / a); // braking time so far
        (d0 - t.min(t1) - tb + 0.5 * a * tb * tb, -(1.0 - a * tb))
    };
    let (mut start, mut last) = (None, (0.0, f64::NAN, f64::NAN));
    for step in 0..(1.8 * rate_hz) as usize {
        let t = step as f64 / rate_hz;
        let slot = step % 2;
        let cir = synthetic_cir(truth(t).0, slot, step as f64 * 0.77, 10.0, 50);
        let o = r.process(&cir, 10.0, [5u8, 9][slot], t).unwrap();
        if start.is_none() && o.distance_m.is_finite() {
            start = Some((t, o.velocity_mps));
        }
        last = (t, o.distance_m, o.velocity_mps);
    }
    (start.expect("a start"), last, truth)
}

#[test]
fn a_start_while_braking_at_60_captures_per_s_takes_the_window_s_end_velocity() {
    // the acquisition's window is full at 0.45 s, when the target moves at -0.1 m/s while
    // the window's line says about -0.7 m/s, beyond half the alias interval lambda / (2 dt)
    // of channel 9 (0.56 m/s at 30 captures/s per channel): the start takes the window's end
    let ((t0, v0), (t, d, v), truth) = braking_track(60.0);
    assert!(
        (v0 - truth(t0).1).abs() < 0.25,
        "start at {t0}: v {v0} vs {}",
        truth(t0).1
    );
    assert!((d - truth(t).0).abs() < 0.05, "d {d} vs {}", truth(t).0);
    assert!(v.abs() < 0.1, "v {v}");
    // at 125 captures/s (62.5 per channel: 1.17 m/s) the line's error is within half an
    // alias interval: the start is the line's, and the phase corrects it
    let ((t0, v0), (t, d, v), truth) = braking_track(125.0);
    assert!(
        (v0 - truth(t0).1).abs() > 0.4,
        "start at {t0}: v {v0} vs {}",
        truth(t0).1
    );
    assert!((d - truth(t).0).abs() < 0.05, "d {d} vs {}", truth(t).0);
    assert!(v.abs() < 0.1, "v {v}");
}
