"""Robust tracking (docs/robustness.md): hard scenes end to end, the track state, time jumps,
calibration, and the evaluation's own bookkeeping."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

import uwbphase
from uwbphase import _core
from uwbphase.calibrate import channel_offsets
from uwbphase.cli import main
from uwbphase.config import CalibrationConfig, PipelineConfig
from uwbphase.evaluate.robustness import (
    acquire_time_s,
    evaluation_mask,
    hard_scene_row,
    row_for,
)
from uwbphase.io import write_recording
from uwbphase.pipeline import TRACK_COLUMNS, TrackState


def test_evaluation_bookkeeping():
    t = np.arange(0, 5, 0.01)
    # a second after the start, and outside the occlusion plus a second
    m = evaluation_mask(t, 0.0, [(2.0, 2.5)])
    assert not m[t < 1.0].any() and not m[(t >= 2.0) & (t < 3.5)].any() and m[t >= 3.5].all()
    err = np.where(t < 0.7, 1.0, 0.01)
    assert acquire_time_s(t, err, 0.0) == pytest.approx(0.7, abs=0.011)
    assert acquire_time_s(t, np.full_like(t, 1.0), 0.0) == np.inf
    est = np.where(t < 4.0, 2.0, np.nan)  # no estimate after 4 s: off, not forgiven
    row = row_for("x", [(t, est, np.full_like(t, 2.0), 0.0, ())])
    assert row.off_percent == pytest.approx(100 * np.mean(t[t >= 1.0] >= 4.0), abs=0.5)
    assert row.medae_cm == 0.0


@pytest.mark.parametrize(
    "scene", ["fast-start", "occlusion", "reflector-elsewhere", "reflector-30cm-front"]
)
def test_hard_scenes_track_without_staying_lost(scene):
    # the bar: at most 0.5 % of the scored samples off by more than 20 cm, and the
    # target (re-)acquired within about 0.5 s (reflector-30cm-front: 15 % off before the
    # companion echoes, rust/pipeline/companions.rs)
    row = hard_scene_row(scene)
    assert row.off_percent <= 0.5, row
    assert row.reacquire_s <= 0.6, row
    assert row.medae_cm <= 1.5, row


@pytest.mark.parametrize(
    ("scene", "seed", "radar"),
    [
        ("occlusion", 7, {}),
        ("occlusion", 100, {"mount_height_m": 0.12}),
        ("occlusion", 100, {"capture_rate_hz": 250.0}),
    ],
)
def test_the_occlusion_scene_on_another_seed_and_another_radar(scene, seed, radar):
    # seed 7: a shelf echo within 2 dB of the plate is re-acquired while the plate is hidden
    # (provisional, and given back when the plate returns: was 7.4 % off); a 12 cm mount: the
    # track coasts onto clutter through the 1.5 s occlusion without a loss (a doubtful track
    # looks for the stronger plate: was 35 % off); 250 captures/s: the averages counted in
    # captures forgot twice as fast, and the track followed clutter to the end (was 42 % off;
    # time constants in seconds, rust/pipeline/clock.rs)
    from uwbphase.pipeline import track
    from uwbphase.simulator.hard import HARD_SCENES, simulate_hard
    from uwbphase.simulator.radar import RadarModel

    spec = dataclasses.replace(HARD_SCENES[scene], radar=RadarModel(**radar))
    rec, sc = simulate_hard(spec, seed)
    trk = track(rec, None, seed=seed)
    truth = rec.ground_truth.distance_at(rec.t_s)
    row = row_for(scene, [(rec.t_s, trk.distance_m, truth, float(rec.t_s[0]), sc.occlusions_s)])
    assert row.off_percent <= 0.5, row
    assert row.reacquire_s <= 0.6, row


@pytest.mark.parametrize("filter_seed", [1, 5])
def test_the_occlusion_scene_in_another_hall_at_filter_seeds_that_failed(monkeypatch, filter_seed):
    # hall 1 (other diffuse scatterers): the plate reverses while hidden for 1 s; at these
    # filter seeds the cloud came back to it at a phase alias of its velocity (about 1.3 m/s
    # off) and swung across it (2.7 and 3.5 % off); a troubled track now checks its velocity
    # against the window's line (rust/pipeline/velocity_check.rs)
    from uwbphase.pipeline import track
    from uwbphase.simulator import hard
    from uwbphase.simulator.environment import hall

    monkeypatch.setattr(hard, "HALL", hall(1))
    rec, sc = hard.simulate_hard("occlusion")
    trk = track(rec, None, seed=filter_seed)
    truth = rec.ground_truth.distance_at(rec.t_s)
    row = row_for(
        "occlusion", [(rec.t_s, trk.distance_m, truth, float(rec.t_s[0]), sc.occlusions_s)]
    )
    assert row.off_percent <= 0.5, row


def test_a_shuttle_hidden_twice_while_fast_comes_back_at_its_velocity():
    # a shuttle at 1.4 m/s hidden for 1.2 s and 0.6 s (benches/robustness_variants.py): the
    # cloud came back to the plate at a phase alias of its velocity at every filter seed
    # 0-9 (18-25 % off) before the velocity check
    from uwbphase.pipeline import track
    from uwbphase.simulator.hard import HardScene, simulate_hard
    from uwbphase.simulator.trajectories import Move, Trajectory

    legs = tuple(Move(4.8 if k % 2 == 0 else 2.0, 1.4) for k in range(5))
    scene = HardScene("v", "", Trajectory(2.0, legs, 1.0), occlusions_s=((2.5, 3.7), (6.0, 6.6)))
    rec, sc = simulate_hard(scene, 100)
    trk = track(rec, None, seed=0)
    truth = rec.ground_truth.distance_at(rec.t_s)
    row = row_for("hidden", [(rec.t_s, trk.distance_m, truth, float(rec.t_s[0]), sc.occlusions_s)])
    assert row.off_percent <= 0.5, row


def test_the_state_column_and_enum_follow_the_core():
    assert "state" in _core.CAPTURE_FIELDS and "state" in TRACK_COLUMNS
    assert [s.value for s in TrackState] == [0, 1, 2, 3]
    rec = uwbphase.simulate("traj4-shuttle", duration_s=2.0)
    trk = uwbphase.track(rec)
    assert trk.state[0] == TrackState.ACQUIRING and trk.state[-1] == TrackState.TRACKING
    # no estimate while acquiring
    assert np.all(np.isnan(trk.distance_m[trk.state == TrackState.ACQUIRING]))


def test_a_time_gap_re_acquires_instead_of_extrapolating():
    rec = uwbphase.simulate("traj1-approach", duration_s=6.0)
    # 10 s of nothing after 3 s (issue: a 10 s gap sent the filter to 12 m for ever)
    t = np.where(rec.t_s > 3.0, rec.t_s + 10.0, rec.t_s)
    gap = dataclasses.replace(rec, t_s=t)
    trk = uwbphase.track(gap)
    after = np.flatnonzero(trk.t_s > 13.0)
    assert trk.state[after[0]] == TrackState.LOST and np.isnan(trk.distance_m[after[0]])
    truth = rec.ground_truth.distance_at(rec.t_s)
    late = after[trk.t_s[after] > 13.0 + 1.0]
    assert np.nanmax(np.abs(trk.distance_m[late] - truth[late])) < 0.1
    # the paper's filter (no recovery) extrapolates, as before: reported, not hidden
    paper = uwbphase.track(gap, PipelineConfig.paper())
    assert not np.any(paper.state == TrackState.LOST)


def test_calibration_measures_and_removes_the_range_bias(tmp_path):
    rec = uwbphase.simulate("static", duration_s=4.0)
    d = float(np.median(rec.ground_truth.distance_m))
    offsets = {o.channel: o for o in channel_offsets(rec, d)}
    assert set(offsets) == {5, 9} and all(o.n > 100 for o in offsets.values())
    cal = PipelineConfig(calibration=CalibrationConfig({c: o.offset_m for c, o in offsets.items()}))

    def stage_a_bias_m(cfg: PipelineConfig, channel: int) -> float:
        cfg = cfg.replace(cfar=dataclasses.replace(cfg.cfar, side_ratio=0))
        trk = uwbphase.track(rec, cfg, stages="A")
        z = trk.coarse_distance_m[(trk.channel == channel) & trk.detected]
        return abs(float(np.median(z)) - d)

    # channel 9's coarse ranges are biased by centimetres (6 cm on this scene); calibrated,
    # both channels are within 5 mm
    assert stage_a_bias_m(PipelineConfig(), 9) > 0.02
    for c in (5, 9):
        assert stage_a_bias_m(cal, c) < 0.005, c
    # the command writes a fragment that --config takes
    path = tmp_path / "static.h5"
    write_recording(path, rec)
    out = tmp_path / "cal.toml"
    assert main(["calibrate", str(path), "--distance", str(d), "-o", str(out), "-q"]) == 0
    loaded = uwbphase.load_config(out)
    assert loaded.calibration.range_offset_m.keys() == {5, 9}
    assert tomllib.loads(out.read_text())["calibration"]["range_offset_m"]
    # a wrong distance is a one-line error naming the file
    assert main(["calibrate", str(path), "--distance", "9.5", "-o", str(out), "-q"]) == 2


def test_the_ranger_parameters_are_listed_once():
    # the core's table (rust/py/ranger_params.rs) is what config.py fills, key for key
    keys = set(PipelineConfig().core_kwargs([5, 9]))
    assert keys == set(_core.RANGER_PARAMS)
    assert keys == set(PipelineConfig.paper().core_kwargs([5]))
    with pytest.raises(uwbphase.InputError, match="unknown key"):
        _core.Ranger(
            [5],
            [6.4896e9],
            [0.186, 0, 0.181],
            [0, 0, 0],
            1e-9,
            "ABCD",
            {**PipelineConfig().core_kwargs([5]), "nonsense": 1},
            seed=0,
        )
    params = PipelineConfig().core_kwargs([5])
    del params["max_gap_s"]
    with pytest.raises(uwbphase.InputError, match="missing max_gap_s"):
        _core.Ranger([5], [6.4896e9], [0.186, 0, 0.181], [0, 0, 0], 1e-9, "ABCD", params, seed=0)


def test_a_bad_row_in_a_batch_leaves_the_state_untouched():
    rec = uwbphase.simulate("traj1-approach", duration_s=1.0)
    ranger = uwbphase.Ranger.for_recording(rec)
    cir = rec.cir.astype(np.complex128)
    cir[50, 3] = np.nan
    with pytest.raises(uwbphase.InputError, match="row 50"):
        ranger.process_batch(cir, rec.fp_index, rec.channel, rec.t_s)
    # nothing ran: the same ranger then gives what a fresh one gives
    fresh = uwbphase.Ranger.for_recording(rec)
    a = ranger.process_batch(rec.cir[:10], rec.fp_index[:10], rec.channel[:10], rec.t_s[:10])
    b = fresh.process_batch(rec.cir[:10], rec.fp_index[:10], rec.channel[:10], rec.t_s[:10])
    np.testing.assert_array_equal(a["distance_m"], b["distance_m"])
