"""Twin tests of robust tracking: the numpy reference (python/uwbphase/reference.py) against
the compiled ranger (rust/pipeline/) piece by piece: the acquisition's fit, the track states
through a loss, the CFAR side test, the outlier max-mixtures.

The two filters draw from different generators (PCG64 and the core's), so whole-ranger
comparisons hold to tolerances, never bit for bit; stage A and the acquisition's inputs are
deterministic and compared exactly where the filter does not enter.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from synthetic import point_target_recording
from uwbphase import _core, reference
from uwbphase.config import CfarConfig, FilterConfig, PipelineConfig
from uwbphase.pipeline import track
from uwbphase.simulator.hard import simulate_hard

#: the capture interval of the unit tests' streams, s (125 captures/s; a channel's is twice it)
DT_S = 0.008


def numpy_columns(rec, cfg=None, stages="ABCD", seed=1):
    """The reference ranger's records of ``rec`` as columns."""
    ranger = reference.ReferenceRanger.for_recording(rec, stages, cfg, seed=seed)
    rows = ranger.process_recording(rec)
    assert set(rows[0]) == set(_core.CAPTURE_FIELDS)
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def first_estimate(distance_m):
    return int(np.flatnonzero(np.isfinite(distance_m))[0])


# --- the acquisition -------------------------------------------------------------------------


def test_numpy_acquisition_recovers_what_the_core_unit_test_recovers():
    # rust/pipeline/acquisition.rs, fit_recovers_distance_and_velocity_..., same data
    params = reference.AcquisitionParams(0.5, 3.0, 0.1, 0.5)
    for v_true in (-2.5, -0.8, 0.0, 1.0, 2.4):
        acq = reference.Acquisition(params)
        for i in range(63):
            t = i * 0.008
            d = 3.0 + v_true * t + 0.03 * ((i * 7919 % 13) / 6.0 - 1.0)
            # a weaker static reflector, a false alarm, the target missing every third capture
            cands = [(4.6, 0.4, 20.0), (1.0 + (i * 31 % 17) * 0.3, 0.5, 20.0)]
            if i % 3 != 0:
                cands.append((d, 0.9, 20.0))
            acq.push(t, cands)
        fit = acq.fit(t, 0.2, 10.0)
        assert fit is not None, v_true
        assert abs(fit.d_m - (3.0 + v_true * t)) < 0.05, (v_true, fit)
        assert abs(fit.v_mps - v_true) < 0.2, (v_true, fit)
        assert fit.support > 0.6
    # scattered false alarms only: no fit; clear forgets
    acq = reference.Acquisition(params)
    for i in range(60):
        acq.push(i * 0.008, [(0.5 + (i * 7 % 29) * 0.25, 1.0, 10.0)])
    assert acq.fit(0.48, 0.2, 10.0) is None
    acq.clear()
    assert acq.span_s() == 0.0 and acq.fit(0.48, 0.2, 10.0) is None


def braking_window(t_brake, v0):
    """rust/pipeline/acquisition.rs `braking_window`: 0.5 s braking at 3 m/s^2 from ``v0``
    after ``t_brake``; (acquisition, window end, (true distance, true velocity) there)."""
    acq = reference.Acquisition(reference.AcquisitionParams(0.5, 3.0, 0.1, 0.5))

    def d_at(t):
        tb = max(t - t_brake, 0.0)
        return 3.0 + v0 * t + 1.5 * tb * tb

    for i in range(63):
        t = i * 0.008
        noise = 0.03 * ((i * 7919 % 13) / 6.0 - 1.0)
        acq.push(t, [(d_at(t) + noise, 0.9, 12.0), (4.6, 0.4, 6.0)])
    return acq, t, (d_at(t), v0 + 3.0 * (t - t_brake))


