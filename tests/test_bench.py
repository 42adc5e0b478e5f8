"""`uwbphase bench` runs and reports both pipelines (timings are measured, never asserted)."""

from __future__ import annotations

import json
import math

from uwbphase.bench import run_bench
from uwbphase.cli import main


def test_bench_reports_all_fields():
    r = run_bench(n_captures=60, n_particles=200, warmup=20)
    d = r.to_json()
    for key in (
        "rust_us_per_capture",
        "reference_us_per_capture",
        "speedup",
        "pf_update_us",
        "n_particles",
    ):
        assert key in d
    assert d["n_particles"] == 200 and d["n_captures"] == 60
    # run from the checkout: the fast numpy version of benches/ is found and timed
    assert d["isa"] in ("baseline", "avx2", "avx512")
    try:
        import numba  # noqa: F401

        assert d["notes"] == [] and d["numba_us_per_capture"] > 0
    except ImportError:
        assert d["notes"] == ["numba not timed: needs a source checkout and numba installed"]
    assert all(
        math.isfinite(d[k]) and d[k] > 0
        for k in (
            "rust_us_per_capture",
            "portable_us_per_capture",
            "fast_numpy_us_per_capture",
            "rust_batch_us_per_capture",
            "public_us_per_capture",
            "reference_us_per_capture",
            "pf_update_us",
        )
    )
    assert "speedup" in r.table()


def test_bench_cli_json(capsys, monkeypatch):
    import uwbphase.bench as bench

    monkeypatch.setattr(
        bench, "run_bench", lambda: run_bench(n_captures=30, n_particles=100, warmup=10)
    )
    assert main(["bench", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) >= {
        "rust_us_per_capture",
        "reference_us_per_capture",
        "speedup",
        "pf_update_us",
        "n_particles",
        "isa",
        "portable_us_per_capture",
        "fast_numpy_us_per_capture",
    }


def test_bench_without_a_checkout_notes_what_it_skipped(monkeypatch, tmp_path):
    import uwbphase.bench as bench

    monkeypatch.setattr(bench, "_fast_numpy_module", lambda: None)
    r = bench.run_bench(n_captures=20, n_particles=100, warmup=5)
    assert r.fast_numpy_us_per_capture is None and r.speedup_vs_fast_numpy is None
    assert "benches/fast_numpy.py" in r.notes[0] and r.numba_us_per_capture is None
    assert "note: fast numpy not timed" in r.table()
