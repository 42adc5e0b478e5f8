"""``uwbphase bench``: per-capture cost of the compiled pipeline and of numpy versions.

Everything runs in one run on the same simulated captures (two interleaved channels, 50-bin
CIRs upsampled 4x, 1000 particles, full pipeline ABCD). Each capture is timed on its own after
a warm-up and the median is reported, so a stray scheduler hiccup does not move the figure.

- the compiled core on the instruction-set path this process chose (``isa``), and on the
  portable baseline path (``portable_us_per_capture``: the same captures in a subprocess with
  ``UWBPHASE_ISA=baseline``, since the path is chosen once per process);
- ``uwbphase.reference``, the clear numpy twin of the core (written for correctness);
- ``benches/fast_numpy.py``, the same work written in numpy for speed, and
  ``benches/numba_step.py``, that with its filter loops compiled by numba (only from a source
  checkout, and numba only if installed: they are not part of the package; otherwise the
  result says so in ``notes``).
"""

from __future__ import annotations

import importlib
import json
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import _core
from .config import PipelineConfig
from .pipeline import Ranger
from .reference import ReferenceRanger


@dataclass(frozen=True)
class BenchResult:
    isa: str
    rust_us_per_capture: float
    portable_us_per_capture: float
    rust_batch_us_per_capture: float
    public_us_per_capture: float
    reference_us_per_capture: float
    fast_numpy_us_per_capture: float | None
    numba_us_per_capture: float | None
    speedup: float
    speedup_vs_fast_numpy: float | None
    pf_update_us: float
    reference_pf_update_us: float
    n_particles: int
    n_captures: int
    cir_length: int
    machine: str
    notes: list[str] = field(default_factory=list)
    # wire format v1 decoder, 50-sample int24 capture frames (332 bytes), frames per second
    wire_decode_frames_per_s: float = math.nan
    reference_wire_decode_frames_per_s: float = math.nan

    def to_json(self) -> dict:
        return asdict(self)

    def table(self) -> str:
        rows = [
            (f"compiled pipeline, streaming, {self.isa} path", self.rust_us_per_capture),
            ("compiled pipeline, streaming, portable baseline path", self.portable_us_per_capture),
            ("compiled pipeline, batch (process_batch)", self.rust_batch_us_per_capture),
            ("public API, streaming (uwbphase.Ranger.process)", self.public_us_per_capture),
            ("numpy reference pipeline (uwbphase.reference)", self.reference_us_per_capture),
            ("numpy written for speed (benches/fast_numpy.py)", self.fast_numpy_us_per_capture),
            ("the same, filter loops in numba (benches/numba_step.py)", self.numba_us_per_capture),
            ("compiled filter step (predict+update+resample)", self.pf_update_us),
            ("numpy reference filter step", self.reference_pf_update_us),
        ]
        lines = [
            f"per-capture cost, median of {self.n_captures} captures after warm-up "
            f"({self.n_particles} particles, {self.cir_length}-bin CIRs x4, 2 channels, ABCD)",
            f"machine: {self.machine}",
            "",
        ]
        lines += [
            f"  {name:<55} {us:10.2f} us" if us is not None else f"  {name:<55} {'-':>10}"
            for name, us in rows
        ]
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
        if self.speedup_vs_fast_numpy is not None:
            lines.append(
                f"  speedup (fast numpy / compiled streaming): {self.speedup_vs_fast_numpy:.1f}x"
            )
        lines.append(
            f"  real-time margin at 125 captures/s: {8000.0 / self.rust_us_per_capture:.0f}x"
        )
        lines += [f"  note: {n}" for n in self.notes]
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


def _captures(n_captures: int, n_particles: int, warmup: int, seed: int):
    """The benchmark's simulated captures and the core's constructor arguments."""
    from .simulator import SCENES, simulate

    scene = next(iter(SCENES))
    rec = simulate(scene, seed, duration_s=(n_captures + warmup) / 125.0 + 0.1)
    n = min(rec.n_captures, n_captures + warmup)
    cfg = PipelineConfig()
    cfg = cfg.replace(filter=type(cfg.filter)(**{**asdict(cfg.filter), "n_particles": n_particles}))
    numbers = sorted(rec.channels)
    freqs = [rec.channels[c] for c in numbers]
    args = (numbers, freqs, rec.tx_position_m, rec.rx_position_m, rec.cir_sample_period_s, "ABCD")
    data = (
        np.ascontiguousarray(rec.cir[:n]),
        rec.fp_index[:n].astype(np.float64),
        rec.channel[:n],
        rec.t_s[:n],
    )
    return rec, cfg, args, cfg.core_kwargs(numbers), data


def _streaming_ns(ranger, cir, fp, ch, t, warmup: int) -> list[int]:
    """Per-capture wall times of ``ranger.process`` after the warm-up."""
    samples = []
    for i in range(cir.shape[0]):
        t0 = time.perf_counter_ns()
        ranger.process(cir[i], float(fp[i]), int(ch[i]), float(t[i]))
        dt = time.perf_counter_ns() - t0
        if i >= warmup:
            samples.append(dt)
    return samples


#: Captures per ``process_batch`` call when timing the batch path.
BATCH_CHUNK_CAPTURES = 100