def test_numpy_start_is_at_the_window_s_end_as_the_core_unit_test():
    # rust/pipeline/acquisition.rs, a_start_is_at_the_window_s_end_..., same data
    acq, t, (d_end, v_end) = braking_window(0.0, -1.6)
    line, end = acq.fit_with_end(t, 0.2, 10.0)
    assert acq.fit(t, 0.2, 10.0) == line
    assert abs(line.v_mps - v_end) > 0.6, line
    assert abs(end.v_mps - v_end) < 0.15 and abs(end.d_m - d_end) < 0.03, end
    assert line.v_std_mps < end.v_std_mps and abs(end.v_mps - v_end) < 3.0 * end.v_std_mps
    assert (end.support, end.snr_db) == (line.support, line.snr_db)
    acq, t, (_, v_end) = braking_window(0.2, -1.0)
    line, end = acq.fit_with_end(t, 0.2, 10.0)
    assert abs(end.v_mps - v_end) < 0.5 * abs(line.v_mps - v_end)
    for v_true in (-1.0, 0.0, 1.5):
        acq = reference.Acquisition(reference.AcquisitionParams(0.5, 3.0, 0.1, 0.5))
        for i in range(63):
            t = i * 0.008
            acq.push(t, [(3.0 + v_true * t + 0.03 * ((i * 7919 % 13) / 6.0 - 1.0), 0.9, 12.0)])
        line, end = acq.fit_with_end(t, 0.2, 10.0)
        assert end == line, v_true


def test_both_rangers_start_braking_at_60_captures_per_s_at_the_end_velocity():
    # approaching at 1 m/s, braking at 3 m/s^2 from 0.15 s to a stop at 0.48 s, at 60
    # captures/s: the window's line says about -0.6 m/s at the start (0.45 s), the target
    # moves at -0.1 m/s; channel 9's alias interval is 0.56 m/s at 30 captures/s per channel
    def d_at(t):
        tb = np.clip(np.asarray(t) - 0.15, 0.0, 1.0 / 3.0)
        return 3.0 - np.minimum(t, 0.15) - tb + 1.5 * tb * tb

    rec = point_target_recording(d_at, duration_s=1.5, rate_hz=60.0, seed=4)
    truth = d_at(rec.t_s)
    v_true = -(1.0 - 3.0 * np.clip(rec.t_s - 0.15, 0.0, 1.0 / 3.0))
    rust, ref = track(rec, seed=1), numpy_columns(rec)
    i = first_estimate(rust.distance_m)
    assert first_estimate(ref["distance_m"]) == i
    assert abs(rust.velocity_mps[i] - ref["velocity_mps"][i]) < 0.05
    for d, v in ((rust.distance_m, rust.velocity_mps), (ref["distance_m"], ref["velocity_mps"])):
        # (the line's -0.6 m/s is 0.5 off; the parabola's end within 0.3 over noise seeds 4-7)
        assert abs(v[i] - v_true[i]) < 0.3, (v[i], v_true[i])
        assert abs(d[-1] - truth[-1]) < 0.05 and abs(v[-1]) < 0.1, (d[-1], v[-1])


@pytest.mark.parametrize("v_mps", [-2.4, -0.8, 1.0])
def test_both_rangers_start_on_the_same_fitted_line_at_speed(v_mps):
    # tracking starts while the target already moves: the fit, not a v = 0 prior, starts it
    d0 = 4.0 if v_mps < 0 else 1.5
    rec = point_target_recording(lambda t: d0 + v_mps * np.asarray(t), duration_s=1.0, seed=4)
    rust = track(rec, seed=1)
    ref = numpy_columns(rec)
    i = first_estimate(rust.distance_m)
    assert first_estimate(ref["distance_m"]) == i
    # the window is full (90 % of 0.5 s) at capture i
    assert rec.t_s[i] - rec.t_s[0] >= 0.45 > rec.t_s[i - 1] - rec.t_s[0]
    assert abs(rust.distance_m[i] - ref["distance_m"][i]) < 0.02
    assert abs(rust.velocity_mps[i] - ref["velocity_mps"][i]) < 0.1
    truth = d0 + v_mps * rec.t_s
    for d, v in ((rust.distance_m, rust.velocity_mps), (ref["distance_m"], ref["velocity_mps"])):
        assert abs(d[i] - truth[i]) < 0.05 and abs(v[i] - v_mps) < 0.2
        # no velocity alias lock: still on the target at the end
        assert abs(d[-1] - truth[-1]) < 0.05


