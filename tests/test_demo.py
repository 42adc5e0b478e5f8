"""Smoke test of the main job (`uwbphase demo --quick`), on very short scenes."""

from __future__ import annotations

import json

import pytest


def test_quick_demo_smoke(tmp_path, capsys):
    from uwbphase.evaluate.demo import run_demo

    out = tmp_path / "report"
    res = run_demo(out_dir=out, runs=1, quick=True, duration_s=4.0, progress=False)
    assert res.report_path.exists() and res.metrics_path.exists()
    md = res.report_path.read_text()
    metrics = json.loads(res.metrics_path.read_text())
    assert set(metrics["main"]) == {
        "giurea",
        "A",
        "AD",
        "ABD",
        "ABCD",
        "AD_paper",
        "ABD_paper",
        "ABCD_paper",
    }
    assert set(metrics["channel_ablation"]) == {"ch5", "ch9", "ch59_62hz"}
    full = metrics["main"]["ABCD"]
    assert full["n"] > 0
    assert f"{full['medae_cm']:.2f}" in md
    assert "drift" in metrics and set(metrics["drift"]["channels"]) == {"5", "9"}
    assert metrics["settings"]["runs"] == 1 and metrics["settings"]["quick"] is True
    assert len(metrics["recordings"]) == 8
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert "drift.png" in pngs and "boxplot_main.png" in pngs and "cir_heatmap.png" in pngs
    # nothing staged or temporary left behind
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert "PF + phase + gating" in capsys.readouterr().out


def test_evaluate_refuses_recording_without_truth(tmp_path):
    import numpy as np

    import uwbphase.io as io
    from uwbphase.errors import UwbPhaseError
    from uwbphase.evaluate.evaluation import run_evaluate

    n = 20
    rec = io.Recording(
        np.arange(n) / 125.0,
        np.where(np.arange(n) % 2, 9, 5),
        np.ones((n, 4), np.complex64),
        np.full(n, 1.0),
        {5: 6489.6e6, 9: 7987.2e6},
        1.0016e-9,
        np.array([0.186, 0, 0.181]),
        np.zeros(3),
        "no truth",
    )
    path = tmp_path / "bare.h5"
    io.write_recording(path, rec)
    with pytest.raises(UwbPhaseError, match="bare.h5: recording has no ground truth"):
        run_evaluate([path], runs=1, out_dir=tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_cli_quick_demo_full_pipeline_beats_cfar(tmp_path, capsys):
    """`uwbphase demo --quick` as a user runs it; the issue's check on the demo's own table."""
    from uwbphase.cli import main

    out = tmp_path / "quick"
    assert main(["demo", "--quick", "--out", str(out), "-q"]) == 0
    assert "PF + phase + gating" in capsys.readouterr().out
    main_table = json.loads((out / "metrics.json").read_text())["main"]
    full, cfar = main_table["ABCD"], main_table["A"]
    assert full["medae_cm"] < cfar["medae_cm"]
    assert full["std_cm"] < cfar["std_cm"]
