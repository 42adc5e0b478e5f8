"""`uwbphase bench` reports the wire decoder's rate beside the pipeline's (measured, never
asserted against a threshold)."""

from __future__ import annotations

import math

from uwbphase.bench import run_bench


def test_bench_reports_the_wire_decoder_rate():
    r = run_bench(n_captures=40, n_particles=100, warmup=10)
    d = r.to_json()
    for key in ("wire_decode_frames_per_s", "reference_wire_decode_frames_per_s"):
        assert math.isfinite(d[key]) and d[key] > 0
    assert "wire decoder" in r.table()
