//! Tests of the whole per-capture step on synthetic captures.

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
            let los =
                Complex64::from_polar(1.0, theta - 2.0 * PI * direct / lambda) * pulse(x - los_bin);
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
