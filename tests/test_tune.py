"""Random-search tuning: local processes and a local Dask cluster give the same result."""

from __future__ import annotations

import numpy as np
import pytest

from synthetic import point_target_recording, recording_file, smooth_motion
from uwbphase.cli import main
from uwbphase.config import FilterConfig, load_config
from uwbphase.errors import InputError
from uwbphase.io import write_recording
from uwbphase.tune import SEARCH_SPACE, draw_trials, tune


@pytest.fixture(scope="module")
def rec_path(tmp_path_factory):
    return recording_file(tmp_path_factory, "tune", duration_s=3.0, seed=2)


def test_draw_trials_is_seeded_and_in_range():
    a = draw_trials(FilterConfig(), 10, seed=1)
    b = draw_trials(FilterConfig(), 10, seed=1)
    assert a == b and a[0] == FilterConfig()
    for f in a[1:]:
        for name, (lo, hi) in SEARCH_SPACE.items():
            assert lo <= getattr(f, name) <= hi


def test_tune_serial_equals_parallel(rec_path):
    serial = tune([rec_path], trials=3, runs=1, workers=1)
    parallel = tune([rec_path], trials=3, runs=1, workers=2)
    assert [t.index for t in serial] == [t.index for t in parallel]
    np.testing.assert_array_equal([t.mae_cm for t in serial], [t.mae_cm for t in parallel])
    assert serial[0].mae_cm <= serial[-1].mae_cm


def test_tune_on_local_dask_cluster_matches_local_processes(rec_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        on_dask = tune([rec_path], trials=3, runs=1, scheduler=cluster.scheduler_address)
    local = tune([rec_path], trials=3, runs=1, workers=1)
    assert [t.index for t in on_dask] == [t.index for t in local]
    np.testing.assert_array_equal([t.mae_cm for t in on_dask], [t.mae_cm for t in local])


def test_tune_cli_writes_loadable_toml(rec_path, tmp_path, capsys):
    out = tmp_path / "best.toml"
    assert main(["tune", str(rec_path), "--trials", "2", "-o", str(out), "-q"]) == 0
    cfg = load_config(out)
    assert cfg.filter.n_particles == 1000
    assert "pooled MAE" in out.read_text()


def test_tune_refuses_recordings_without_truth(tmp_path):
    rec = point_target_recording(smooth_motion, duration_s=1.0)
    import dataclasses

    p = tmp_path / "nogt.h5"
    write_recording(p, dataclasses.replace(rec, ground_truth=None))
    with pytest.raises(InputError, match="ground_truth"):
        tune([p], trials=1)
