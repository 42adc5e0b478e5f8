"""Python-side benchmark: each per-capture step through the public API and through the numpy
reference, side by side in one run (pytest-benchmark; timings are reported, never asserted).

    .venv/bin/python -m pytest benches/bench_python.py --benchmark-only --benchmark-group-by=group

(`make bench` runs it after the criterion benchmarks of the Rust kernels.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import uwbphase
from uwbphase import reference
from uwbphase.config import PipelineConfig
from uwbphase.simulator import simulate


@pytest.fixture(scope="module")
def rec():
    return simulate("traj1-approach", 0, duration_s=4.0)


@pytest.fixture(scope="module")
def cir(rec):
    return np.ascontiguousarray(rec.cir[100], dtype=np.complex128)


@pytest.mark.benchmark(group="upsample 50 bins x4")
@pytest.mark.parametrize("impl", ["compiled", "reference"])
def test_upsample(benchmark, cir, impl):
    fn = uwbphase.upsample if impl == "compiled" else reference.upsample
    benchmark(fn, cir, 4)


@pytest.mark.benchmark(group="CA-CFAR on 197 cells")
@pytest.mark.parametrize("impl", ["compiled", "reference"])
def test_cfar(benchmark, cir, impl):
    up = reference.upsample(cir, 4)
    fn = uwbphase.cfar_detect if impl == "compiled" else reference.cfar_detect
    benchmark(fn, up, 4, 1, 6, 1.7, 1)


def _filter(impl: str, rec):
    cfg = PipelineConfig().filter
    freqs = [rec.channels[c] for c in sorted(rec.channels)]
    if impl == "compiled":
        pf = uwbphase.ParticleFilter(freqs, rec.tx_position_m, rec.rx_position_m, cfg, seed=0)
    else:
        kw = {
            k: getattr(cfg, k)
            for k in reference.ReferenceParticleFilter.__dataclass_fields__
            if hasattr(cfg, k) and k != "n_particles"
        }
        pf = reference.ReferenceParticleFilter(
            cfg.n_particles,
            [uwbphase.wavelength_m(f) for f in freqs],
            rec.tx_position_m,
            rec.rx_position_m,
            seed=0,
            **kw,
        )
    pf.initialize(2.0)
    return pf


@pytest.mark.benchmark(group="filter step, 1000 particles")
@pytest.mark.parametrize("impl", ["compiled", "reference"])
def test_filter_step(benchmark, rec, impl):
    pf = _filter(impl, rec)
    rng = np.random.default_rng(0)
    state = {"i": 0}

    def step():
        i = state["i"] = state["i"] + 1
        pf.predict(0.008)
        pf.update(i % 2, 2.0 + 0.07 * rng.standard_normal(), 0.05 * rng.standard_normal())
        pf.resample_if_needed()

    benchmark(step)


@pytest.mark.benchmark(group="whole capture, ABCD")
@pytest.mark.parametrize("impl", ["compiled", "reference"])
def test_capture(benchmark, rec, impl):
    numbers = sorted(rec.channels)
    args = (
        numbers,
        [rec.channels[c] for c in numbers],
        rec.tx_position_m,
        rec.rx_position_m,
        rec.cir_sample_period_s,
        "ABCD",
    )
    kwargs = PipelineConfig().core_kwargs(numbers)
    if impl == "compiled":
        ranger = uwbphase._core.Ranger(*args, kwargs, seed=0)
    else:
        ranger = reference.ReferenceRanger(*args, seed=0, **kwargs)
    cirs = np.ascontiguousarray(rec.cir, dtype=np.complex128)
    state = {"i": 0}

    lap_s = float(rec.t_s[-1] - rec.t_s[0]) + 0.008

    def one():
        # replay the recording in laps, time moving forward across laps
        lap, i = divmod(state["i"], rec.n_captures)
        state["i"] += 1
        ranger.process(
            cirs[i], float(rec.fp_index[i]), int(rec.channel[i]), float(rec.t_s[i]) + lap * lap_s
        )

    benchmark(one)
    assert math.isfinite(float(rec.t_s[0]))
