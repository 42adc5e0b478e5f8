"""Experiment runner, report and figures, on synthetic recordings with a fake tracker (and on
the real pipeline when the compiled core and the simulator are available)."""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest

from uwbphase.evaluate.experiments import (
    CHANNEL_CONFIGURATIONS,
    MAIN_CONFIGURATIONS,
    Configuration,
    decimation_mask,
    decimation_rates,
    run_experiments,
)
from uwbphase.evaluate.metrics import ErrorStats, track_errors
from uwbphase.evaluate.report import main_table_text, reading, write_report
from uwbphase.io import GroundTruth, Recording, write_recording

ALL = MAIN_CONFIGURATIONS + CHANNEL_CONFIGURATIONS


def make_recording(
    duration_s: float = 6.0, speed_mps: float = 0.4, name: str = "synthetic", hold_s: float = 1.0
) -> Recording:
    """Interleaved ch 5 / ch 9 at 125 Hz, tiny CIRs, truth: hold then constant speed."""
    n = int(duration_s * 125)
    t = np.arange(n) / 125.0
    ch = np.where(np.arange(n) % 2 == 0, 5, 9).astype(np.uint8)
    cir = np.ones((n, 4), dtype=np.complex64)
    gt_t = np.arange(0.0, duration_s, 0.01)
    gt_d = 2.0 + speed_mps * np.clip(gt_t - hold_s, 0.0, None)
    return Recording(
        t,
        ch,
        cir,
        np.full(n, 1.0),
        {5: 6489.6e6, 9: 7987.2e6},
        1.0016e-9,
        np.array([0.186, 0.0, 0.181]),
        np.zeros(3),
        name,
        GroundTruth(gt_t, gt_d),
    )


def fake_track(rec, config=None, *, stages="ABCD", method="pipeline", channels=None, seed=0):
    """Truth plus noise: deterministic for giurea / A, seeded otherwise; per-config scale."""
    keep = np.ones(rec.n_captures, bool) if channels is None else np.isin(rec.channel, channels)
    t = rec.t_s[keep]
    truth = rec.ground_truth.distance_at(t)
    scale = {"giurea": 0.08, "A": 0.06, "AD": 0.02, "ABD": 0.015, "ABCD": 0.01}[
        "giurea" if method == "giurea" else stages
    ]
    det = method == "giurea" or stages == "A"
    rng = np.random.default_rng(12345 if det else 1000 + seed)
    d = truth + scale * rng.standard_normal(t.size)
    d[:20] = np.nan  # not initialised yet
    return SimpleNamespace(t_s=t, distance_m=d)


def test_decimation_keeps_pairs_and_halves_each_channel():
    m = decimation_mask(12)
    np.testing.assert_array_equal(np.flatnonzero(m), [0, 1, 4, 5, 8, 9])
    rec = make_recording(4.0)
    rates = decimation_rates(rec.t_s, rec.channel)
    assert rates["before_hz"][5] == pytest.approx(62.5)
    assert rates["before_hz"][9] == pytest.approx(62.5)
    assert rates["after_hz"][5] == pytest.approx(31.25, rel=1e-3)
    assert rates["after_hz"][9] == pytest.approx(31.25, rel=1e-3)
    kept = rec.channel[decimation_mask(rec.n_captures)]
    assert (kept == 5).sum() == (kept == 9).sum()


def test_runs_seeds_and_pooling():
    recs = [make_recording(5.0, 0.3, "a"), make_recording(6.0, 0.9, "b")]
    res = run_experiments(recs, ALL, runs=3, names=["a", "b"], workers=1, track_fn=fake_track)
    for (_r, c), jobs in res.jobs.items():
        cfg = res.configs[c]
        assert [j.seed for j in jobs] == ([0] if cfg.deterministic else [0, 1, 2]), cfg.label
    # pooled stats == stats of the concatenated per-run errors, recomputed by hand
    ci = res.config_index("ABCD")
    pooled = []
    for r, rec in enumerate(recs):
        for seed in range(3):
            tr = fake_track(rec, stages="ABCD", seed=seed)
            e = track_errors(
                tr.t_s, tr.distance_m, rec.ground_truth.t_s, rec.ground_truth.distance_m
            )
            pooled.append(e.valid_error_m)
        assert res.stats(ci, [r]).n > 0
    expect = ErrorStats.from_errors(np.concatenate(pooled))
    assert res.stats(ci) == expect
    # ordering: noisier configurations have larger errors
    med = {c.key: res.stats(i).medae_cm for i, c in enumerate(res.configs)}
    assert med["giurea"] > med["A"] > med["AD"] > med["ABD"] > med["ABCD"]
    # channel configs only see their channel; decimation halves the rows
    n_full = res.stats(ci).n
    assert res.stats(res.config_index("ch5")).n < n_full
    assert res.stats(res.config_index("ch59_62hz")).n == pytest.approx(n_full / 2, rel=0.05)
    # the faster recording is the high-speed one; fine motion only from metadata (none here)
    assert res.recordings[res.high_speed].name == "b"
    assert res.fine_motion is None
    summary = res.summary()
    assert set(summary["main"]) == {c.key for c in MAIN_CONFIGURATIONS}
    assert set(summary["channel_ablation"]) == {"ch5", "ch9", "ch59_62hz"}
    assert summary["high_speed"]["above_all"]["ABCD"]["n"] > 0


