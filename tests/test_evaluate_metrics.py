"""Hand-made cases for uwbphase.evaluate.metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uwbphase.evaluate.metrics import (
    ErrorStats,
    ambiguity_limits_mps,
    motion_onset_s,
    speed_bins,
    stats_by_speed,
    track_errors,
    truth_at,
    truth_speed_mps,
)


def test_error_stats_hand_case():
    # signed errors in m: -0.02, 0.01, 0.03, 0.04 -> |e| = 1, 2, 3, 4 cm
    s = ErrorStats.from_errors([0.01, -0.02, 0.03, 0.04])
    assert s.n == 4
    assert s.mae_cm == pytest.approx(2.5)
    assert s.medae_cm == pytest.approx(2.5)
    # 90th percentile, linear: position 0.9 * 3 = 2.7 -> 3 + 0.7 * (4 - 3)
    assert s.ae90_cm == pytest.approx(3.7)
    # Std of the *signed* error: mean 1.5 cm, deviations -0.5 -3.5 1.5 2.5 -> var 5.25
    assert s.std_cm == pytest.approx(math.sqrt(5.25))
    assert s.bias_cm == pytest.approx(1.5)
    assert s.rmse_cm == pytest.approx(math.sqrt((1 + 4 + 9 + 16) / 4))
    assert s.std_abs_cm == pytest.approx(math.sqrt(1.25))


def test_error_stats_signed_vs_abs_std_differ():
    # a constant offset has zero signed std but MAE = offset
    s = ErrorStats.from_errors([0.05, 0.05, 0.05])
    assert s.std_cm == pytest.approx(0.0)
    assert s.mae_cm == pytest.approx(5.0)
    # symmetric +-: signed std = 5 cm, abs std = 0
    s = ErrorStats.from_errors([0.05, -0.05])
    assert s.std_cm == pytest.approx(5.0)
    assert s.std_abs_cm == pytest.approx(0.0)


def test_error_stats_drops_nan_and_empty():
    s = ErrorStats.from_errors([np.nan, 0.02, np.inf])
    assert s.n == 1 and s.mae_cm == pytest.approx(2.0)
    e = ErrorStats.from_errors([])
    assert e.n == 0 and math.isnan(e.mae_cm)
    assert e.to_dict()["mae_cm"] is None


def test_truth_at_interpolates_and_respects_nan():
    gt_t = np.array([0.0, 1.0, 2.0, 3.0])
    gt_d = np.array([1.0, 2.0, np.nan, 4.0])
    t = np.array([-0.5, 0.0, 0.25, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5])
    got = truth_at(t, gt_t, gt_d)
    expect = np.array([np.nan, 1.0, 1.25, 2.0, np.nan, np.nan, np.nan, 4.0, np.nan])
    np.testing.assert_array_equal(np.isnan(got), np.isnan(expect))
    np.testing.assert_allclose(got[~np.isnan(expect)], expect[~np.isnan(expect)])


def test_motion_onset():
    t = np.arange(0.0, 5.0, 0.01)
    d = np.where(t < 2.0, 3.0, 3.0 + 0.1 * (t - 2.0))  # starts moving at 2 s, 10 cm/s
    onset = motion_onset_s(t, d)
    # |d - 3| > 0.01 first at t - 2 > 0.1
    assert onset == pytest.approx(2.11, abs=0.011)
    static = np.full_like(t, 2.0)
    assert motion_onset_s(t, static) == 0.0
    # leading NaN: start is the first finite sample
    d2 = d.copy()
    d2[:10] = np.nan
    assert motion_onset_s(t, d2) == pytest.approx(onset)
    assert math.isnan(motion_onset_s(t, np.full_like(t, np.nan)))


def test_track_errors_exclusions():
    gt_t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    gt_d = np.where(gt_t < 2.0, 2.0, 2.0 + 0.5 * (gt_t - 2.0))
    gt_d[(gt_t > 6.0) & (gt_t < 6.5)] = np.nan  # truth lost
    t = np.arange(0.0, 11.0, 0.008)
    est = np.interp(t, gt_t, np.nan_to_num(gt_d, nan=4.0)) + 0.01
    est[:50] = np.nan  # filter not initialised
    err = track_errors(t, est, gt_t, gt_d)
    # onset = 2.0 + 0.02 + one sample, excluded until onset + 1 s
    assert err.onset_s == pytest.approx(2.03, abs=0.011)
    assert not err.valid[t < err.onset_s + 1.0].any()
    assert not err.valid[(t > 6.0) & (t < 6.5)].any()
    assert not err.valid[t > 10.0].any()  # outside the truth
    keep = (t >= err.onset_s + 1.0) & ~((t > 5.99) & (t < 6.51)) & (t <= 10.0)
    assert err.valid[keep].all()
    np.testing.assert_allclose(err.valid_error_m, 0.01, atol=1e-9)
    np.testing.assert_allclose(err.valid_speed_mps, 0.5, atol=1e-6)
    # exclusion as a parameter
    err0 = track_errors(t, est, gt_t, gt_d, exclude_s=0.0)
    assert err0.valid.sum() > err.valid.sum()
    assert err0.valid[(t >= err.onset_s) & (t < err.onset_s + 0.5)].all()


def test_track_errors_static_scene_excludes_first_second():
    gt_t = np.arange(0.0, 5.0, 0.01)
    gt_d = np.full_like(gt_t, 1.5)
    t = np.arange(0.0, 5.0, 0.1)
    err = track_errors(t, np.full_like(t, 1.6), gt_t, gt_d)
    assert err.onset_s == 0.0
    assert not err.valid[t < 1.0].any() and err.valid[(t >= 1.0) & (t <= gt_t[-1])].all()
    assert err.stats().mae_cm == pytest.approx(10.0)


def test_truth_speed_smoothing():
    t = np.arange(0.0, 2.0, 0.01)
    d = 1.0 + 0.8 * t
    np.testing.assert_allclose(truth_speed_mps(t, d), 0.8, rtol=1e-9)
    # window of 5 samples over a single-sample spike
    d = np.zeros(21)
    d[10] = 0.01
    v = truth_speed_mps(np.arange(21) * 0.01, d, smooth_s=0.05)
    # gradient: 0.5 m/s at samples 9 and 11, mean over 5 samples centred at 10 -> 0.2
    assert v[10] == pytest.approx(0.2)
    assert v[0] == pytest.approx(0.0)


def test_ambiguity_limits_from_wavelengths():
    lim = ambiguity_limits_mps()
    assert lim[5] == pytest.approx(0.7216, abs=5e-4)
    assert lim[9] == pytest.approx(0.5863, abs=5e-4)
    # doubling the rate doubles the limit
    lim2 = ambiguity_limits_mps({5: 6489.6e6}, per_channel_rate_hz=125.0)
    assert lim2[5] == pytest.approx(2 * lim[5])


def test_speed_bins_and_stats():
    bins = speed_bins()
    assert [b.label for b in bins] == ["< 0.59 m/s", "0.59-0.72 m/s", "> 0.72 m/s"]
    speeds = np.array([0.1, 0.5, 0.6, 0.7, 1.0, np.nan])
    errs = np.array([0.01, 0.03, 0.02, 0.04, 0.05, 0.9])
    st = stats_by_speed(errs, speeds, bins)
    assert st["< 0.59 m/s"].n == 2 and st["< 0.59 m/s"].medae_cm == pytest.approx(2.0)
    assert st["0.59-0.72 m/s"].n == 2 and st["0.59-0.72 m/s"].mae_cm == pytest.approx(3.0)
    assert st["> 0.72 m/s"].n == 1 and st["> 0.72 m/s"].mae_cm == pytest.approx(5.0)


def test_length_mismatch_raises():
    with pytest.raises(ValueError):
        track_errors(np.zeros(3), np.zeros(4), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError):
        stats_by_speed(np.zeros(3), np.zeros(2), speed_bins())
