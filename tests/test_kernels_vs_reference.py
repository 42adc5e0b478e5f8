"""Property tests: every compiled kernel against its numpy twin (python/uwbphase/reference.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy import stats
from scipy.interpolate import CubicSpline

from uwbphase import _core, reference
from uwbphase._core import _testing
from uwbphase.geometry import bistatic_path_m, distance_from_path_m
from uwbphase.phase import wrap_rad

finite = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)
cir_lengths = st.integers(2, 80)
factors = st.integers(1, 8)


@st.composite
def complex_cirs(draw, min_len=2, max_len=80):
    m = draw(st.integers(min_len, max_len))
    re = draw(arrays(np.float64, m, elements=finite))
    im = draw(arrays(np.float64, m, elements=finite))
    return re + 1j * im


@st.composite
def realistic_cirs(draw, m_min=20, m_max=60):
    """Noise plus a few pulses: what a CIR looks like (for CFAR/LOS comparisons)."""
    m = draw(st.integers(m_min, m_max))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    x = np.arange(m)
    cir = rng.normal(size=m) + 1j * rng.normal(size=m)
    for _ in range(draw(st.integers(1, 4))):
        pos = rng.uniform(2, m - 3)
        amp = rng.uniform(3, 60) * np.exp(1j * rng.uniform(-np.pi, np.pi))
        cir += amp * np.sinc(0.5 * (x - pos)) * np.exp(-(((x - pos) / 3.0) ** 2))
    return cir


@given(complex_cirs(), factors)
def test_upsample_matches_scipy_natural_spline(cir, factor):
    m = cir.size
    xs = np.arange((m - 1) * factor + 1) / factor
    expected = CubicSpline(np.arange(m), cir, bc_type="natural")(xs)
    got = _core.upsample(np.ascontiguousarray(cir), factor)
    assert got.shape == ((m - 1) * factor + 1,)
    scale = max(np.max(np.abs(expected)), 1e-300)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * scale)


@given(st.integers(1, 6), cir_lengths, factors, st.integers(0, 2**32 - 1))
def test_upsample_2d_rows_equal_1d_and_reference(n, m, factor, seed):
    rng = np.random.default_rng(seed)
    cirs = rng.normal(size=(n, m)) + 1j * rng.normal(size=(n, m))
    got = _core.upsample(cirs, factor)
    for i in range(n):
        np.testing.assert_array_equal(got[i], _core.upsample(np.ascontiguousarray(cirs[i]), factor))
    np.testing.assert_allclose(got, reference.upsample(cirs, factor), rtol=1e-9, atol=1e-12)


def test_upsample_passes_through_knots_and_keeps_lines():
    line = (np.arange(10) * (2.0 - 0.5j)).astype(np.complex128)
    up = _core.upsample(line, 4)
    np.testing.assert_allclose(up, np.arange(37) / 4 * (2.0 - 0.5j), atol=1e-12)
    cir = np.exp(1j * np.arange(7.0))
    np.testing.assert_allclose(_core.upsample(cir, 3)[::3], cir, atol=1e-12)


@pytest.mark.parametrize("bad", [np.zeros(1, complex), np.zeros((2, 1), complex)])
def test_upsample_rejects_short_cirs(bad):
    with pytest.raises(ValueError):
        _core.upsample(bad, 4)


def test_upsample_rejects_bad_factor():
    with pytest.raises((ValueError, OverflowError)):
        _core.upsample(np.zeros(5, complex), 0)


@given(
    arrays(np.float64, st.integers(1, 300), elements=st.floats(0, 1e4)),
    st.integers(0, 8),
    st.integers(1, 30),
)
def test_cfar_noise_matches_reference(mag, guard, ref):
    got = _testing.cfar_noise(mag, guard, ref)
    expected = reference.cfar_noise(mag, guard, ref)
    fin = np.isfinite(expected)
    assert np.array_equal(np.isfinite(got), fin)
    np.testing.assert_allclose(got[fin], expected[fin], rtol=1e-9, atol=1e-9)


def brute_force_side_noise(a, g, r, ratio):
    """CfarWorkspace::choose_sides cell by cell: with both windows present and one mean over
    ratio x the other, the smaller mean; else the cell average (+inf without cells). Also
    returns the least relative margin |hi - ratio lo| / hi of the test."""
    n = a.size
    out = np.empty(n)
    margin = np.inf
    for k in range(n):
        lag = a[max(k - g - r, 0) : max(k - g, 0)]
        lead = a[min(k + g + 1, n) : min(k + g + r + 1, n)]
        both = np.concatenate([lag, lead])
        out[k] = both.mean() if both.size else np.inf
        if lag.size and lead.size:
            lo, hi = sorted((lag.mean(), lead.mean()))
            if hi > 0:
                margin = min(margin, abs(hi - ratio * lo) / hi)
            if hi > ratio * lo:
                out[k] = lo
    return out, margin


@given(
    arrays(np.float64, st.integers(1, 200), elements=st.floats(0, 1e4)),
    st.integers(0, 8),
    st.integers(1, 30),
    st.floats(1.01, 20.0),
)
def test_cfar_side_test_is_the_mean_ratio_rule(mag, guard, ref, ratio):
    expected, margin = brute_force_side_noise(mag, guard, ref, ratio)
    # a mean ratio within rounding of the threshold may go either way: skip such draws
    assume(margin > 1e-9)
    got = reference.cfar_noise(mag, guard, ref, ratio)
    fin = np.isfinite(expected)
    assert np.array_equal(np.isfinite(got), fin)
    np.testing.assert_allclose(got[fin], expected[fin], rtol=1e-9, atol=1e-6)
    # off: 0 (the default), a ratio <= 1 or NaN is cell averaging, as the core's
    ca = _testing.cfar_noise(mag, guard, ref)
    for off in (0.0, 1.0, math.nan):
        np.testing.assert_allclose(
            reference.cfar_noise(mag, guard, ref, off)[fin], ca[fin], rtol=1e-9, atol=1e-9
        )


def test_cfar_side_test_unmasks_a_target_next_to_a_strong_peak():
    # the LOS at cell 40, a target 3 bins (12 cells) after it, 40 times weaker
    a = 1.0 + 0.1 * (np.arange(200) * 37 % 11)
    a[40], a[52] = 500.0, 12.0
    u = a.astype(np.complex128)
    ca = reference.cfar_detect(u, 4, 1, 6, 1.7, 1)
    side = reference.cfar_detect(u, 4, 1, 6, 1.7, 1, side_ratio=4.0)
    assert 52 not in ca.index and 52 in side.index
    # homogeneous noise far from the LOS: unchanged
    assert reference.cfar_noise(a, 4, 24, 4.0)[150] == reference.cfar_noise(a, 4, 24)[150]


@given(
    realistic_cirs(),
    st.sampled_from([1, 2, 4]),
    st.integers(0, 2),
    st.integers(2, 8),
    st.floats(1.2, 3.0),
    st.sampled_from([1, 2, 3]),
)
def test_cfar_detect_matches_reference_away_from_threshold(
    cir, factor, guard, ref, threshold, smoothing
):
    up = reference.upsample(cir, factor)
    a = reference.smooth(np.abs(up), smoothing)
    noise = reference.cfar_noise(a, guard * factor, ref * factor)
    # detections are compared away from the threshold: skip draws with a peak within 1e-6
    ratio = a / noise
    assume(np.all(np.abs(ratio - threshold) > 1e-6))
    got = _core.cfar_detect(up, factor, guard, ref, threshold, smoothing)
    exp = reference.cfar_detect(up, factor, guard, ref, threshold, smoothing)
    np.testing.assert_array_equal(got["index"], exp.index)
    np.testing.assert_allclose(got["position_bins"], exp.position_bins, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got["value"], exp.value, rtol=1e-12)
    np.testing.assert_allclose(got["amplitude"], exp.amplitude, rtol=1e-12)
    np.testing.assert_allclose(got["noise"], exp.noise, rtol=1e-9)
    np.testing.assert_allclose(got["snr_db"], exp.snr_db, rtol=1e-9, atol=1e-9)


def test_cfar_finds_single_peak_at_fractional_position():
    m, pos = 50, 23.3
    x = np.arange(m)
    cir = 100 * np.sinc(0.5 * (x - pos)) * np.exp(-(((x - pos) / 3.0) ** 2)) + 0.5
    det = _core.cfar_detect(reference.upsample(cir, 4), 4, 1, 6, 1.7, 1)
    best = np.argmax(det["snr_db"])
    assert abs(det["position_bins"][best] - pos) < 0.05
    assert det["snr_db"][best] > 15


@given(realistic_cirs(), st.sampled_from([1, 4]), st.one_of(st.just(math.nan), st.floats(0, 60)))
def test_find_los_matches_reference(cir, factor, fp):
    up = reference.upsample(cir, factor)
    a = np.abs(up)
    # ties in argmax are implementation-defined only when two cells are equal: skip those
    assume(np.unique(a).size == a.size)
    got = _core.find_los(up, factor, fp, 2.0, 4.0, 0.5)
    exp = reference.find_los(up, factor, fp, 2.0, 4.0, 0.5)
    assert got[0] == exp[0]
    assert got[1] == pytest.approx(exp[1], abs=1e-12)


positions = arrays(np.float64, 3, elements=st.floats(-0.5, 0.5))


@given(arrays(np.float64, st.integers(1, 50), elements=st.floats(0.6, 20.0)), positions, positions)
def test_geometry_matches_numpy(d, tx, rx):
    np.testing.assert_allclose(
        _testing.bistatic_path_m(d, tx, rx), bistatic_path_m(d, tx, rx), rtol=1e-12
    )
    path = bistatic_path_m(d, tx, rx)
    np.testing.assert_allclose(
        _testing.distance_from_path_m(path, tx, rx), distance_from_path_m(path, tx, rx), rtol=1e-12
    )


@given(
    arrays(np.float64, st.integers(1, 50), elements=st.floats(-100, 100)),
    st.floats(0.01, 3),
    st.floats(-20, 20),
)
def test_confidence_matches_reference(snr, slope, mid):
    np.testing.assert_allclose(
        _core.confidence(snr, slope, mid),
        reference.confidence(snr, slope, mid),
        rtol=1e-12,
        atol=1e-300,
    )


particle_counts = st.integers(1, 400)


@given(particle_counts, st.floats(0, 0.1), st.integers(0, 2**32 - 1))
def test_pf_predict_matches_reference(n, dt, seed):
    rng = np.random.default_rng(seed)
    d, v, ed, ev = (
        rng.normal(3, 1, n),
        rng.normal(0, 1, n),
        rng.normal(0, 0.01, n),
        rng.normal(0, 0.1, n),
    )
    gd, gv = _testing.pf_predict(d, v, dt, ed, ev)
    rd, rv = reference.pf_predict(d, v, dt, ed, ev)
    np.testing.assert_allclose(gd, rd, rtol=1e-14)
    np.testing.assert_allclose(gv, rv, rtol=1e-14)


@given(
    particle_counts,
    st.integers(1, 5),
    st.floats(0.01, 0.5),
    st.sampled_from([0.0, 1.0, 2.5, 3.0, 7.0]),
    st.integers(0, 2**32 - 1),
)
def test_pf_range_mixture_matches_reference(n, k, sigma, dof, seed):
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.5, 8, n)
    z = rng.uniform(0.5, 8, k)
    w = rng.uniform(0.01, 1.0, k)
    got = _testing.pf_log_likelihood_range(d, z, w, sigma, dof)
    np.testing.assert_allclose(
        got, reference.pf_log_likelihood_range(d, z, w, sigma, dof), rtol=1e-10, atol=1e-9
    )
    if k == 1:
        # one candidate: the paper's Gaussian (dof 0) or scipy's Student-t
        if dof == 0:
            exp = -0.5 * ((d - z[0]) / sigma) ** 2 - math.log(sigma * math.sqrt(2 * math.pi))
        else:
            exp = stats.t.logpdf(d, dof, loc=z[0], scale=sigma)
        np.testing.assert_allclose(got, exp, rtol=1e-10, atol=1e-9)
    # weights only matter relative to each other
    np.testing.assert_allclose(
        _testing.pf_log_likelihood_range(d, z, 7.0 * w, sigma, dof), got, rtol=1e-12, atol=1e-12
    )


def test_pf_range_mixture_edges():
    d = np.linspace(1.0, 3.0, 7)
    empty = np.zeros(0)
    np.testing.assert_array_equal(_testing.pf_log_likelihood_range(d, empty, empty, 0.07, 3.0), 0.0)
    for z, w in [
        ([1.0], [0.0]),
        ([1.0], [-1.0]),
        ([1.0, 2.0], [1.0]),
        ([np.nan], [1.0]),
        (np.ones(17), np.ones(17)),
    ]:
        with pytest.raises(ValueError):
            _testing.pf_log_likelihood_range(
                d, np.asarray(z, float), np.asarray(w, float), 0.07, 3.0
            )
    with pytest.raises(ValueError):
        _testing.pf_log_likelihood_range(d, np.ones(1), np.ones(1), 0.07, -1.0)


@given(
    particle_counts,
    st.floats(-math.pi, math.pi),
    st.sampled_from([0.04618, 0.03753]),
    st.floats(0.01, 1.0),
    st.integers(0, 2**32 - 1),
)
def test_pf_phase_likelihood_matches_reference(n, dphi, lam, sigma, seed):
    rng = np.random.default_rng(seed)
    d = rng.uniform(1, 6, n)
    prev = d + rng.normal(0, 0.02, n)
    prev[rng.random(n) < 0.1] = np.nan
    tx, rx = np.array([0.186, 0, 0.181]), np.zeros(3)
    got = _testing.pf_log_likelihood_phase(d, prev, dphi, lam, sigma, tx, rx)
    exp = reference.pf_log_likelihood_phase(d, prev, dphi, lam, sigma, tx, rx)
    # the wrapped residual is compared modulo 2 pi through the likelihood: both must agree
    # except where the residual sits on the +-pi seam (tie of two equal values)
    pred = (
        -2
        * np.pi
        * (bistatic_path_m(d, tx, rx) - bistatic_path_m(np.where(np.isnan(prev), d, prev), tx, rx))
        / lam
    )
    seam = np.abs(np.abs(wrap_rad(dphi - pred)) - np.pi) < 1e-9
    np.testing.assert_allclose(got[~seam], exp[~seam], rtol=1e-9, atol=1e-9)


@given(arrays(np.float64, st.integers(1, 500), elements=st.floats(-1e6, 50)))
def test_pf_normalize_matches_reference_and_invariants(log_w):
    w, ess = _testing.pf_normalize(log_w)
    rw, ress = reference.pf_normalize(log_w)
    assert np.all(np.isfinite(w))
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    assert 1.0 - 1e-9 <= ess <= log_w.size + 1e-9
    np.testing.assert_allclose(w, rw, rtol=1e-9, atol=1e-300)
    assert ess == pytest.approx(ress, rel=1e-9)


def test_pf_normalize_survives_a_far_outlier():
    # one wrong CFAR peak 3 m away must not turn every weight into 0/0
    d = np.linspace(1.9, 2.1, 1000)
    ll = _testing.pf_log_likelihood_range(d, np.array([5.0]), np.array([1.0]), 0.07, 0.0)
    w, ess = _testing.pf_normalize(ll)
    assert np.all(np.isfinite(w)) and w.sum() == pytest.approx(1.0)
    assert ess >= 1.0


@given(
    arrays(np.float64, st.integers(1, 500), elements=st.floats(0, 1)),
    st.floats(0, 1, exclude_max=True),
)
def test_systematic_resample_index_for_index(raw_w, u0):
    assume(raw_w.sum() > 1e-9)
    w = raw_w / raw_w.sum()
    got = _testing.pf_systematic_resample(w, u0)
    # the same rounding on both sides: equal everywhere, edges included
    np.testing.assert_array_equal(got, reference.pf_systematic_resample(w, u0))
    assert got.min() >= 0 and got.max() < w.size
    assert np.all(np.diff(got) >= 0)
    # and the textbook pointers (u0 + j) / N wherever no pointer sits on an edge
    cs = np.cumsum(w)
    ptr = (u0 + np.arange(w.size)) / w.size
    textbook = np.minimum(np.searchsorted(cs, ptr, side="right"), w.size - 1)
    edge = np.min(np.abs(ptr[:, None] - cs[None, :]), axis=1) < 1e-12
    np.testing.assert_array_equal(got[~edge], textbook[~edge])


@given(st.integers(1, 300), st.integers(0, 2**32 - 1), st.floats(0, 1, exclude_max=True))
def test_systematic_resample_counts_within_one_of_expectation(n, seed, u0):
    w = np.random.default_rng(seed).dirichlet(np.ones(n))
    counts = np.bincount(_testing.pf_systematic_resample(w, u0), minlength=n)
    assert counts.sum() == n
    assert np.all(np.abs(counts - n * w) < 1.0 + 1e-9)


def test_speed_of_light_agrees():
    from uwbphase.constants import SPEED_OF_LIGHT_AIR_MPS

    assert _core.SPEED_OF_LIGHT_AIR_MPS == pytest.approx(SPEED_OF_LIGHT_AIR_MPS, rel=1e-15)
