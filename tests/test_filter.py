"""The compiled particle filter: invariants, reproducibility, and physical tracking cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uwbphase.config import FilterConfig
from uwbphase.constants import wavelength_m
from uwbphase.filter import ParticleFilter
from uwbphase.geometry import bistatic_path_m

TX = np.array([0.186, 0.0, 0.181])
RX = np.zeros(3)
FREQS = [6489.6e6, 7987.2e6]


PAPER = dict(range_dof=0.0, range_candidates=1, offset_std_m=0.0, init_window_s=0.0)


def make(seed=0, **kw):
    return ParticleFilter(FREQS, TX, RX, FilterConfig(**kw), seed=seed)


@settings(max_examples=25)
@given(
    st.integers(0, 2**32 - 1),
    st.floats(0.5, 6.0),
    st.lists(st.floats(-3, 3), min_size=1, max_size=20),
)
def test_weights_and_ess_invariants(seed, d0, dphis):
    pf = make(seed, n_particles=200)
    pf.initialize(d0)
    for i, dphi in enumerate(dphis):
        pf.predict(0.008)
        ess = pf.update(i % 2, d0 + 0.01 * i, dphi)
        assert 1.0 - 1e-9 <= ess <= 200 + 1e-9
        p = pf.particles()
        assert p["w"].sum() == pytest.approx(1.0, abs=1e-9)
        assert np.all(np.isfinite(p["d"])) and np.all(p["w"] >= 0)
        pf.resample_if_needed()
    mean, _, std = pf.estimate()
    assert math.isfinite(mean) and std >= 0


def test_same_seed_same_output_different_seed_differs():
    def run(seed):
        pf = make(seed)
        pf.initialize(2.0)
        out = []
        for i in range(50):
            pf.predict(0.008)
            pf.update(i % 2, 2.0 + 0.001 * i, 0.1)
            out.append(pf.estimate())
            pf.resample_if_needed()
        return np.array(out)

    np.testing.assert_array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))


def test_far_outlier_does_not_break_the_filter():
    pf = make(1)
    pf.initialize(2.0)
    pf.predict(0.008)
    ess = pf.update(0, 5.0, math.nan)  # a wrong CFAR peak 3 m away
    assert math.isfinite(ess) and ess >= 1
    assert math.isfinite(pf.estimate()[0])


def test_static_target_converges():
    rng = np.random.default_rng(0)
    pf = make(3)
    pf.initialize(3.2)
    means = []
    for i in range(800):
        pf.predict(0.008)
        pf.update(i % 2, 3.0 + rng.normal(0, 0.07), math.nan)
        means.append(pf.estimate()[0])
        pf.resample_if_needed()
    late = np.array(means[300:])
    # from 20 cm off to the truth, with far less scatter than the 7 cm range noise
    assert abs(late.mean() - 3.0) < 0.02
    assert np.std(late - 3.0) < 0.035


def _track_truth(speed_mps, use_phase, seed=4, seconds=6.0, signed=False, **cfg):
    """Feed the filter range (7 cm noise) and wrapped phase changes (0.05 rad noise) from truth."""
    rng = np.random.default_rng(seed)
    pf = make(seed, **cfg)
    dt = 0.008
    n = int(seconds / dt)
    t = np.arange(n) * dt
    # from rest at 1.5 m, back and forth up to 4 m at a peak speed of speed_mps
    d = 2.75 - 1.25 * np.cos(speed_mps * t / 1.25)
    prev = [math.nan, math.nan]
    errs = []
    pf.initialize(d[0] + rng.normal(0, 0.05))
    for i in range(n):
        slot = i % 2
        lam = wavelength_m(FREQS[slot])
        phase = -2 * np.pi * bistatic_path_m(d[i], TX, RX) / lam + rng.normal(0, 0.05)
        dphi = math.nan
        if use_phase and not math.isnan(prev[slot]):
            dphi = float(np.angle(np.exp(1j * (phase - prev[slot]))))
        prev[slot] = phase
        if i:
            pf.predict(dt)
        pf.update(slot, d[i] + rng.normal(0, 0.07), dphi)
        errs.append(pf.estimate()[0] - d[i])
        pf.resample_if_needed()
    e = np.array(errs)[int(1.0 / dt) :]
    return e if signed else np.abs(e)


def _signed_track_truth(speed_mps, use_phase, **kw):
    """Signed errors: _track_truth keeps |e|, the jitter test needs e itself."""
    return _track_truth(speed_mps, use_phase, signed=True, **kw)


def test_fast_target_followed_with_phase_mm_level():
    # The paper's filter at 1.7 m/s, beyond both channels' phase-ambiguity speed (0.72 and
    # 0.59 m/s at 62.5 Hz): the relative motion is followed at sub-mm level (no cycle slips),
    # for every seed. The absolute error is the offset the cloud had when the phase collapsed
    # it, a few cm that the paper's filter never corrects, so only a loose bound holds there.
    # (The default filter's offset walk trades this lock for a correctable offset.)
    for seed in range(6):
        err = _signed_track_truth(1.7, use_phase=True, seed=seed, **PAPER)
        assert np.std(np.diff(err)) < 0.001, (seed, np.std(np.diff(err)))
        assert np.max(np.abs(err - np.median(err))) < 0.01, seed
        assert abs(np.median(err)) < 0.05, seed


def test_phase_beats_range_only():
    # What the phase buys (default filter): the capture-to-capture error jitter drops (measured:
    # 2.9 vs 8.2 mm; the resampled cloud's mean still moves by mm per step with the offset walk)
    # and the absolute error is lower. (The absolute error is bounded by the deliberate offset
    # random walk that lets the range keep correcting the absolute offset; the paper's filter,
    # without it, is tested for mm-level tracking above.)
    with_phase = _signed_track_truth(0.5, use_phase=True)
    without = _signed_track_truth(0.5, use_phase=False)
    assert np.std(np.diff(with_phase)) < 0.5 * np.std(np.diff(without))
    assert np.median(np.abs(with_phase)) < np.median(np.abs(without))


def test_bad_arguments_raise_value_error():
    with pytest.raises(ValueError):
        make(n_particles=10).update(5, 1.0, 0.0)  # slot out of range (2 channels)


def test_offset_diffusion_leaves_increments_unchanged():
    pf = make(
        2,
        n_particles=300,
        process_std_m=0.0,
        process_std_mps=0.0,
        init_std_mps=0.3,
        offset_std_m=0.01,
    )
    pf.initialize(2.0)
    pf.update(0)
    pf.update(1)
    before = pf.particles()
    pf.predict(0.008)
    after = pf.particles()
    v_dt = before["v"] * 0.008
    inc_before = before["d"][:, None] - before["prev_d"]
    inc_after = after["d"][:, None] - after["prev_d"]
    # d - prev_d changes by exactly the motion v dt, not by the offset delta
    np.testing.assert_allclose(inc_after - inc_before, v_dt[:, None] * np.ones((1, 2)), atol=1e-12)
    shift = after["d"] - before["d"] - v_dt
    assert np.std(shift) == pytest.approx(0.01, rel=0.2)
    # the paper (offset 0): no shift at all
    pf = make(2, n_particles=300, process_std_m=0.0, process_std_mps=0.0, **PAPER)
    pf.initialize(2.0)
    d0 = pf.particles()["d"]
    pf.predict(0.008)
    np.testing.assert_allclose(pf.particles()["d"], d0 + 0.008 * pf.particles()["v"], atol=1e-15)


def test_student_t_mixture_is_not_dragged_by_a_wrong_peak():
    # a static target at 2 m; every 4th capture the strongest CFAR peak is a reflection 1.5 m away
    def run(paper=False, **cfg):
        rng = np.random.default_rng(9)
        pf = make(9, **cfg)
        pf.initialize(2.0)
        out = []
        for i in range(600):
            pf.predict(0.008)
            z = 2.0 + rng.normal(0, 0.07)
            if i % 4 == 0 and paper:
                pf.update(i % 2, 3.5)  # the paper: only the highest-SNR peak, Gaussian
            elif i % 4 == 0:
                pf.update(i % 2, np.array([3.5, z]), range_weights=np.array([0.9, 0.6]))
            else:
                pf.update(i % 2, z)
            out.append(pf.estimate()[0])
            pf.resample_if_needed()
        return np.abs(np.array(out[200:]) - 2.0)

    gaussian_single = run(paper=True, **PAPER)
    robust = run()
    assert np.median(robust) < 0.02, np.median(robust)
    assert np.median(robust) < 0.2 * np.median(gaussian_single)


def test_update_with_candidates_and_bad_candidates():
    pf = make(1, n_particles=100)
    pf.initialize(2.0)
    pf.predict(0.008)
    assert 1 <= pf.update(0, np.array([2.0, 2.5]), range_weights=[0.5, 0.5]) <= 100
    assert 1 <= pf.update(1, np.zeros(0)) <= 100
    with pytest.raises(ValueError):
        pf.update(0, np.array([2.0, 2.5]), range_weights=[1.0])
    with pytest.raises(ValueError):
        pf.update(0, np.array([2.0]), range_weights=[0.0])