def test_a_start_spread_floor_above_init_std_is_no_error():
    # range_std_m / 4 > init_std_m is a valid configuration: the start spread is then the
    # floor, range_std_m / 4 = 0.25 m, in both (max of min: the bounds cross)
    rec = point_target_recording(lambda t: 2.0 + 0.0 * np.asarray(t), duration_s=0.7, seed=1)
    cfg = PipelineConfig(filter=FilterConfig(range_std_m=1.0, init_std_m=0.2))
    rust = track(rec, cfg, seed=1)
    ref = numpy_columns(rec, cfg)
    i = first_estimate(rust.distance_m)
    assert i == first_estimate(ref["distance_m"])
    # the starting capture's spread: 1000 draws of N(0, 0.25^2), and the 5 mm bias term
    for std_m in (rust.std_m[i], ref["std_m"][i]):
        assert abs(std_m - math.hypot(0.25, 0.005)) < 0.02, std_m


# --- track health through a loss ---------------------------------------------------------------


@pytest.fixture(scope="module")
def occlusion():
    rec, scene = simulate_hard("occlusion")
    # from 10 s on: the 1.5 s occlusion (11.5-13 s) loses the track
    return rec.select(np.flatnonzero((rec.t_s >= 10.0) & (rec.t_s < 15.0))), scene


def transitions(state, t_s):
    """(time, state) where the state turns lost, or tracking from acquiring or lost."""
    s = np.asarray(state, int)
    i = np.flatnonzero(np.diff(s) != 0) + 1
    lost = s[i] == reference.LOST
    regained = (s[i] == reference.TRACKING) & np.isin(
        s[i - 1], (reference.ACQUIRING, reference.LOST)
    )
    return [(float(t_s[k]), int(s[k])) for k in i[lost | regained]]


def test_state_sequences_agree_through_an_occlusion(occlusion):
    rec, scene = occlusion
    rust = transitions(track(rec, seed=1).state, rec.t_s)
    ref = transitions(numpy_columns(rec)["state"], rec.t_s)
    assert [s for _, s in rust] == [s for _, s in ref], (rust, ref)
    assert any(s == reference.LOST for _, s in rust), "the scene loses the track"
    for (tr, _), (tn, _) in zip(rust, ref, strict=True):
        assert abs(tr - tn) <= 0.1, (rust, ref)
    # every loss comes after an occlusion began, and each is followed by a re-acquisition
    starts = [a for a, _ in scene.occlusions_s]
    for k, (t, s) in enumerate(rust):
        if s == reference.LOST:
            assert any(t > a for a in starts)
            assert k + 1 < len(rust) and rust[k + 1][1] == reference.TRACKING


def test_the_reported_spread_adds_the_range_bias_and_leaves_the_track_in_both():
    # std_m = sqrt(std_cloud^2 + range_bias_std_m^2); the cloud, its gates and the track are
    # those without the term
    rec = point_target_recording(lambda t: 2.0 + 0.4 * np.asarray(t), duration_s=1.0, seed=2)

    def cfg(b):
        return PipelineConfig(filter=FilterConfig(range_bias_std_m=b))

    runs = {
        "core": [track(rec, cfg(b), seed=1) for b in (0.0, 0.02)],
        "numpy": [numpy_columns(rec, cfg(b)) for b in (0.0, 0.02)],
    }
    for name, (plain, biased) in runs.items():
        get = (lambda r, k: getattr(r, k)) if name == "core" else (lambda r, k: r[k])
        d0, d1 = get(plain, "distance_m"), get(biased, "distance_m")
        np.testing.assert_array_equal(d0, d1, err_msg=name)
        ok = np.isfinite(d0)
        assert ok.sum() > 40, name
        s0, s1 = get(plain, "std_m")[ok], get(biased, "std_m")[ok]
        np.testing.assert_allclose(s1, np.hypot(s0, 0.02), rtol=1e-12, err_msg=name)
    assert PipelineConfig.paper().filter.range_bias_std_m == 0.0


# --- the CFAR side test ------------------------------------------------------------------------


def test_side_test_finds_the_near_target_in_both_stage_as_alike():
    # a plate at 0.5-1.1 m: its echo 2-5 bins after the LOS, in the LOS's reference window
    def dist(t):
        return 0.8 + 0.3 * np.sin(np.pi * np.asarray(t))

    rec = point_target_recording(dist, duration_s=1.2, seed=5, target_amplitude=0.2)
    truth = dist(rec.t_s)
    found = {}
    for side in (CfarConfig().side_ratio, 0.0):
        cfg = PipelineConfig(cfar=CfarConfig(side_ratio=side))
        rust = track(rec, cfg, stages="A")
        ref = numpy_columns(rec, cfg, stages="A")
        for name in ("target_position_bins", "coarse_distance_m", "snr_db", "confidence"):
            np.testing.assert_allclose(
                getattr(rust, name), ref[name], rtol=1e-6, atol=1e-9, err_msg=name
            )
        np.testing.assert_array_equal(rust.detected, ref["detected"])
        found[side] = np.mean(np.abs(rust.coarse_distance_m - truth) < 0.1)
    # the side test is what finds it (cell averaging measures it against the LOS)
    assert found[CfarConfig().side_ratio] > 0.8 > 0.3 > found[0.0], found


