"""Every instruction-set path of the hot loops gives the same track, bit for bit.

The path is chosen once per process (UWBPHASE_ISA, rust/isa.rs), so each path runs in its own
`uwbphase track` subprocess; the CSVs (shortest round-trip floats) must be byte-identical.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from uwbphase import _core, simulate
from uwbphase.config import PipelineConfig
from uwbphase.io import write_recording


def _run(args: list[str], isa: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "UWBPHASE_ISA": isa}
    return subprocess.run(
        [sys.executable, "-m", "uwbphase", *args], env=env, capture_output=True, text=True
    )


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    root = tmp_path_factory.mktemp("isa")
    rec = root / "fast.h5"
    # the fastest trajectory: range and phase terms, resampling, phase gating all exercised
    write_recording(rec, simulate("traj3-fast", 3, duration_s=5.0))
    paper = root / "paper.toml"
    paper.write_text(PipelineConfig.paper().to_toml())
    return rec, paper


def test_the_cpu_reports_its_paths():
    available = _core.available_isas()
    assert available[0] == "baseline"
    assert set(available) <= {"baseline", "avx2", "avx512"}
    assert _core.isa() in available


@pytest.mark.parametrize("config", ["default", "paper"])
def test_every_available_path_gives_identical_tracks(scene, tmp_path, config):
    rec, paper = scene
    extra = ["--config", str(paper)] if config == "paper" else []
    tracks = {}
    for isa in _core.available_isas():
        out = tmp_path / f"{isa}.csv"
        done = _run(["track", str(rec), "-o", str(out), "-q", *extra], isa)
        assert done.returncode == 0, done.stderr
        tracks[isa] = out.read_bytes()
    assert len(tracks[_core.available_isas()[0]]) > 10_000
    base = tracks["baseline"]
    assert all(t == base for t in tracks.values()), [k for k, t in tracks.items() if t != base]


def test_each_subprocess_runs_the_path_it_asked_for():
    for isa in _core.available_isas():
        env = {**os.environ, "UWBPHASE_ISA": isa}
        code = "from uwbphase import _core; print(_core.isa())"
        done = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        assert done.stdout.strip() == isa


@pytest.mark.parametrize("value", ["neon9", "avx1024"])
def test_an_unknown_or_missing_path_is_a_one_line_error(scene, tmp_path, value):
    rec, _ = scene
    out = tmp_path / "x.csv"
    done = _run(["track", str(rec), "-o", str(out), "-q"], value)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr
    assert "UWBPHASE_ISA" in lines[0] and value in lines[0]
    assert not out.exists()
