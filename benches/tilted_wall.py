"""A wall met at 15 degrees vs the same wall panel perpendicular, on the paper's trajectories.

    .venv/bin/python benches/tilted_wall.py [--duration S] [--seed N] [SCENE ...]

For each trajectory: the full pipeline's MAE and mean signed error on the perpendicular panel,
on the panel turned 15 degrees with the normal named in the config, and on the turned panel
taken as +x (the recording's normal removed, no config normal). One seed (the scene's default
unless --seed), filter seed 0. A program, not a test: it prints what it measures.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from uwbphase import track
from uwbphase.config import PipelineConfig, RadarConfig
from uwbphase.evaluate.metrics import truth_at
from uwbphase.simulator import SCENES, simulate, tilted


def errors_cm_mm(trk, rec, skip_s: float = 1.0) -> tuple[float, float]:
    """(MAE in cm, mean signed error in mm) after the first ``skip_s`` seconds."""
    truth = truth_at(trk.t_s, rec.ground_truth.t_s, rec.ground_truth.distance_m)
    e = trk.distance_m - truth
    keep = np.isfinite(e) & (trk.t_s >= skip_s)
    return float(np.mean(np.abs(e[keep]))) * 100.0, float(np.mean(e[keep])) * 1000.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=[n for n in SCENES if n != "static"])
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--seed", type=int, default=None)
    args = ap.parse_args()
    print("scene               | perpendicular      | 15 deg, named      | 15 deg, taken as +x")
    for name in args.scenes:
        seed = SCENES[name].default_seed if args.seed is None else args.seed
        rec_flat = simulate(tilted(SCENES[name], 0.0), seed, duration_s=args.duration)
        rec_wall = simulate(tilted(SCENES[name], 15.0), seed, duration_s=args.duration)
        unnamed = dataclasses.replace(rec_wall, target_normal=None)
        named = PipelineConfig(radar=RadarConfig(tuple(rec_wall.target_normal)))
        cells = [
            errors_cm_mm(track(rec_flat, seed=0), rec_flat),
            errors_cm_mm(track(unnamed, named, seed=0), rec_wall),
            errors_cm_mm(track(unnamed, seed=0), rec_wall),
        ]
        text = " | ".join(f"{mae:5.2f} cm {bias:+6.1f} mm" for mae, bias in cells)
        print(f"{name:<19} | {text}")


if __name__ == "__main__":
    main()