# --- outlier max-mixtures ----------------------------------------------------------------------


def test_range_and_phase_max_mixtures_floor_what_is_far_off():
    d = np.array([2.0, 2.05, 6.0])
    plain = reference.pf_log_likelihood_range(d, [2.0], [1.0], 0.07, 3.0)
    eps, u = 0.05, 1.0 / 7.0
    robust = reference.pf_log_likelihood_range(d, [2.0], [1.0], 0.07, 3.0, eps, u)
    # max(log(1 - eps) + log sum, log(eps u))
    np.testing.assert_allclose(robust[:2], math.log(1 - eps) + plain[:2], rtol=1e-12)
    assert robust[2] == pytest.approx(math.log(eps * u), rel=1e-12) and plain[2] < robust[2]
    np.testing.assert_array_equal(
        reference.pf_log_likelihood_range(d, [], [], 0.07, 3.0, eps, u), 0.0
    )
    tx, rx = np.array([0.186, 0.0, 0.181]), np.zeros(3)
    args = (np.array([2.0, 2.0]), np.array([2.0, np.nan]), 1.5, 0.0462, 0.04, tx, rx, None)
    p_in = 0.95 * 0.6
    phase = reference.pf_log_likelihood_phase(*args, inlier_probability=p_in)
    # 1.5 rad off at sigma 0.04: the uniform term; no previous distance: no term
    assert phase[0] == pytest.approx(math.log((1 - p_in) / (2 * math.pi)), rel=1e-12)
    assert phase[1] == 0.0
    with pytest.raises(ValueError):
        reference.pf_log_likelihood_phase(*args, inlier_probability=0.0)


# --- the state through a loss, and a stronger echo beside the track ----------------------------


def test_both_rangers_go_lost_acquiring_tracking_after_a_time_jump():
    rec = point_target_recording(lambda t: 2.0 + 0.3 * np.asarray(t), duration_s=1.6, seed=2)
    # 2 s of nothing after 0.8 s (a disconnect): issue 11's lost, then acquiring, then tracking
    t = np.where(rec.t_s > 0.8, rec.t_s + 2.0, rec.t_s)
    gap = dataclasses.replace(rec, t_s=t)
    for state in (track(gap, seed=1).state, numpy_columns(gap)["state"]):
        after = np.asarray(state)[t > 2.8]
        seq = [int(s) for k, s in enumerate(after) if k == 0 or s != after[k - 1]]
        assert seq[:3] == [reference.LOST, reference.ACQUIRING, reference.TRACKING], seq
        assert after[1] == reference.ACQUIRING  # lost for the declaring capture only


@pytest.mark.parametrize(
    ("scene", "from_s", "to_s", "scored_from_s"),
    [("reflector-elsewhere", 3.5, 7.5, 4.5), ("reflector-30cm-front", 2.0, 8.0, 3.0)],
)
def test_a_reflector_near_the_plate_takes_the_track_in_neither(scene, from_s, to_s, scored_from_s):
    # reflector-elsewhere from 3.5 s: for 3 s a point reflector 1-2x the plate's echo sits
    # ~0.75 m in front (~5 bins: in the plate's lagging CFAR window); both rangers stay on
    # the plate (the gated unmasking, rust/cfar.rs smallest_of_in and its twin).
    # reflector-30cm-front: for 3 s such a reflector travels 0.3 m in front of the plate, the
    # plate missed on channel 9 most of that time; the range term used to walk the cloud onto
    # it (15 % of samples off): both rangers learn it as a companion
    # (rust/pipeline/companions.rs and its twin; fails with the exclusion off in the twin)
    rec, _ = simulate_hard(scene)
    rec = rec.select(np.flatnonzero((rec.t_s >= from_s) & (rec.t_s < to_s)))
    truth = rec.ground_truth.distance_at(rec.t_s)
    scored = rec.t_s >= scored_from_s
    for d in (track(rec, seed=1).distance_m, numpy_columns(rec)["distance_m"]):
        err = np.where(np.isfinite(d), np.abs(d - truth), np.inf)[scored]
        assert np.mean(err > 0.2) <= 0.005, np.mean(err > 0.2)


