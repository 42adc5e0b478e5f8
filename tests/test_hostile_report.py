"""What a new user sees in the report and figures (issue 14 items 19-22)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import uwbphase.evaluate.plots as plots
from uwbphase.evaluate.experiments import run_experiments
from uwbphase.evaluate.staging import all_simulated

sys.path.insert(0, str(Path(__file__).parent))
from test_evaluate_experiments import ALL, fake_track, make_recording  # noqa: E402


@pytest.fixture
def figures(monkeypatch):
    """Every Figure the plot functions save, instead of writing PNGs."""
    saved: dict[str, object] = {}

    def keep(fig, path, dpi=120):
        saved[Path(path).name] = fig
        return Path(path)

    monkeypatch.setattr(plots, "_save", keep)
    return saved


def test_boxplots_use_a_log_axis_and_medians_in_the_labels(figures, tmp_path):
    rng = np.random.default_rng(0)
    errors = {"good": rng.uniform(0, 0.02, 500), "baseline": rng.uniform(0, 36.0, 500)}
    plots.plot_boxplots(tmp_path / "b.png", errors)
    ax = figures["b.png"].axes[0]
    assert ax.get_yscale() == "log"
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert all("median" in text for text in labels)
    assert not ax.texts  # no annotation inside the plot for a whisker to cover
    groups = {"slow": errors, "fast": errors}
    plots.plot_grouped_boxplots(tmp_path / "g.png", groups)
    assert figures["g.png"].axes[0].get_yscale() == "log"


def test_error_cdf_colours_are_distinct_for_11_series(figures, tmp_path):
    rng = np.random.default_rng(1)
    series = {f"config {k}": rng.uniform(0, 0.1, 100) for k in range(11)}
    plots.plot_error_cdfs(tmp_path / "cdf.png", series)
    colours = [line.get_color() for line in figures["cdf.png"].axes[0].get_lines()]
    assert len(colours) == 11 and len(set(colours)) == 11


def test_track_figures_show_the_full_system_and_an_error_panel(figures, tmp_path):
    recs = [make_recording(5.0, 0.3, "fine-motion"), make_recording(6.0, 1.0, "fast")]
    res = run_experiments(recs, ALL, runs=1, names=["fine-motion", "fast"], workers=1,
                          track_fn=fake_track)  # fmt: skip
    truth = {r.source: r.ground_truth for r in recs}
    plots.all_figures(tmp_path, res, None, None, truth)
    for name in ("track_fine_motion.png", "track_high_speed.png"):
        fig = figures[name]
        top, error, _speed = fig.axes[:3]
        legend = [t.get_text() for t in top.get_legend().get_texts()]
        assert any("A+B+C+D" in text for text in legend), legend
        assert error.get_ylabel() == "error (cm)"
        # the error panel holds estimate - truth of every drawn track
        assert len(error.get_lines()) >= 3


def test_fine_motion_and_simulated_come_from_metadata():
    # a 4.25 m approach with the smallest span is no longer called "fine motion"
    recs = [make_recording(5.0, 0.85, "approach"), make_recording(6.0, 1.0, "fast")]
    res = run_experiments(recs, ALL, runs=1, names=["a", "b"], workers=1, track_fn=fake_track)
    assert res.fine_motion is None
    recs[1] = make_recording(6.0, 1.0, "uwbphase simulator 0.1, scene fine-motion, seed 8")
    res = run_experiments(recs, ALL, runs=1, names=["a", "b"], workers=1, track_fn=fake_track)
    assert res.fine_motion == 1
    assert not all_simulated(res.recordings)  # "approach" does not come from the simulator
    assert all_simulated([res.recordings[1]])
    assert not all_simulated([])


def test_channel_ablation_says_when_it_lists_a_subset(tmp_path):
    from uwbphase.evaluate.report import write_report

    recs = [make_recording(4.0, 0.2 + 0.1 * k, f"r{k}") for k in range(5)]
    res = run_experiments(recs, ALL, runs=1, names=[f"r{k}" for k in range(5)], workers=1,
                          track_fn=fake_track)  # fmt: skip
    rpath, _ = write_report(tmp_path / "out", res, None, {"runs": 1})
    assert "Per-channel rates of 3 of the 5 trajectories" in rpath.read_text()