def test_serial_equals_parallel(tmp_path):
    recs = [make_recording(4.0, 0.5, "a"), make_recording(4.0, 0.8, "b")]
    paths = []
    for rec in recs:
        p = tmp_path / f"{rec.source}.h5"
        write_recording(p, rec)
        paths.append(str(p))
    cfgs = (MAIN_CONFIGURATIONS[1], MAIN_CONFIGURATIONS[4], CHANNEL_CONFIGURATIONS[2])
    serial = run_experiments(paths, cfgs, runs=2, workers=1, track_fn=fake_track)
    parallel = run_experiments(paths, cfgs, runs=2, workers=2, track_fn=fake_track)
    inmem = run_experiments(recs, cfgs, runs=2, names=["a", "b"], workers=2, track_fn=fake_track)
    for other in (parallel, inmem):
        assert serial.jobs.keys() == other.jobs.keys()
        for k in serial.jobs:
            for a, b in zip(serial.jobs[k], other.jobs[k], strict=True):
                assert a.seed == b.seed
                np.testing.assert_array_equal(a.error_m, b.error_m)
                np.testing.assert_array_equal(a.distance_m, b.distance_m)
        assert serial.summary()["main"] == other.summary()["main"]


def test_missing_ground_truth_is_refused():
    rec = make_recording(2.0)
    bare = dataclasses.replace(rec, source="bare", ground_truth=None)
    with pytest.raises(ValueError, match="bare: recording has no ground truth"):
        run_experiments([bare], ALL, runs=1, names=["bare"], workers=1, track_fn=fake_track)


def test_progress_callback_counts_jobs():
    calls = []
    run_experiments(
        [make_recording(3.0)],
        (MAIN_CONFIGURATIONS[1], MAIN_CONFIGURATIONS[2]),
        runs=3,
        workers=1,
        track_fn=fake_track,
        progress=lambda d, t: calls.append((d, t)),
    )
    assert calls[0] == (0, 4) and calls[-1] == (4, 4)


def _drift_stub():
    rng = np.random.default_rng(0)
    t = np.arange(200) / 62.5
    ch = {
        c: SimpleNamespace(
            t_s=t,
            raw_dphi_rad=rng.uniform(-np.pi, np.pi, t.size),
            corrected_dphi_rad=0.05 * rng.standard_normal(t.size),
        )
        for c in (5, 9)
    }
    js = {
        "channels": {
            str(c): {
                "raw_median_rad": 1.6,
                "raw_p90_rad": 2.8,
                "corrected_median_rad": 0.033 + 0.1 * (c == 9),
                "corrected_p90_rad": 0.08,
                "n": 200,
            }
            for c in (5, 9)
        }
    }
    return SimpleNamespace(channels=ch, to_json=lambda: js)


def test_report_files_and_numbers(tmp_path, capsys):
    recs = [make_recording(5.0, 0.3, "fine-motion"), make_recording(6.0, 1.0, "fast")]
    res = run_experiments(
        recs, ALL, runs=2, names=[r.source for r in recs], workers=1, track_fn=fake_track
    )
    drift = _drift_stub()
    rpath, mpath = write_report(tmp_path / "out", res, drift, {"runs": 2, "simulated": True})
    md = rpath.read_text()
    metrics = json.loads(mpath.read_text())
    full = res.stats(res.config_index("ABCD"))
    cfar = res.stats(res.config_index("A"))
    assert f"{full.medae_cm:.2f}" in md and f"{cfar.mae_cm:.2f}" in md
    assert "1.69" in md and "40.01" in md  # the paper's numbers beside ours
    assert "0.041" in md and "0.349" in md  # paper drift numbers
    assert "0.033" in md  # measured drift
    assert "beats the CFAR baseline on MedAE" in md  # true for this fake: 1 cm vs 6 cm noise
    assert metrics["main"]["ABCD"]["medae_cm"] == pytest.approx(full.medae_cm)
    assert metrics["settings"]["runs"] == 2
    assert "package_version" in metrics["settings"]
    assert metrics["drift"]["channels"]["9"]["corrected_median_rad"] == pytest.approx(0.133)
    assert not list((tmp_path / "out").glob(".*tmp"))  # no temp files left
    print(main_table_text(res))
    out = capsys.readouterr().out
    assert "PF + phase + gating" in out and f"{full.mae_cm:.2f}" in out