def test_numpy_companions_do_what_the_core_unit_test_checks():
    # rust/pipeline/companions.rs an_echo_at_a_steady_offset_becomes_a_companion_..., same data
    c = reference.Companions()
    for _ in range(10):
        c.learn([-0.3], DT_S)
    assert not c.claims([-0.3])[0]
    for i in range(200):
        jitter = 0.02 * ((i % 5) - 2.0) / 2.0
        c.learn([] if i % 3 == 0 else [-0.3 + jitter], DT_S)
    assert c.claims([-0.3, -0.27, -0.33, -0.2, -0.42]).all()
    assert not c.claims([0.3, -0.5, 0.0, math.nan, -0.14]).any()
    own = reference.Companions()
    for _ in range(200):
        own.learn([0.1, -0.12, 0.149], DT_S)
    assert not own.claims([0.1, -0.12, 0.149]).any()
    for _ in range(200):
        c.learn([], DT_S)
    assert not c.claims([-0.3])[0]


def test_numpy_velocity_check_does_what_the_core_unit_tests_check():
    # rust/pipeline/velocity_check.rs, same data
    c = reference.VelocityCheck()
    assert not c.looks(0.0, (0.95, True), 12.0, 12.0)
    assert not c.looks(0.0, (0.7, False), 12.0, 12.0)
    assert not c.looks(0.0, (0.7, True), 5.9, 12.0)
    assert not c.looks(0.0, (0.7, True), math.nan, 12.0)
    assert not c.looks(0.0, (math.nan, True), 12.0, 12.0)
    assert c.looks(0.0, (0.7, True), 6.1, 12.0)
    assert not c.looks(0.2, (0.7, True), 12.0, 12.0)
    assert c.looks(0.25, (0.7, True), 12.0, 12.0)

    def fit(d_m, v_mps, snr_db, v_std_mps=0.05):
        return reference.Fit(d_m, v_mps, 0.01, v_std_mps, 0.9, snr_db)

    def takes(f, track_support=0.3):
        return reference.VelocityCheck.takes_over(f, (2.0, -0.9), (track_support, 0.6), 13.0)

    assert takes(fit(2.3, 0.4, 14.0))
    assert not takes(fit(2.3, -0.7, 14.0))
    assert not takes(fit(3.1, 0.4, 14.0))
    assert not takes(fit(2.3, 0.4, 9.9))
    assert not takes(fit(2.3, 0.4, 14.0, v_std_mps=0.5))
    assert not takes(fit(2.3, math.nan, 14.0))
    assert not takes(fit(2.3, 0.4, 14.0), track_support=0.6)
    # rust/pipeline/acquisition.rs a_line_s_support_is_the_share_of_captures_it_explains
    acq = reference.Acquisition(reference.AcquisitionParams(0.5, 3.0, 0.1, 0.5))
    for i in range(63):
        t = i * 0.008
        target = [(3.0 + t, 0.9, 10.0), (4.6, 0.4, 6.0)]
        acq.push(t, target[1:] if i % 4 == 0 else target)
    assert acq.line_support(t, 3.0 + t, 1.0) == pytest.approx(0.75, abs=0.02)
    assert 0.2 < acq.line_support(t, 3.0 + t, -0.3) < 0.4
    assert acq.line_support(t, 1.0, 0.0) == 0.0
    assert acq.line_support(t, math.nan, 1.0) == 0.0


def test_numpy_gated_unmasking_does_what_the_core_unit_test_checks():
    # rust/cfar.rs a_tracked_echo_beside_a_stronger_one_is_unmasked_only_at_its_peak, same data
    a = np.ones(200)
    for c, h in ((60, 20.0), (76, 8.0)):
        a[c - 1], a[c], a[c + 1] = 0.6 * h, h, 0.5 * h
    g, r = 4, 24
    before = reference.cfar_noise(a, g, r, 4.0)
    np.testing.assert_array_equal(reference.smallest_of_in(before, a, g, r, 70, 82, 9.0), before)
    after = reference.smallest_of_in(before, a, g, r, 70, 82, 4.0)
    changed = np.flatnonzero(after != before)
    assert changed.tolist() == [76] and after[76] == pytest.approx(1.0) and before[76] > 1.5
    ca = reference.cfar_noise(a, g, r)
    np.testing.assert_array_equal(reference.smallest_of_in(ca, a, g, r, 55, 65, 0.0), ca)
    assert np.all(reference.smallest_of_in(ca, a, g, r, 70, 82, math.nan) == ca)


