"""Scale-out and footprint: evaluation on local processes vs a local Dask cluster; memory."""

from __future__ import annotations

import json

import numpy as np
import pytest

from synthetic import point_target_recording, smooth_motion
from uwbphase.cli import main
from uwbphase.io import write_recording
from uwbphase.pipeline import Ranger


@pytest.fixture(scope="module")
def rec_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("scale") / "rec.h5"
    write_recording(p, point_target_recording(smooth_motion, duration_s=3.0, seed=4))
    return p


def _main_table(out_dir):
    data = json.loads((out_dir / "metrics.json").read_text())
    return data


def test_evaluate_local_processes_equal_dask_cluster(rec_path, tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    local = tmp_path / "local"
    assert main(["evaluate", str(rec_path), "--runs", "2", "--out", str(local), "-q"]) == 0
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = tmp_path / "dask"
        assert (
            main(
                [
                    "evaluate",
                    str(rec_path),
                    "--runs",
                    "2",
                    "--out",
                    str(remote),
                    "--scheduler",
                    cluster.scheduler_address,
                    "-q",
                ]
            )
            == 0
        )
    capsys.readouterr()
    a, b = _main_table(local), _main_table(remote)
    strip = {"wall_s", "settings", "timings", "wall_time_s"}
    a = {k: v for k, v in a.items() if k not in strip}
    b = {k: v for k, v in b.items() if k not in strip}
    assert json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True, default=str)


def test_unreachable_scheduler_is_a_one_line_error(rec_path, tmp_path, capsys):
    pytest.importorskip("distributed")
    rc = main(
        [
            "evaluate",
            str(rec_path),
            "--runs",
            "1",
            "--out",
            str(tmp_path / "x"),
            "--scheduler",
            "tcp://127.0.0.1:9",
            "-q",
        ]
    )
    err = capsys.readouterr().err.strip()
    assert rc != 0 and err.startswith("error: tcp://127.0.0.1:9") and "\n" not in err
    assert not (tmp_path / "x").exists()


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


@pytest.mark.skipif(not __import__("os").path.exists("/proc/self/statm"), reason="needs /proc")
def test_streaming_ranger_stays_under_a_megabyte():
    rec = point_target_recording(smooth_motion, duration_s=0.2, seed=1)
    n = 200
    before = _rss_bytes()
    rangers = []
    for k in range(n):
        r = Ranger.for_recording(rec, seed=k)
        for i in range(4):
            r.process(rec.cir[i], rec.fp_index[i], int(rec.channel[i]), rec.t_s[i])
        rangers.append(r)
    per_ranger = (_rss_bytes() - before) / n
    assert per_ranger < 1_000_000, per_ranger
    assert np.isfinite(rangers[-1].process(rec.cir[4], rec.fp_index[4], 5, rec.t_s[4]).t_s)