def test_reading_is_conditional_on_the_measurements():
    recs = [make_recording(5.0, 0.3, "x")]
    res = run_experiments(recs, MAIN_CONFIGURATIONS, runs=1, workers=1, track_fn=fake_track)
    text = " ".join(reading(res))
    assert "beats the CFAR baseline" in text

    # swap the noise levels: the full system now loses to CFAR, the sentence must follow
    def worse(rec, config=None, *, stages="ABCD", method="pipeline", channels=None, seed=0):
        s = {"ABCD": "A", "A": "ABCD"}.get(stages, stages)
        return fake_track(rec, config, stages=s, method=method, channels=channels, seed=seed)

    res2 = run_experiments(recs, MAIN_CONFIGURATIONS, runs=1, workers=1, track_fn=worse)
    text2 = " ".join(reading(res2))
    assert "does not beat the CFAR baseline" in text2


def test_figures_are_written(tmp_path):
    from uwbphase.evaluate.plots import all_figures

    recs = [make_recording(5.0, 0.3, "fine-motion"), make_recording(6.0, 1.0, "fast")]
    res = run_experiments(
        recs, ALL, runs=1, names=[r.source for r in recs], workers=1, track_fn=fake_track
    )
    truth = {r.source: r.ground_truth for r in recs}
    paths = all_figures(tmp_path, res, _drift_stub(), recs[1], truth)
    names = {p.name for p in paths}
    assert {
        "cir_heatmap.png",
        "error_cdf.png",
        "boxplot_main.png",
        "boxplot_channels.png",
        "boxplot_fine_motion.png",
        "boxplot_speed.png",
        "track_fine_motion.png",
        "track_high_speed.png",
        "drift.png",
    } <= names
    assert "std_calibration.png" not in names  # the fake tracker reports no std_m
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000


def test_configuration_list():
    labels = [c.label for c in MAIN_CONFIGURATIONS]
    assert labels[:5] == [
        "Giurea et al.",
        "CFAR baseline (A)",
        "PF (A+D)",
        "PF + phase (A+B+D)",
        "PF + phase + gating (A+B+C+D)",
    ]
    assert [c.deterministic for c in MAIN_CONFIGURATIONS] == [True, True] + [False] * 6
    # the same filter rows again with the paper's exact filter
    assert [c.preset for c in MAIN_CONFIGURATIONS[5:]] == ["paper"] * 3
    assert [c.stages for c in MAIN_CONFIGURATIONS[5:]] == ["AD", "ABD", "ABCD"]
    assert all(c.stages == "ABCD" for c in CHANNEL_CONFIGURATIONS)
    assert Configuration("x", stages="A").deterministic


def test_real_pipeline_serial_equals_parallel():
    import uwbphase.simulator as simulate_mod

    name = next(n for n in simulate_mod.SCENES if n != "static")
    rec = simulate_mod.simulate(name, duration_s=3.0)
    cfgs = (MAIN_CONFIGURATIONS[1], MAIN_CONFIGURATIONS[4])
    a = run_experiments([rec], cfgs, runs=2, names=[name], workers=1)
    b = run_experiments([rec], cfgs, runs=2, names=[name], workers=2)
    for k in a.jobs:
        for x, y in zip(a.jobs[k], b.jobs[k], strict=True):
            np.testing.assert_array_equal(x.distance_m, y.distance_m)
    assert a.summary()["main"] == b.summary()["main"]


def test_coverage_of_std_m_is_ninety_percent_when_std_m_is_the_noise_and_reported(tmp_path):
    def honest(rec, config=None, *, stages="ABCD", method="pipeline", channels=None, seed=0):
        tr = fake_track(rec, config, stages=stages, method=method, channels=channels, seed=seed)
        # the PF configurations report their noise's true sd; the others no std_m
        scale = {"AD": 0.02, "ABD": 0.015, "ABCD": 0.01}.get(stages)
        if method != "giurea" and scale is not None:
            tr.std_m = np.full(tr.t_s.shape, scale / (2.0 if stages == "AD" else 1.0))
        return tr

    recs = [make_recording(20.0, 0.3, "a")]
    res = run_experiments(
        recs, MAIN_CONFIGURATIONS, runs=4, names=["a"], workers=1, track_fn=honest
    )
    cov = res.summary()["coverage_1645"]
    assert cov["ABCD"] == pytest.approx(0.90, abs=0.02)  # |N(0, s)| <= 1.645 s: 90 %
    assert cov["ABD"] == pytest.approx(0.90, abs=0.02)
    # a std_m half the noise's: P(|z| <= 0.82) = 59 %
    assert cov["AD"] == pytest.approx(0.59, abs=0.03)
    giurea = next(c.key for c in res.configs if c.method == "giurea")
    assert cov[giurea] is None and cov["A"] is None
    # the calibration figure: drawn for the configurations with a std_m
    from uwbphase.evaluate.plots import all_figures

    paths = all_figures(tmp_path, res)
    fig = tmp_path / "std_calibration.png"
    assert fig in paths and fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    z = res.normalised_errors(res.config_index("ABCD"))
    assert np.mean(z <= 0.6745) == pytest.approx(0.5, abs=0.03)  # the median of |N(0, 1)|
