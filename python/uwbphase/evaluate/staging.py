"""What ``uwbphase demo`` and ``uwbphase evaluate`` share: the staged report directory.

Everything is first written into a hidden staging directory next to ``out_dir`` and moved into
``out_dir`` only when all of it succeeded (``report.md`` last), so a failure leaves no
half-written report.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..progress import ProgressBar
from .experiments import ExperimentResults
from .report import main_table_text, write_report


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


def progress_fn(
    progress: bool | Callable[[int, int], None], label: str
) -> Callable[[int, int], None] | None:
    if callable(progress):
        return progress
    return ProgressBar(label) if progress else None


def publish(staging: Path, out_dir: Path, names: Sequence[str]) -> list[Path]:
    """Move the staged files into ``out_dir`` (same file system: renames), ``report.md`` last."""
    out_dir.mkdir(parents=True, exist_ok=True)
    order = sorted(names, key=lambda n: (n == "report.md", n))
    moved = []
    for n in order:
        os.replace(staging / n, out_dir / n)
        moved.append(out_dir / n)
    return moved


def finish(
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
    publish(staging, out_dir, names)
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


def staging_for(out_dir: Path) -> Path:
    parent = out_dir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.staging-", dir=parent))


__all__ = ["DemoResult", "finish", "progress_fn", "publish", "staging_for"]


#: how every simulated recording's ``source`` attribute begins (uwbphase.simulator)
SIMULATOR_SOURCE = "uwbphase simulator"


def all_simulated(recordings) -> bool:
    """Whether every recording's ``source`` metadata names the uwbphase simulator."""
    return bool(recordings) and all(
        str(getattr(r, "source", "")).startswith(SIMULATOR_SOURCE) for r in recordings
    )