def test_a_track_started_on_weak_clutter_yields_to_a_far_stronger_target_in_both():
    # rust/pipeline/tests.rs a_track_started_on_weak_clutter_yields_to_a_far_stronger_target:
    # a weak static echo at 3 m alone for 1 s (the track starts on it), then a target ~12 dB
    # stronger at 2 m; both rangers end on the target (the challenge, rust/pipeline/health.rs)
    def static(d_m):
        return lambda t: np.full(np.shape(t), d_m)

    weak = point_target_recording(static(3.0), duration_s=4.0, target_amplitude=0.07, seed=3)
    strong = point_target_recording(static(2.0), duration_s=4.0, target_amplitude=0.35, seed=3)
    none = point_target_recording(static(2.0), duration_s=4.0, target_amplitude=0.0, seed=3)
    appears = (weak.t_s >= 1.0)[:, None]
    cir = weak.cir + appears * (strong.cir - none.cir)
    rec = dataclasses.replace(weak, cir=cir.astype(np.complex64))
    for d in (track(rec, seed=1).distance_m, numpy_columns(rec)["distance_m"]):
        assert abs(d[np.searchsorted(rec.t_s, 0.9)] - 3.0) < 0.05
        assert np.all(np.abs(d[rec.t_s >= 3.0] - 2.0) < 0.05), d[-1]


# --- merged echoes ----------------------------------------------------------------------------


def _nearest_candidate_errors_m(rec, cfg, t0_s):
    """From t0_s on, per capture, the error of the numpy ranger's (ABCD) candidate nearest
    the truth (within 0.4 m)."""
    ranger = reference.ReferenceRanger.for_recording(rec, "ABCD", cfg, seed=1)
    truth = rec.ground_truth.distance_at(rec.t_s)
    errors = []
    for i in range(rec.n_captures):
        row = ranger.process(rec.cir[i], rec.fp_index[i], int(rec.channel[i]), rec.t_s[i])
        if rec.t_s[i] < t0_s:
            continue
        d = ranger.coarse_distance_m(ranger.det.position_bins - row["los_position_bins"])
        e = d - truth[i]
        e = e[np.abs(e) < 0.4]
        errors.append(e[np.argmin(np.abs(e))] if e.size else math.nan)
    return np.array(errors)


def test_merged_echoes_split_in_the_track_gate_and_the_target_is_no_longer_biased():
    # a stronger reflector ~1.5 bins in front of the plate: one merged peak, biased toward it
    rec, _ = simulate_hard("reflector-30cm-front")
    sub = rec.select(np.flatnonzero((rec.t_s >= 2.0) & (rec.t_s <= 6.0)))
    on = PipelineConfig()
    assert on.cfar.resolve_merged and not PipelineConfig.paper().cfar.resolve_merged
    off = on.replace(cfar=dataclasses.replace(on.cfar, resolve_merged=False))
    err_on = _nearest_candidate_errors_m(sub, on, 4.5)
    err_off = _nearest_candidate_errors_m(sub, off, 4.5)
    # the parabola of the merged peak: ~10 cm toward the reflector; the fitted pulse: a few cm
    assert np.nanmedian(err_off) < -0.08, np.nanmedian(err_off)
    assert abs(np.nanmedian(err_on)) < 0.05, np.nanmedian(err_on)
    assert np.nanmean(np.abs(err_on) < 0.05) > np.nanmean(np.abs(err_off) < 0.05) + 0.1


