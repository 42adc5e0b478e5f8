"""The main job: ``uwbphase demo`` (``uwbphase evaluate`` is evaluation.py).

``run_demo`` simulates the benchmark scenes (8 trajectories and the static trial), runs every
configuration of the paper's section VI over the trajectories, analyses the static trial's
phase drift and writes ``report.md``, ``metrics.json`` and the PNG figures. Everything is written
into a staging directory first and published when all of it succeeded (staging.py).
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from ..errors import InputError
from ..parallel import map_jobs
from .evaluation import DEFAULT_RUNS
from .experiments import (
    CHANNEL_CONFIGURATIONS,
    MAIN_CONFIGURATIONS,
    run_experiments,
)
from .report import package_version
from .staging import DemoResult, finish, progress_fn, staging_for

#: Scene duration and filter runs of ``--quick`` (unless given).
QUICK_DURATION_S = 10.0
QUICK_RUNS = 2
STATIC_SCENE = "static"
#: the robustness section: hard scenes of a quick run, and start moments per trajectory
QUICK_HARD_SCENES = ("fast-start", "occlusion", "close-range")
START_OFFSETS = 20
QUICK_OFFSETS = 3


def _simulate_job(job: tuple[str, int | None, float | None, str]) -> str:
    from ..io import write_recording
    from ..simulator import simulate

    name, seed, duration_s, path = job
    rec = simulate(name, seed, duration_s=duration_s)
    write_recording(path, rec)
    return path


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
    from ..simulator import SCENES
    from ..simulator.hard import HARD_SCENES
    from .plots import all_figures
    from .robustness import robustness_summary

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
    staging = staging_for(out)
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
                _simulate_job, jobs, workers=workers, progress=progress_fn(progress, "simulate")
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
                progress=progress_fn(progress, "evaluate"),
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
            # 5. robustness: the hard scenes and tracking started at any moment
            t = time.perf_counter()
            robustness = robustness_summary(
                [read_recording(p) for p in traj_paths if "fine-motion" not in p],
                QUICK_HARD_SCENES if quick else list(HARD_SCENES),
                QUICK_OFFSETS if quick else START_OFFSETS,
            )
            timings["robustness"] = time.perf_counter() - t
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
            "robustness": robustness,
        }
        return finish(staging, out, results, drift, settings, figures, t0, timings, echo)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


__all__ = ["DemoResult", "run_demo"]