def _batch_us(ranger, data: tuple, warmup: int) -> float:
    """Median per-capture cost of ``process_batch`` over chunks of
    :data:`BATCH_CHUNK_CAPTURES` after the warm-up: a median, as the streaming figure is (a
    mean over one long batch carries every scheduler hiccup), but each chunk's mean includes
    the rare costly captures (an acquisition fit, a look) that a median of single captures
    leaves out."""
    cir, fp, ch, t = data
    ranger.process_batch(cir[:warmup], fp[:warmup], ch[:warmup], t[:warmup])
    per_capture_ns = []
    for lo in range(warmup, cir.shape[0], BATCH_CHUNK_CAPTURES):
        hi = min(lo + BATCH_CHUNK_CAPTURES, cir.shape[0])
        t0 = time.perf_counter_ns()
        ranger.process_batch(cir[lo:hi], fp[lo:hi], ch[lo:hi], t[lo:hi])
        per_capture_ns.append((time.perf_counter_ns() - t0) // (hi - lo))
    return _median_us(per_capture_ns)


def _compiled_streaming_us(n_captures: int, n_particles: int, warmup: int, seed: int) -> float:
    """Median streaming cost of the compiled Ranger on this process's instruction-set path."""
    _, _, args, kwargs, (cir, fp, ch, t) = _captures(n_captures, n_particles, warmup, seed)
    ranger = _core.Ranger(*args, kwargs, seed=seed)
    return _median_us(_streaming_ns(ranger, cir, fp, ch, t, warmup))


def _portable_us(n_captures: int, n_particles: int, warmup: int, seed: int) -> float:
    """:func:`_compiled_streaming_us` on the baseline path, in a subprocess (the path is chosen
    once per process)."""
    code = (
        "import json, sys; from uwbphase.bench import _compiled_streaming_us as f; "
        "print(json.dumps(f(*json.loads(sys.argv[1]))))"
    )
    env = {**os.environ, "UWBPHASE_ISA": "baseline"}
    done = subprocess.run(
        [sys.executable, "-c", code, json.dumps([n_captures, n_particles, warmup, seed])],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return float(json.loads(done.stdout.strip().splitlines()[-1]))


def _bench_module(name: str):
    """Module ``name`` of benches/ in a source checkout (the working directory's, or the one
    this package was installed from in development mode), or None if there is none or it does
    not import (numba_step needs numba)."""
    here = Path(__file__).resolve().parents[2] / "benches"
    for folder in (Path.cwd() / "benches", here):
        if (folder / f"{name}.py").is_file():
            sys.path.insert(0, str(folder))
            try:
                return importlib.import_module(name)
            except ImportError:
                return None
            finally:
                sys.path.remove(str(folder))
    return None


def _fast_numpy_module():
    """benches/fast_numpy.py of a source checkout, or None."""
    return _bench_module("fast_numpy")


def run_bench(
    n_captures: int = 2000, n_particles: int = 1000, warmup: int = 200, seed: int = 0
) -> BenchResult:
    """Measure the pipelines on the same captures; timings are medians in microseconds."""
    rec, cfg, args, kwargs, (cir64, fp, ch, t) = _captures(n_captures, n_particles, warmup, seed)
    n = cir64.shape[0]
    cir128 = cir64.astype(np.complex128)
    notes: list[str] = []
    isa = _core.isa()

    rust_ns = _streaming_ns(_core.Ranger(*args, kwargs, seed=seed), cir64, fp, ch, t, warmup)
    rust_us = _median_us(rust_ns)
    if isa == "baseline":
        portable_us = rust_us
    else:
        portable_us = _portable_us(n_captures, n_particles, warmup, seed)

    batch_us = _batch_us(_core.Ranger(*args, kwargs, seed=seed), (cir64, fp, ch, t), warmup)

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
    ref_us = _median_us(
        _streaming_ns(ReferenceRanger(*args, seed=seed, **kwargs), cir128, fp, ch, t, warmup)
    )
    fast_us = None
    fast = _fast_numpy_module()
    if fast is None:
        notes.append("fast numpy not timed: benches/fast_numpy.py is only in a source checkout")
    else:
        fast_ranger = fast.FastNumpyRanger(*args, seed=seed, **kwargs)
        fast_us = _median_us(_streaming_ns(fast_ranger, cir64, fp, ch, t, warmup))
    numba_us = None
    numba_step = _bench_module("numba_step") if fast is not None else None
    if numba_step is None:
        notes.append("numba not timed: needs a source checkout and numba installed")
    else:
        # the warm-up captures include the compilation
        numba_ranger = numba_step.NumbaRanger(*args, seed=seed, **kwargs)
        numba_us = _median_us(_streaming_ns(numba_ranger, cir64, fp, ch, t, warmup))

    pf_us = _filter_step_us(n_particles, _freqs(rec), rec, cfg, seed, compiled=True)
    ref_pf_us = _filter_step_us(n_particles, _freqs(rec), rec, cfg, seed, compiled=False)
    return BenchResult(
        isa=isa,
        rust_us_per_capture=rust_us,
        portable_us_per_capture=portable_us,
        rust_batch_us_per_capture=batch_us,
        public_us_per_capture=_median_us(public_ns),
        reference_us_per_capture=ref_us,
        fast_numpy_us_per_capture=fast_us,
        numba_us_per_capture=numba_us,
        speedup=ref_us / rust_us if rust_us > 0 else math.inf,
        speedup_vs_fast_numpy=None if fast_us is None else fast_us / rust_us,
        pf_update_us=pf_us,
        reference_pf_update_us=ref_pf_us,
        n_particles=n_particles,
        n_captures=len(rust_ns),
        cir_length=int(rec.cir_length),
        machine=_machine(),
        notes=notes,
        **_wire_decode_rates(rec),
    )


def _freqs(rec) -> list[float]:
    return [rec.channels[c] for c in sorted(rec.channels)]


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
