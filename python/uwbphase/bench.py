"""``uwbphase bench``: per-capture cost of the compiled pipeline and of the numpy reference.

Both run, in one process and one run, on the same simulated captures (two interleaved
channels, 50-bin CIRs upsampled 4x, 1000 particles, full pipeline ABCD). Each capture is timed
on its own after a warm-up and the median is reported, so a stray scheduler hiccup does not
move the figure. The reference is the fair one of ``uwbphase.reference``: vectorised numpy,
precomputed spline operator, log-domain weights.
"""

from __future__ import annotations

import math
import platform
import time
from dataclasses import asdict, dataclass

import numpy as np

from . import _core
from .config import PipelineConfig
from .pipeline import Ranger
from .reference import ReferenceRanger


@dataclass(frozen=True)
class BenchResult:
    rust_us_per_capture: float
    rust_batch_us_per_capture: float
    public_us_per_capture: float
    reference_us_per_capture: float
    speedup: float
    pf_update_us: float
    reference_pf_update_us: float
    n_particles: int
    n_captures: int
    cir_length: int
    machine: str
    # wire format v1 decoder, 50-sample int24 capture frames (332 bytes), frames per second
    wire_decode_frames_per_s: float = math.nan
    reference_wire_decode_frames_per_s: float = math.nan

    def to_json(self) -> dict:
        return asdict(self)

    def table(self) -> str:
        rows = [
            ("compiled pipeline, streaming (Ranger.process)", self.rust_us_per_capture),
            ("compiled pipeline, batch (process_batch)", self.rust_batch_us_per_capture),
            ("public API, streaming (uwbphase.Ranger.process)", self.public_us_per_capture),
            ("numpy reference pipeline", self.reference_us_per_capture),
            ("compiled filter step (predict+update+resample)", self.pf_update_us),
            ("numpy reference filter step", self.reference_pf_update_us),
        ]
        lines = [
            f"per-capture cost, median of {self.n_captures} captures after warm-up "
            f"({self.n_particles} particles, {self.cir_length}-bin CIRs x4, 2 channels, ABCD)",
            f"machine: {self.machine}",
            "",
        ]
        lines += [f"  {name:<50} {us:10.2f} us" for name, us in rows]
        lines += [
            "",
            f"  speedup (reference / compiled streaming): {self.speedup:.1f}x",
            f"  real-time margin at 125 captures/s: {8000.0 / self.rust_us_per_capture:.0f}x",
            "",
            "  wire decoder, 50-sample int24 frames (COBS, CRC-32C, parse, unpack):",
            f"    compiled           {self.wire_decode_frames_per_s / 1e6:10.2f} M frames/s",
            f"    numpy reference    {self.reference_wire_decode_frames_per_s / 1e3:10.2f} k"
            " frames/s",
        ]
        return "\n".join(lines)


def _machine() -> str:
    """CPU model, core count, OS and Python: what a timing means depends on them."""
    import os

    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{model}, {os.cpu_count()} cores, {platform.system()}, Python {platform.python_version()}"
    )


def _median_us(samples_ns: list[int]) -> float:
    return float(np.median(np.asarray(samples_ns, dtype=np.float64))) / 1e3


