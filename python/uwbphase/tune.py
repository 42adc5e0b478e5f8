"""``uwbphase tune``: random search over the particle filter's parameters (as the paper did).

Each trial is one parameter set, drawn log-uniformly from ranges around the paper's values by a
seeded generator; trial 0 is the starting configuration itself, so the best found is never
worse than it on the tuning data. A trial is scored by the paper's objective, the mean absolute
error of the full pipeline against ground truth, pooled over the recordings and ``runs`` filter
seeds (the first moving second excluded). Jobs (trial x recording x seed) run on local
processes, or on a Dask cluster given its scheduler address; every job is a pure function of
its inputs, so both give identical results for the same seeds.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .config import FilterConfig, PipelineConfig
from .errors import InputError
from .parallel import map_jobs

#: (low, high) of the log-uniform search range per FilterConfig field
SEARCH_SPACE: dict[str, tuple[float, float]] = {
    "range_std_m": (0.02, 0.2),
    "phase_std_rad": (0.015, 0.3),
    "process_std_m": (2e-4, 6e-3),
    "process_std_mps": (0.01, 0.3),
}


@dataclass(frozen=True)
class Trial:
    index: int
    filter: FilterConfig
    mae_cm: float = math.nan
    medae_cm: float = math.nan
    n: int = 0


def draw_trials(base: FilterConfig, trials: int, seed: int) -> list[FilterConfig]:
    """Trial 0 is ``base``; the others draw each searched parameter log-uniformly."""
    rng = np.random.default_rng(seed)
    out = [base]
    for _ in range(trials - 1):
        values = {
            name: float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
            for name, (lo, hi) in SEARCH_SPACE.items()
        }
        out.append(dataclasses.replace(base, **values))
    return out


@lru_cache(maxsize=8)
def _load(path: str):
    from .io import read_recording

    return read_recording(path)


def score_job(job: tuple[int, str, int, PipelineConfig, float]) -> tuple[int, np.ndarray]:
    """(trial index, absolute errors in m of the valid rows) of one trial on one recording."""
    from .evaluate.metrics import track_errors
    from .pipeline import track

    trial, path, seed, cfg, exclude_s = job
    rec = _load(path)
    trk = track(rec, cfg, stages=cfg.stages, seed=seed)
    gt = rec.ground_truth
    errs = track_errors(trk.t_s, trk.distance_m, gt.t_s, gt.distance_m, exclude_s=exclude_s)
    return trial, np.abs(errs.valid_error_m)


def tune(
    paths: Sequence[str | os.PathLike],
    trials: int = 32,
    *,
    base: PipelineConfig | None = None,
    runs: int = 2,
    seed: int = 0,
    scheduler: str | None = None,
    workers: int | None = None,
    exclude_s: float = 1.0,
    progress=None,
) -> list[Trial]:
    """Score ``trials`` parameter sets; returns them best first (lowest pooled MAE)."""
    from .io import open_recording

    if trials < 1 or runs < 1:
        raise InputError(f"trials and runs must be >= 1, got {trials} and {runs}")
    base = base or PipelineConfig()
    files = [str(Path(p)) for p in paths]
    for p in files:
        with open_recording(p) as r:
            if r.ground_truth is None:
                raise InputError(f"{p}: has no /ground_truth to tune against")
    filters = draw_trials(base.filter, trials, seed)
    configs = [base.replace(filter=f) for f in filters]
    jobs = [
        (k, p, s, configs[k], exclude_s) for k in range(trials) for p in files for s in range(runs)
    ]
    results = map_jobs(score_job, jobs, scheduler=scheduler, workers=workers, progress=progress)
    pooled: dict[int, list[np.ndarray]] = {k: [] for k in range(trials)}
    for k, errs in results:
        pooled[k].append(errs)
    scored = []
    for k in range(trials):
        e = np.concatenate(pooled[k]) if pooled[k] else np.zeros(0)
        mae = float(np.mean(e) * 100) if e.size else math.inf
        med = float(np.median(e) * 100) if e.size else math.inf
        scored.append(Trial(k, filters[k], mae, med, int(e.size)))
    return sorted(scored, key=lambda t: (t.mae_cm, t.index))


def run_tune(
    paths: Sequence[str | os.PathLike],
    trials: int = 32,
    scheduler: str | None = None,
    output: str | os.PathLike = "best.toml",
    seed: int = 0,
    progress: bool = True,
    runs: int = 2,
) -> list[Trial]:
    """The CLI command: tune, print the best trials, write the best configuration as TOML."""
    from .io.atomic import atomic_write_text
    from .progress import ProgressBar

    bar = ProgressBar("tune", enabled=progress)
    ranked = tune(paths, trials, runs=runs, seed=seed, scheduler=scheduler, progress=bar)
    best = ranked[0]
    print(f"{'trial':>5} {'MAE cm':>8} {'MedAE cm':>9}  " + "  ".join(SEARCH_SPACE))
    for t in ranked[:5]:
        vals = "  ".join(f"{getattr(t.filter, k):.4g}" for k in SEARCH_SPACE)
        print(f"{t.index:>5} {t.mae_cm:>8.3f} {t.medae_cm:>9.3f}  {vals}")
    cfg = PipelineConfig().replace(filter=best.filter)
    header = (
        f"# uwbphase tune: best of {trials} trials (seed {seed}, {runs} filter runs each) on\n"
        + "".join(f"#   {p}\n" for p in paths)
        + f"# pooled MAE {best.mae_cm:.3f} cm, MedAE {best.medae_cm:.3f} cm over {best.n} rows"
        + (" (trial 0: the starting configuration)" if best.index == 0 else "")
        + "\n"
    )
    atomic_write_text(output, header + cfg.to_toml())
    print(f"wrote {output}")
    return ranked


__all__ = ["SEARCH_SPACE", "Trial", "draw_trials", "run_tune", "score_job", "tune"]
