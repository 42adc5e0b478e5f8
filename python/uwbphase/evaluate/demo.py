"""The main job: ``uwbphase demo`` and ``uwbphase evaluate``.

``run_demo`` simulates the benchmark scenes (8 trajectories and the static trial), runs every
configuration of the paper's section VI over the trajectories, analyses the static trial's
phase drift and writes ``report.md``, ``metrics.json`` and the PNG figures. Everything is first
written into a hidden staging directory next to ``out_dir`` and moved into ``out_dir`` only
when all of it succeeded (``report.md`` last), so a failure leaves no half-written report.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..parallel import map_jobs
from ..progress import ProgressBar
from .experiments import (
    CHANNEL_CONFIGURATIONS,
    MAIN_CONFIGURATIONS,
    ExperimentResults,
    run_experiments,
)
from .report import main_table_text, package_version, write_report

#: how every simulated recording's ``source`` attribute begins (uwbphase.simulate)
SIMULATOR_SOURCE = "uwbphase simulator"

#: Scene duration and filter runs of ``--quick`` (unless given).
QUICK_DURATION_S = 10.0
QUICK_RUNS = 2
DEFAULT_RUNS = 20
STATIC_SCENE = "static"


@dataclass
class DemoResult:
    """What ``run_demo`` / ``run_evaluate`` produced."""

    out_dir: Path
    report_path: Path
    metrics_path: Path
    figures: list[Path]
    metrics: dict[str, Any]
    results: ExperimentResults
    wall_s: float
    timings_s: dict[str, float] = field(default_factory=dict)


def _progress_fn(
    progress: bool | Callable[[int, int], None], label: str
) -> Callable[[int, int], None] | None:
    if callable(progress):
        return progress
    return ProgressBar(label) if progress else None


def _simulate_job(job: tuple[str, int | None, float | None, str]) -> str:
    from ..io import write_recording
    from ..simulate import simulate

    name, seed, duration_s, path = job
    rec = simulate(name, seed, duration_s=duration_s)
    write_recording(path, rec)
    return path


def _publish(staging: Path, out_dir: Path, names: Sequence[str]) -> list[Path]:
    """Move the staged files into ``out_dir`` (same file system: renames), ``report.md`` last."""
    out_dir.mkdir(parents=True, exist_ok=True)
    order = sorted(names, key=lambda n: (n == "report.md", n))
    moved = []
    for n in order:
        os.replace(staging / n, out_dir / n)
        moved.append(out_dir / n)
    return moved


def _finish(
    staging: Path,
    out_dir: Path,
    results: ExperimentResults,
    drift: Any,
    settings: dict[str, Any],
    figures: list[Path],
    t0: float,
    timings: dict[str, float],
    echo: bool,
) -> DemoResult:
    settings["wall_time_s"] = time.perf_counter() - t0
    settings["timings_s"] = dict(timings)
    write_report(staging, results, drift, settings, [p.name for p in figures])
    names = [p.name for p in figures] + ["metrics.json", "report.md"]
    _publish(staging, out_dir, names)
    import json

    metrics = json.loads((out_dir / "metrics.json").read_text(encoding="utf-8"))
    if echo:
        print(main_table_text(results))
        print(
            f"wrote {out_dir / 'report.md'}, {out_dir / 'metrics.json'} and "
            f"{len(figures)} figures ({settings['wall_time_s']:.1f} s)"
        )
    return DemoResult(
        out_dir,
        out_dir / "report.md",
        out_dir / "metrics.json",
        [out_dir / p.name for p in figures],
        metrics,
        results,
        settings["wall_time_s"],
        timings,
    )


def _staging_for(out_dir: Path) -> Path:
    parent = out_dir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.staging-", dir=parent))


def run_demo(
    out_dir: str | os.PathLike[str] = "uwbphase-report",
    runs: int | None = None,
    quick: bool = False,
    workers: int | None = None,
    progress: bool | Callable[[int, int], None] = True,
    *,
    duration_s: float | None = None,
    scenes: Sequence[str] | None = None,
    echo: bool = True,
) -> DemoResult:
    """Simulate the benchmark scenes, run every configuration, write the report.

    ``runs``: particle-filter runs per configuration and trajectory (default 20, ``quick``: 2).
    ``duration_s``: cut every scene to at most this long (``quick``: 10 s). ``scenes``: the
    trajectories to use (default: every scene but the static one); the static trial is always
    simulated for the drift analysis. ``workers``: processes (default ``os.cpu_count()``).
    ``echo``: print the main table to stdout.
    """
    from ..drift import analyze_drift
    from ..io import open_recording, read_recording
    from ..simulate import SCENES
    from .plots import all_figures

    t0 = time.perf_counter()
    if runs is None:
        runs = QUICK_RUNS if quick else DEFAULT_RUNS
    if duration_s is None and quick:
        duration_s = QUICK_DURATION_S
    trajectories = list(scenes) if scenes is not None else [n for n in SCENES if n != STATIC_SCENE]
    unknown = [n for n in trajectories if n not in SCENES]
    if unknown:
        raise InputError(f"unknown scene(s) {unknown}; known: {list(SCENES)}")
    all_scenes = trajectories + ([STATIC_SCENE] if STATIC_SCENE in SCENES else [])
    out = Path(out_dir)
    staging = _staging_for(out)
    timings: dict[str, float] = {}
    try:
        with tempfile.TemporaryDirectory(prefix="uwbphase-demo-") as tmp:
            # 1. simulate every scene, in parallel, into recording files
            t = time.perf_counter()
            jobs = [
                (n, SCENES[n].default_seed, duration_s, os.path.join(tmp, f"{n}.h5"))
                for n in all_scenes
            ]
            paths = map_jobs(
                _simulate_job, jobs, workers=workers, progress=_progress_fn(progress, "simulate")
            )
            timings["simulate"] = time.perf_counter() - t
            traj_paths = paths[: len(trajectories)]
            # 2. every configuration over the trajectories
            t = time.perf_counter()
            results = run_experiments(
                traj_paths,
                MAIN_CONFIGURATIONS + CHANNEL_CONFIGURATIONS,
                runs=runs,
                names=trajectories,
                workers=workers,
                progress=_progress_fn(progress, "evaluate"),
            )
            timings["experiments"] = time.perf_counter() - t
            # 3. drift of the static trial
            t = time.perf_counter()
            drift = None
            if STATIC_SCENE in all_scenes:
                drift = analyze_drift(read_recording(paths[-1]))
            timings["drift"] = time.perf_counter() - t
            # 4. figures
            t = time.perf_counter()
            truth = {}
            for k in (results.fine_motion, results.high_speed):
                if k is not None:
                    with open_recording(traj_paths[k]) as reader:
                        truth[trajectories[k]] = reader.ground_truth
            heat = read_recording(traj_paths[0]) if traj_paths else None
            figures = all_figures(staging, results, drift, heat, truth)
            del heat
            timings["figures"] = time.perf_counter() - t
        settings = {
            "command": "demo",
            "source": "the built-in simulator (uwbphase.simulate)",
            "simulated": True,
            "quick": quick,
            "runs": runs,
            "seeds": list(range(runs)),
            "scenes": {
                n: {
                    "seed": SCENES[n].default_seed,
                    "duration_s": min(duration_s or math.inf, SCENES[n].duration_s),
                    "description": SCENES[n].description,
                }
                for n in all_scenes
            },
            "workers": workers or os.cpu_count(),
            "package_version": package_version(),
            "python": sys.version.split()[0],
        }
        return _finish(staging, out, results, drift, settings, figures, t0, timings, echo)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def run_evaluate(
    paths: Sequence[str | os.PathLike[str]],
    runs: int = DEFAULT_RUNS,
    out_dir: str | os.PathLike[str] = "uwbphase-evaluation",
    workers: int | None = None,
    progress: bool | Callable[[int, int], None] = True,
    *,
    echo: bool = True,
    scheduler: str | None = None,
    pipeline_config: Any = None,
) -> DemoResult:
    """The main table and the speed bins on recordings with ground truth (refuses a recording
    without ground truth, naming the file). ``scheduler``: a Dask scheduler address to run the
    jobs on (the workers must see the recording paths); default: local processes."""
    from ..io import open_recording
    from .plots import all_figures

    t0 = time.perf_counter()
    if not paths:
        raise InputError("no recordings given")
    paths = [Path(p) for p in paths]
    for p in paths:
        with open_recording(p) as reader:
            if reader.ground_truth is None:
                raise InputError(
                    f"{p}: recording has no ground truth (/ground_truth); evaluate needs it"
                )
    names = _unique_names(paths)
    out = Path(out_dir)
    staging = _staging_for(out)
    timings: dict[str, float] = {}
    try:
        t = time.perf_counter()
        results = run_experiments(
            [str(p.resolve()) for p in paths],
            MAIN_CONFIGURATIONS,
            runs=runs,
            names=names,
            workers=workers,
            scheduler=scheduler,
            pipeline_config=pipeline_config,
            progress=_progress_fn(progress, "evaluate"),
        )
        timings["experiments"] = time.perf_counter() - t
        t = time.perf_counter()
        figures = all_figures(staging, results)
        timings["figures"] = time.perf_counter() - t
        settings = {
            "command": "evaluate",
            "source": "recordings " + ", ".join(str(p) for p in paths),
            # from the files' metadata: the simulator names itself in every recording's source
            "simulated": all_simulated(results.recordings),
            "runs": runs,
            "seeds": list(range(runs)),
            "recordings": [str(p) for p in paths],
            "workers": workers or os.cpu_count(),
            "package_version": package_version(),
            "python": sys.version.split()[0],
        }
        return _finish(staging, out, results, None, settings, figures, t0, timings, echo)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def all_simulated(recordings: Sequence[Any]) -> bool:
    """Whether every recording's ``source`` metadata names the uwbphase simulator."""
    return bool(recordings) and all(
        str(getattr(r, "source", "")).startswith(SIMULATOR_SOURCE) for r in recordings
    )


def _unique_names(paths: Sequence[Path]) -> list[str]:
    names: list[str] = []
    for p in paths:
        n, k = p.stem, 2
        while n in names:
            n, k = f"{p.stem}-{k}", k + 1
        names.append(n)
    return names


__all__ = ["DemoResult", "run_demo", "run_evaluate"]
