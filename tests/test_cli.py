"""The command line: spec'd commands, one-line errors, no partial outputs."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from synthetic import recording_file, smooth_motion
from uwbphase.cli import main
from uwbphase.io import read_track_csv


@pytest.fixture(scope="module")
def rec_path(tmp_path_factory):
    return recording_file(tmp_path_factory, "cli", duration_s=4.0, seed=1)


def test_help_for_every_command():
    for cmd in [
        "demo",
        "simulate",
        "track",
        "evaluate",
        "drift",
        "convert",
        "info",
        "tune",
        "bench",
    ]:
        with pytest.raises(SystemExit) as e:
            main([cmd, "--help"])
        assert e.value.code == 0


def test_track_writes_csv_with_spec_columns(rec_path, tmp_path, capsys):
    out = tmp_path / "t.csv"
    assert (
        main(
            [
                "track",
                str(rec_path),
                "-o",
                str(out),
                "--stages",
                "ABCD",
                "--channels",
                "5,9",
                "--seed",
                "3",
                "-q",
            ]
        )
        == 0
    )
    header = out.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t_s", "distance_m", "velocity_mps"]
    cols = read_track_csv(out)
    assert cols["t_s"].size == 500
    assert np.nanmedian(np.abs(cols["distance_m"][200:] - smooth_motion(cols["t_s"][200:]))) < 0.02


def test_track_with_config_file(rec_path, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[filter]\nn_particles = 300\n")
    assert (
        main(["track", str(rec_path), "-o", str(tmp_path / "t.csv"), "--config", str(cfg), "-q"])
        == 0
    )


def test_info(rec_path, capsys):
    assert main(["info", str(rec_path)]) == 0
    out = capsys.readouterr().out
    assert "captures" in out and "channel 5" in out and "ground truth" in out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["track", "missing.h5", "-o", "x.csv"], "missing.h5: file not found"),
        (["info", "missing.h5"], "missing.h5"),
        (["drift", "missing.h5"], "missing.h5"),
    ],
)
def test_one_line_errors(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) != 0
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and needle in err and "\n" not in err
    assert not (tmp_path / "x.csv").exists()


def test_bad_recording_and_bad_config_leave_no_output(tmp_path, rec_path, capsys):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5 at all")
    out = tmp_path / "t.csv"
    assert main(["track", str(bad), "-o", str(out)]) != 0
    assert "bad.h5" in capsys.readouterr().err
    assert not out.exists()
    cfg = tmp_path / "c.toml"
    cfg.write_text("[filter]\nn_particles = -1\n")
    assert main(["track", str(rec_path), "-o", str(out), "--config", str(cfg)]) != 0
    err = capsys.readouterr().err
    assert "c.toml" in err and "n_particles" in err
    assert not out.exists()
    assert main(["track", str(rec_path), "-o", str(out), "--channels", "7"]) != 0
    assert "channels [7]" in capsys.readouterr().err


def test_convert_real_log(real_logs, tmp_path, capsys):
    out = tmp_path / "r.h5"
    assert main(["convert", "decaranging", str(real_logs / "1.log"), "-o", str(out), "-q"]) == 0
    assert "40 captures" in capsys.readouterr().out
    assert main(["info", str(out)]) == 0
    assert "1016 samples" in capsys.readouterr().out


def test_python_dash_m_entry_point():
    r = subprocess.run(
        [sys.executable, "-m", "uwbphase", "--version"], capture_output=True, text=True
    )
    assert r.returncode == 0 and r.stdout.startswith("uwbphase")


def test_usage_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        main(["track", "rec.h5", "-o", "t.csv", "--seed", "-1"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: uwbphase track: ") and err.count("\n") == 1
    assert "seed" in err