def run_bench(
    n_captures: int = 2000, n_particles: int = 1000, warmup: int = 200, seed: int = 0
) -> BenchResult:
    """Measure both pipelines on the same captures; timings are medians in microseconds."""
    from .simulate import SCENES, simulate

    scene = next(iter(SCENES))
    rec = simulate(scene, seed, duration_s=(n_captures + warmup) / 125.0 + 0.1)
    n = min(rec.n_captures, n_captures + warmup)
    cfg = PipelineConfig()
    cfg = cfg.replace(filter=type(cfg.filter)(**{**asdict(cfg.filter), "n_particles": n_particles}))
    numbers = sorted(rec.channels)
    freqs = [rec.channels[c] for c in numbers]
    kwargs = cfg.core_kwargs(numbers)
    args = (numbers, freqs, rec.tx_position_m, rec.rx_position_m, rec.cir_sample_period_s, "ABCD")
    cir64 = np.ascontiguousarray(rec.cir[:n])
    cir128 = cir64.astype(np.complex128)
    fp = rec.fp_index[:n].astype(np.float64)
    ch = rec.channel[:n]
    t = rec.t_s[:n]

    rust = _core.Ranger(*args, seed=seed, **kwargs)
    rust_ns = []
    for i in range(n):
        t0 = time.perf_counter_ns()
        rust.process(cir64[i], float(fp[i]), int(ch[i]), float(t[i]))
        dt = time.perf_counter_ns() - t0
        if i >= warmup:
            rust_ns.append(dt)

    batch = _core.Ranger(*args, seed=seed, **kwargs)
    batch.process_batch(cir64[:warmup], fp[:warmup], ch[:warmup], t[:warmup])
    t0 = time.perf_counter_ns()
    batch.process_batch(cir64[warmup:n], fp[warmup:n], ch[warmup:n], t[warmup:n])
    batch_us = (time.perf_counter_ns() - t0) / 1e3 / max(n - warmup, 1)

    public = Ranger(
        rec.channels, rec.tx_position_m, rec.rx_position_m, rec.cir_sample_period_s, cfg, seed=seed
    )
    public_ns = []
    for i in range(n):
        t0 = time.perf_counter_ns()
        public.process(cir64[i], fp[i], ch[i], t[i])
        dt = time.perf_counter_ns() - t0
        if i >= warmup:
            public_ns.append(dt)
    ref = ReferenceRanger(*args, seed=seed, **kwargs)
    ref_ns = []
    for i in range(n):
        t0 = time.perf_counter_ns()
        ref.process(cir128[i], float(fp[i]), int(ch[i]), float(t[i]))
        dt = time.perf_counter_ns() - t0
        if i >= warmup:
            ref_ns.append(dt)

    pf_us = _filter_step_us(n_particles, freqs, rec, cfg, seed, compiled=True)
    ref_pf_us = _filter_step_us(n_particles, freqs, rec, cfg, seed, compiled=False)
    rust_us = _median_us(rust_ns)
    ref_us = _median_us(ref_ns)
    return BenchResult(
        rust_us_per_capture=rust_us,
        rust_batch_us_per_capture=batch_us,
        public_us_per_capture=_median_us(public_ns),
        reference_us_per_capture=ref_us,
        speedup=ref_us / rust_us if rust_us > 0 else math.inf,
        pf_update_us=pf_us,
        reference_pf_update_us=ref_pf_us,
        n_particles=n_particles,
        n_captures=len(rust_ns),
        cir_length=int(rec.cir_length),
        machine=_machine(),
        **_wire_decode_rates(rec),
    )


def _wire_decode_rates(rec, n_frames: int = 1000, n_reference: int = 40) -> dict[str, float]:
    """Frames per second of the compiled wire decoder (median of 7 passes over 1000 frames,
    the GIL released, a fresh decoder per pass) and of its numpy twin (40 frames)."""
    from .emulate import scene_frames
    from .reference import WireDecoderReference

    frames = scene_frames(
        rec.select(np.arange(min(n_frames, rec.n_captures))), sample_format="int24"
    )
    stream = b"".join(_core.wire_cobs_encode(f.raw) for f in frames if f.kind == 1)
    n = sum(1 for f in frames if f.kind == 1)
    dec = _core.WireDecoder()
    dec.decode_passes(stream, 3)
    passes = []
    for _ in range(7):
        t0 = time.perf_counter_ns()
        dec.decode_passes(stream, 5)
        passes.append((time.perf_counter_ns() - t0) / 5)
    compiled = n / (float(np.median(passes)) * 1e-9)
    captures = [_core.wire_cobs_encode(f.raw) for f in frames if f.kind == 1]
    short = b"".join(captures[:n_reference])
    t0 = time.perf_counter_ns()
    ref = WireDecoderReference()
    ref.feed(short)
    reference = len(ref.captures) / ((time.perf_counter_ns() - t0) * 1e-9)
    return {"wire_decode_frames_per_s": compiled, "reference_wire_decode_frames_per_s": reference}


def _filter_step_us(n_particles, freqs, rec, cfg, seed, compiled: bool, steps: int = 600) -> float:
    """Median cost of one predict + range/phase update + resample-if-needed step."""
    from .constants import wavelength_m
    from .reference import ReferenceParticleFilter

    params = {**cfg.filter.particle_filter_kwargs(), "seed": seed}
    lams = [wavelength_m(x) for x in freqs]
    if compiled:
        pf = _core.ParticleFilter(n_particles, lams, rec.tx_position_m, rec.rx_position_m, **params)
    else:
        pf = ReferenceParticleFilter(
            n_particles, lams, rec.tx_position_m, rec.rx_position_m, **params
        )
    pf.initialize(2.0, 0.0)
    rng = np.random.default_rng(seed)
    z = 2.0 + 0.07 * rng.standard_normal(steps)
    dphi = 0.05 * rng.standard_normal(steps)
    samples = []
    for i in range(steps):
        t0 = time.perf_counter_ns()
        pf.predict(0.008)
        pf.update(i % len(lams), float(z[i]), float(dphi[i]))
        pf.resample_if_needed()
        samples.append(time.perf_counter_ns() - t0)
    return _median_us(samples[steps // 5 :])


__all__ = ["BenchResult", "run_bench"]
