"""``uwbphase evaluate``: the main table and the speed bins on the user's recordings (with
ground truth), written as a report like the demo's (staged, then published: staging.py)."""

from __future__ import annotations

import os
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..errors import InputError
from .experiments import MAIN_CONFIGURATIONS, run_experiments
from .report import package_version
from .staging import DemoResult, all_simulated, finish, progress_fn, staging_for

#: runs per configuration (seeds 0..runs-1)
DEFAULT_RUNS = 20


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
    staging = staging_for(out)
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
            progress=progress_fn(progress, "evaluate"),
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
        return finish(staging, out, results, None, settings, figures, t0, timings, echo)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _unique_names(paths: Sequence[Path]) -> list[str]:
    names: list[str] = []
    for p in paths:
        n, k = p.stem, 2
        while n in names:
            n, k = f"{p.stem}-{k}", k + 1
        names.append(n)
    return names


__all__ = ["DEFAULT_RUNS", "run_evaluate"]
