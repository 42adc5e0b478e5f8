"""Static phase drift: the paper's section VI-A result on real DW1000 chip data and synthetic."""

from __future__ import annotations

import json

import numpy as np
import pytest

from synthetic import point_target_recording
from uwbphase.cli import main
from uwbphase.drift import analyze_drift
from uwbphase.io import read_decaranging


@pytest.mark.parametrize("log", ["1.log", "3.log", "6.log"])
def test_real_dw1000_raw_phase_is_spread_and_los_referenced_is_stable(real_logs, log):
    rec = read_decaranging(real_logs / log).recording
    # a multipath tap 3 samples after the LOS peak
    d = analyze_drift(rec, target_offset_bins=3.0).channels[2]
    assert d.n >= 38  # the 40-block excerpts: 39 or 40 captures
    # raw: carrier phase random from packet to packet -> |dphi| ~ U(0, pi), median ~ pi/2
    assert 1.2 < d.raw_median_rad < 1.95
    # LOS-referenced: concentrated near zero
    assert d.corrected_median_rad < 0.15
    assert d.corrected_median_rad < d.raw_median_rad / 8


def test_real_dw1000_default_tap(real_logs):
    rec = read_decaranging(real_logs / "3.log").recording
    d = analyze_drift(rec).channels[2]
    assert 1.2 < d.raw_median_rad < 1.95 and d.corrected_median_rad < 0.3


def test_static_synthetic_target_drift_cancels():
    rec = point_target_recording(
        lambda t: np.full_like(np.asarray(t, float), 3.1), duration_s=6.0, seed=5
    )
    res = analyze_drift(rec)
    for ch in (5, 9):
        d = res.channels[ch]
        # the strongest reflection of the LOS-aligned profile is the plate, ~20 bins after LOS
        assert 19 < d.target_offset_bins < 22
        assert d.raw_median_rad > 1.0
        # noise-limited: the plate is ~19 dB below the LOS here, so |dphi| ~ 0.1 rad remains
        assert d.corrected_median_rad < 0.15
        assert d.corrected_median_rad < d.raw_median_rad / 8


def test_drift_cli_json(real_logs, tmp_path, capsys):
    out = tmp_path / "r.h5"
    assert main(["convert", "decaranging", str(real_logs / "6.log"), "-o", str(out), "-q"]) == 0
    capsys.readouterr()
    assert main(["drift", str(out), "--target-offset", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    ch = data["channels"]["2"]
    assert set(ch) >= {
        "raw_median_rad",
        "raw_p90_rad",
        "corrected_median_rad",
        "corrected_p90_rad",
        "n",
    }
    assert ch["corrected_median_rad"] < ch["raw_median_rad"]