def test_numpy_two_pulse_fit_does_what_the_core_unit_test_checks():
    # rust/pipeline/merged.rs, two_pulses_one_and_a_half_widths_apart_..., same data
    sigma, target = 3.7, 60.3
    x = np.arange(120)
    for k in range(8):
        ph = k * math.pi / 4 + 0.3
        u = np.exp(-0.5 * ((x - target) / sigma) ** 2) + 1.3 * np.exp(1j * ph) * np.exp(
            -0.5 * ((x - target + 6.0) / sigma) ** 2
        )
        a = np.abs(u)
        c = int(np.argmax(a[1:119])) + 1
        (c1, x1, a1), (c2, x2, a2) = reference.two_pulse_fit(u, c, sigma)
        assert abs(x2 - target) < 0.3 and abs(x1 - (target - 6.0)) < 1.0, (ph, x1, x2)
        assert abs(a2 - 1.0) < 0.25, (ph, a2)
        if ph < 1.0:  # where the echoes add, the merged peak's parabola is over a cell off
            delta = float(reference.parabolic_offset(a, np.array([c]))[0])
            assert abs(c + delta - target) > 1.0
    # a single pulse: no split, or a negligible second pulse; widths as the core measures
    u = 2j * np.exp(-0.5 * ((np.arange(80) - 40.4) / sigma) ** 2)
    a = np.abs(u)
    fwhm = 2.0 * reference.HWHM_PER_SIGMA * sigma
    assert abs(reference.full_width_cells(a, 40, 20) - fwhm) < 0.05
    assert abs(reference.leading_half_width_cells(a, 40, 40.4, 20) - fwhm / 2) < 0.05
    assert math.isinf(reference.full_width_cells(a, 40, 3))
    split = reference.two_pulse_fit(u, 40, sigma)
    if split is not None:
        m = sorted(abs(p[2]) for p in split)
        assert m[0] < reference.MIN_AMPLITUDE_RATIO * m[1]
    assert reference.two_pulse_fit(u, 5, sigma) is None
    assert reference.two_pulse_fit(u, 40, 0.5) is None


# --- the LOS beside a near target --------------------------------------------------------------


def _standing_start(start_m):
    """Tracking starts with the plate standing start_m from the radar, then it moves (the
    plate outshines the LOS 1.5-3 bins after it, inside the LOS search window)."""
    from uwbphase.simulator.hard import HardScene
    from uwbphase.simulator.trajectories import Hold, Move, Trajectory

    near = Trajectory(start_m, (Hold(0.5), Move(1.0, 0.3), Move(0.55, 0.2)), 1.0)
    return simulate_hard(HardScene("v", "", near), 3)


def test_the_los_is_the_first_strong_peak_when_a_near_plate_outshines_it_in_both():
    rec, _ = _standing_start(0.6)
    full = PipelineConfig()
    assert full.los.first_peak_fraction > 0 and PipelineConfig.paper().los.first_peak_fraction == 0
    first = full.replace(cfar=dataclasses.replace(full.cfar, subtract_own_echoes=False))
    largest = first.replace(los=dataclasses.replace(first.los, first_peak_fraction=0.0))
    # the direct path's peak follows the first-path index by ~0.75 bin in every capture; the
    # window's largest peak is the plate in 59 % of them, the first strong one in 12 % (where
    # the two merge into one peak), and after the first second (the offset's start on merged
    # peaks) none once a merged peak is put where the LOS follows the first-path index
    late = {}
    after_1s = rec.t_s >= rec.t_s[0] + 1.0
    for name, cfg in (("full", full), ("first", first), ("largest", largest)):
        los = track(rec, cfg, seed=1).los_position_bins
        late[name] = np.mean((los - rec.fp_index > 1.5)[after_1s])
    assert late["first"] < 0.2 and late["largest"] > late["first"] + 0.3, late
    assert late["full"] < 0.005, late
    # the numpy ranger's stage A puts the LOS at the same place in every capture
    for cfg in (full, first):
        sub = rec.select(np.arange(0, rec.n_captures, 5))
        core = track(sub, cfg, seed=1).los_position_bins
        np.testing.assert_allclose(numpy_columns(sub, cfg)["los_position_bins"], core, atol=1e-9)


def test_a_start_standing_near_the_plate_is_tracked():
    # was 23-27 % of samples off by more than 20 cm: the plate taken for the LOS (the first
    # strong peak alone, without the radar's own echoes subtracted)
    from uwbphase.evaluate.robustness import row_for

    rec, sc = _standing_start(0.6)
    truth = rec.ground_truth.distance_at(rec.t_s)
    cfg = PipelineConfig()
    cfg = cfg.replace(cfar=dataclasses.replace(cfg.cfar, subtract_own_echoes=False))
    largest = cfg.replace(los=dataclasses.replace(cfg.los, first_peak_fraction=0.0))
    rows = {}
    for name, c in (("first", cfg), ("largest", largest)):
        d = track(rec, c, seed=3).distance_m
        rows[name] = row_for(name, [(rec.t_s, d, truth, float(rec.t_s[0]), sc.occlusions_s)])
    assert rows["first"].off_percent <= 0.5 and rows["first"].medae_cm <= 2.0, rows
    assert rows["largest"].off_percent > 5.0, rows


