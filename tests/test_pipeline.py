"""The ranging pipeline end to end on a synthetic target; streaming == batch; Rust == numpy."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from synthetic import point_target_recording, smooth_motion
from uwbphase import _core, reference
from uwbphase.config import (
    CfarConfig,
    FilterConfig,
    PhaseConfig,
    PipelineConfig,
    TrackingConfig,
)
from uwbphase.errors import InputError
from uwbphase.io import write_recording
from uwbphase.pipeline import Estimate, Ranger, track


@pytest.fixture(scope="module")
def rec():
    return point_target_recording(smooth_motion, duration_s=12.0, seed=3)


def abs_errors_cm(trk, rec, skip_s=1.0):
    truth = rec.ground_truth.distance_at(trk.t_s)
    keep = (trk.t_s >= skip_s) & np.isfinite(trk.distance_m) & np.isfinite(truth)
    return 100 * np.abs(trk.distance_m[keep] - truth[keep])


def test_full_pipeline_tracks_with_cm_error_and_beats_cfar(rec):
    full = abs_errors_cm(track(rec, stages="ABCD", seed=1), rec)
    cfar = abs_errors_cm(track(rec, stages="A"), rec)
    assert full.size > 1000
    assert np.median(full) < 1.0, np.median(full)
    assert np.median(full) < np.median(cfar)
    assert np.std(full) < np.std(cfar)


def test_phase_improves_on_range_only_filter(rec):
    # relative motion from the phase: far less capture-to-capture jitter, no worse absolutely
    def signed(trk):
        e = trk.distance_m - rec.ground_truth.distance_at(trk.t_s)
        return e[(trk.t_s >= 1.0) & np.isfinite(e)]

    paper = PipelineConfig.paper()
    ad = signed(track(rec, paper, stages="AD", seed=1))
    abd = signed(track(rec, paper, stages="ABD", seed=1))
    # the paper's filter: the phase locks the relative motion
    assert np.std(np.diff(abd)) < 0.3 * np.std(np.diff(ad))
    # the default filter trades some of that lock for a range-correctable absolute offset
    ad = signed(track(rec, stages="AD", seed=1))
    abd = signed(track(rec, stages="ABD", seed=1))
    assert np.std(np.diff(abd)) < 0.8 * np.std(np.diff(ad))
    assert np.median(np.abs(abd)) < 1.1 * np.median(np.abs(ad))


def test_streaming_equals_batch_for_the_same_seed(rec, tmp_path):
    ranger = Ranger.for_recording(rec, stages="ABCD", seed=7)
    rows = [
        ranger.process(rec.cir[i], rec.fp_index[i], int(rec.channel[i]), rec.t_s[i])
        for i in range(400)
    ]
    path = tmp_path / "r.h5"
    write_recording(path, rec.select(np.arange(400)))
    batch = track(path, stages="ABCD", seed=7, chunk_size=64)
    np.testing.assert_array_equal([r.distance_m for r in rows], batch.distance_m)
    np.testing.assert_array_equal([r.velocity_mps for r in rows], batch.velocity_mps)
    np.testing.assert_array_equal([r.phase_used for r in rows], batch.phase_used)
    assert rows[-1].contributed.startswith("A") and rows[-1].contributed.endswith("D")
    # every streaming field is the batch's, name for name (the tuple order is the core's)
    out = ranger._core.process_batch(
        rec.cir[400:402], rec.fp_index[400:402], rec.channel[400:402], rec.t_s[400:402]
    )
    assert Estimate._fields[:-1] == _core.CAPTURE_FIELDS == tuple(out)
    # the public batch call keeps complex128 as process does, and rejects, not wraps, channels
    pair = slice(400, 402)
    twin = Ranger.for_recording(rec, stages="ABCD", seed=7)
    wide = twin.process_batch(
        rec.cir[pair].astype(np.complex128), rec.fp_index[pair], rec.channel[pair], rec.t_s[pair]
    )
    singles = [
        Ranger.for_recording(rec, stages="ABCD", seed=7).process(
            rec.cir[i].astype(np.complex128), rec.fp_index[i], int(rec.channel[i]), rec.t_s[i]
        )
        for i in (400,)
    ]
    assert wide["phase_rad"][0] == singles[0].phase_rad
    with pytest.raises(InputError, match="261"):
        twin.process_batch(rec.cir[pair], rec.fp_index[pair], np.array([5, 261]), rec.t_s[pair])
    for name in ("t_s", "channel", "coarse_distance_m", "snr_db", "std_m", "dphi_rad"):
        np.testing.assert_array_equal([getattr(r, name) for r in rows], getattr(batch, name))


def test_seed_makes_runs_repeatable(rec):
    a = track(rec.select(np.arange(300)), seed=11)
    b = track(rec.select(np.arange(300)), seed=11)
    c = track(rec.select(np.arange(300)), seed=12)
    np.testing.assert_array_equal(a.distance_m, b.distance_m)
    assert not np.array_equal(a.distance_m, c.distance_m)


def test_stage_a_matches_numpy_reference(rec):
    sub = rec.select(np.arange(200))
    trk = track(sub, stages="A")
    rows = reference.ReferenceRanger.for_recording(sub, "A").process_recording(sub)
    for name in (
        "los_position_bins",
        "target_position_bins",
        "coarse_distance_m",
        "snr_db",
        "confidence",
    ):
        np.testing.assert_allclose(
            getattr(trk, name), [r[name] for r in rows], rtol=1e-6, atol=1e-9, err_msg=name
        )
    # phases compared modulo 2 pi
    d = np.angle(np.exp(1j * (trk.dphi_rad - np.array([r["dphi_rad"] for r in rows]))))
    assert np.nanmax(np.abs(d)) < 1e-6
    np.testing.assert_array_equal(trk.detected, [r["detected"] for r in rows])


def test_numpy_reference_pipeline_also_tracks(rec):
    sub = rec.select(np.arange(600))
    ref = reference.ReferenceRanger.for_recording(sub, "ABCD", seed=2)
    est = np.array([row["distance_m"] for row in ref.process_recording(sub)])
    truth = sub.ground_truth.distance_at(sub.t_s)
    err = np.abs(est - truth)[sub.t_s > 1.0]
    assert np.median(err) < 0.01


def test_channel_subset_and_errors(rec):
    sub = rec.select(np.arange(200))
    only5 = track(sub, channels=[5])
    assert set(np.unique(only5.channel)) == {5} and len(only5) == 100
    with pytest.raises(InputError, match="not in the recording"):
        track(sub, channels=[7])
    with pytest.raises(InputError):
        track(sub, stages="BD")
    with pytest.raises(InputError):
        track(sub, method="magic")
    ranger = Ranger.for_recording(sub)
    with pytest.raises(InputError):
        ranger.process(sub.cir[0][:1], 0.0, 5, 0.0)
    with pytest.raises(InputError, match="channel 3"):
        ranger.process(sub.cir[0], 0.0, 3, 0.0)
    with pytest.raises(InputError, match="cir_sample_period_s"):
        Ranger(sub.channels, sub.tx_position_m, sub.rx_position_m, -1.0)
    bad = sub.cir[0].copy()
    bad[7] = np.nan
    with pytest.raises(InputError, match="finite"):
        ranger.process(bad, 0.0, 5, 0.0)
    with pytest.raises(InputError, match="1-D"):
        ranger.process(sub.cir[:2], 0.0, 5, 0.0)
    # anything array-like is taken (as complex128), and gives what the complex64 array gives
    twin = Ranger.for_recording(sub)
    a = ranger.process(sub.cir[0].tolist(), sub.fp_index[0], 5, sub.t_s[0])
    b = twin.process(sub.cir[0], sub.fp_index[0], 5, sub.t_s[0])
    assert a.coarse_distance_m == pytest.approx(b.coarse_distance_m, abs=1e-6)


def test_nan_fp_index_still_finds_los(rec):
    sub = rec.select(np.arange(300))
    with_fp = track(sub, stages="A")
    no_fp = track(dataclasses.replace(sub, fp_index=np.full(sub.n_captures, np.nan)), stages="A")
    np.testing.assert_allclose(no_fp.coarse_distance_m, with_fp.coarse_distance_m, atol=1e-9)


def test_giurea_baseline_runs_and_ranges(rec):
    sub = rec.select(np.arange(400))
    trk = track(sub, method="giurea")
    truth = sub.ground_truth.distance_at(trk.t_s)
    assert trk.method == "giurea" and np.all(np.isnan(trk.velocity_mps))
    assert np.nanmedian(np.abs(trk.distance_m - truth)) < 0.15


def test_paper_preset_equals_the_explicit_paper_values(rec):
    sub = rec.select(np.arange(300))
    explicit = PipelineConfig(
        cfar=CfarConfig(side_ratio=0),
        filter=FilterConfig(
            range_dof=0.0,
            range_candidates=1,
            offset_std_m=0.0,
            init_window_s=0.0,
            range_outlier_weight=0,
        ),
        phase=PhaseConfig(
            association_gate_m=0.0,
            continuity_bins=float("inf"),
            soft_gating=False,
            outlier_weight=0,
        ),
        tracking=TrackingConfig(max_speed_mps=float("inf"), recovery=False),
    )
    a = track(sub, config=PipelineConfig.paper(), seed=5)
    b = track(sub, config=explicit, seed=5)
    np.testing.assert_array_equal(a.distance_m, b.distance_m)
    # the paper starts on the first coarse range; the default waits for the acquisition
    assert np.isfinite(a.distance_m[0])
    d = track(sub, seed=5)
    assert np.isnan(d.distance_m[0]) and np.isfinite(d.distance_m[-1])


def _wrong_first_peak_recording():
    # the first 3 captures see a wrong peak 1.2 m further away, then the target at 2.5 m
    def dist(t):
        t = np.asarray(t)
        return np.where(t < 0.02, 3.7, 2.5)

    return point_target_recording(dist, duration_s=1.5, seed=2)


def _first_estimates(r, cfg, impl):
    """distance, velocity and state per capture of one implementation (seed 1)."""
    if impl == "rust":
        out = track(r, config=cfg, seed=1)
        return out.distance_m, out.velocity_mps, out.state
    rows = reference.ReferenceRanger.for_recording(r, "ABCD", cfg, seed=1).process_recording(r)
    return tuple(
        np.array([row[k] for row in rows]) for k in ("distance_m", "velocity_mps", "state")
    )


def test_acquisition_ignores_a_wrong_first_peak_and_starts_on_a_full_window():
    r = _wrong_first_peak_recording()
    # without the CFAR side test: the LOS's first sidelobe of this synthetic pulse (2.7 bins
    # after it, ~0.6 m) stays masked (see the xfail test below)
    cfg = PipelineConfig(cfar=CfarConfig(side_ratio=0.0))
    # the fit starts once the 0.5 s window spans 90 % of its length
    full = int(np.flatnonzero(r.t_s - r.t_s[0] >= 0.9 * cfg.filter.init_window_s)[0])
    for impl in ("rust", "numpy"):
        dm, vm, state = _first_estimates(r, cfg, impl)
        first = int(np.flatnonzero(np.isfinite(dm))[0])
        assert first == full, (impl, r.t_s[first])
        assert abs(dm[first] - 2.5) < 0.05, (impl, dm[first])
        assert abs(vm[first]) < 0.2, (impl, vm[first])
        # acquiring before, tracking from the start on
        assert np.all(state[:first] == 0) and state[first] == 1, impl
    # the paper starts on the outlier
    paper = track(r, config=PipelineConfig.paper(), seed=1)
    assert abs(paper.distance_m[0] - 3.7) < 0.3


@pytest.mark.parametrize("impl", ["rust", "numpy"])
def test_default_acquisition_of_a_static_target_is_not_the_los_sidelobe(impl):
    # with the default CFAR side test the LOS's first sidelobe (a robot-fixed echo at ~0.6 m,
    # in every capture) outweighs the static target in the fit; a static line that near the
    # LOS gives way to the supported line elsewhere (the fixed-echo map has not learnt yet)
    dm, _, _ = _first_estimates(_wrong_first_peak_recording(), PipelineConfig(), impl)
    first = int(np.flatnonzero(np.isfinite(dm))[0])
    assert abs(dm[first] - 2.5) < 0.05, dm[first]
