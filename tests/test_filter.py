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


def make(seed=0, **kw):
    return ParticleFilter(FREQS, TX, RX, FilterConfig(**kw), seed=seed)


@settings(max_examples=25)
@given(st.integers(0, 2**32 - 1), st.floats(0.5, 6.0), st.lists(st.floats(-3, 3), min_size=1, max_size=20))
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


def _track_truth(speed_mps, use_phase, seed=4, seconds=6.0):
    """Feed the filter range (7 cm noise) and wrapped phase changes (0.05 rad noise) from truth."""
    rng = np.random.default_rng(seed)
    pf = make(seed)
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
    return np.abs(np.array(errs)[int(1.0 / dt):])


def test_fast_target_followed_with_phase_mm_level():
    # 1.7 m/s is beyond both channels' phase-ambiguity speed (0.72 and 0.59 m/s at 62.5 Hz)
    err = _track_truth(1.7, use_phase=True)
    assert np.median(err) < 0.005, np.median(err)
    assert np.percentile(err, 90) < 0.015


def test_phase_beats_range_only():
    with_phase = _track_truth(0.5, use_phase=True)
    without = _track_truth(0.5, use_phase=False)
    assert np.median(with_phase) < 0.3 * np.median(without)


def test_bad_arguments_raise_value_error():
    with pytest.raises(ValueError):
        make(n_particles=10).update(5, 1.0, 0.0)  # slot out of range (2 channels)