# --- the radar's own echoes ------------------------------------------------------------------


def test_numpy_self_echoes_and_los_anchor_do_what_the_core_unit_tests_check():
    # rust/pipeline/self_echoes.rs and los_anchor.rs, same data
    def capture(los_rad, echo_rad):
        u = np.zeros(40, complex)
        los = np.exp(1j * los_rad)
        u[10], u[18], u[20] = los, los * 0.4 * np.exp(1j), 0.5 * np.exp(1j * echo_rad)
        return u

    s = reference.SelfEchoes(2, 4)
    assert not s.subtract(0, capture(0.3, 0.0), 10, 10.0)
    for i in range(400):
        s.learn(0, capture(0.01 * i, 0.9 * i), 10, 10.0, 0.5, 2 * DT_S)
    t = s.template[0]
    assert abs(t[0] - 1.0) < 1e-9 and abs(t[8] - 0.4 * np.exp(1j)) < 1e-9 and abs(t[10]) < 0.05
    u = capture(2.0, 0.7)
    assert s.subtract(0, u, 10, 10.0)
    assert abs(u[18]) < 1e-9 and abs(abs(u[20]) - 0.5) < 0.05
    before = t.copy()
    s.learn(0, capture(0.0, 0.0), 10, 10.0, 0.05, 2 * DT_S)  # standing: nothing learnt
    s.learn(0, capture(0.0, 0.0), 10, 10.0, math.nan, 2 * DT_S)
    np.testing.assert_array_equal(s.template[0], before)
    a = reference.LosAnchor(2)
    for k in range(100):
        assert a.observe(0, 10.75 + 0.1 * (k % 5 - 2), 10.0, 2 * DT_S) is None
    o = a.offset[0]
    assert abs(o - 0.75) < 0.1 and a.offset[0] == o
    assert a.observe(0, 24.0, 22.0, 2 * DT_S) == 22.0 + o and a.offset[0] == o
    for _ in range(150):
        a.observe(1, 12.5, 10.0, 2 * DT_S)
        a.observe(1, 10.75, 10.0, 2 * DT_S)
    assert abs(a.offset[1] - 0.75) < 0.05 and a.observe(1, 12.5, 10.0, 2 * DT_S) is not None


def _close_range_mount(height_m):
    from uwbphase.simulator.hard import HARD_SCENES
    from uwbphase.simulator.radar import RadarModel

    spec = dataclasses.replace(
        HARD_SCENES["close-range"], radar=RadarModel(mount_height_m=height_m)
    )
    return simulate_hard(spec, 100)


def test_the_radar_s_own_echoes_subtracted_a_near_plate_is_tracked_in_both():
    # a 45 cm mount puts the floor bounce 2.3 bins after the LOS, and the plate standing at
    # 0.5 m 2.6 bins after it merges with both: was 60 % of samples off by over 20 cm, 14 %
    # with the LOS taken as the first strong peak alone
    from uwbphase.evaluate.robustness import row_for

    rec, sc = _close_range_mount(0.45)
    truth = rec.ground_truth.distance_at(rec.t_s)
    on = PipelineConfig()
    assert on.cfar.subtract_own_echoes and not PipelineConfig.paper().cfar.subtract_own_echoes
    off = on.replace(cfar=dataclasses.replace(on.cfar, subtract_own_echoes=False))

    def row(d):
        return row_for("", [(rec.t_s, d, truth, float(rec.t_s[0]), sc.occlusions_s)])

    core_on, core_off = (
        row(track(rec, on, seed=100).distance_m),
        row(track(rec, off, seed=100).distance_m),
    )
    assert core_on.off_percent <= 0.5 and core_off.off_percent > 5.0, (core_on, core_off)
    numpy_on = row(numpy_columns(rec, on, seed=100)["distance_m"])
    assert numpy_on.off_percent <= 0.5, numpy_on
