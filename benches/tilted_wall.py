"""A wall met at 15 degrees vs the same wall panel perpendicular, on the paper's trajectories.

    .venv/bin/python benches/tilted_wall.py [--duration S] [--seeds 1,2] [--halls 2025,1,2]
        [--bare] [SCENE ...]

Columns, each the full pipeline (filter seed 0) on the same trajectory (distance along the
plate's normal) with the same radar seed:

- ``perp``: the 4 m wall panel perpendicular to x;
- ``perp@echo``: the same, its reflectivity scaled so that its echo (antenna gains included) is
  as strong as the turned panel's: the turned panel's specular ray leaves and enters the
  forward-looking antennas about 15 degrees off their axis, which costs about 0.5 dB;
- ``15 named``: the panel turned 15 degrees, the normal named in the config;
- ``15 as +x``: the turned panel with no normal named (the recording's removed): +x assumed.

``--halls`` draws the hall's 200 diffuse scatterers from each seed (2025: the benchmark hall).
For the same distance along the normal the turned panel puts the robot elsewhere in the hall
(``x = 7 - d / cos 15``), so its echo meets other diffuse scatterers: one hall is one draw of
that multipath, and a fair comparison pools several. ``--bare`` removes the clutter, the
diffuse scatterers and the panel's edges (plate, floor bounces and receiver noise only): the
geometry alone. Errors as the evaluation defines them (uwbphase.evaluate.metrics: the first
moving second excluded). A program, not a test: it prints what it measures.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from uwbphase import track
from uwbphase.config import PipelineConfig, RadarConfig
from uwbphase.evaluate.metrics import ErrorStats, track_errors
from uwbphase.simulator import (
    SCENES,
    WALL_PANEL,
    RadarModel,
    simulate,
    specular_echo_amplitude,
    tilted,
)

COLUMNS = ("perp", "perp@echo", "15 named", "15 as +x")
TILT_DEG = 15.0


def errors_m(trk, rec) -> np.ndarray:
    """The track's signed errors that enter the statistics."""
    gt = rec.ground_truth
    return track_errors(trk.t_s, trk.distance_m, gt.t_s, gt.distance_m).valid_error_m


def echo_ratio(flat, wall, radar: RadarModel, distance_m: np.ndarray) -> float:
    """Mean amplitude of the turned panel's specular echo over the flat one's (antenna gains
    and spreading included), over ``distance_m``."""
    wall_echo = specular_echo_amplitude(distance_m, radar, wall.environment)
    return float(
        np.mean(wall_echo) / np.mean(specular_echo_amplitude(distance_m, radar, flat.environment))
    )


def run_scene(name: str, seed: int, hall_seed: int, radar: RadarModel, duration) -> dict:
    """The four columns' errors (m) for one scene, radar seed and hall."""
    spec = SCENES[name]
    flat = tilted(spec, 0.0, hall_seed=hall_seed)
    wall = tilted(spec, TILT_DEG, hall_seed=hall_seed)
    d = spec.distance_m(np.linspace(0.0, spec.duration_s, 200))
    ratio = echo_ratio(flat, wall, radar, d)
    dimmed = dataclasses.replace(WALL_PANEL, reflectivity=WALL_PANEL.reflectivity * ratio)
    flat_dim = tilted(spec, 0.0, dimmed, hall_seed=hall_seed)
    rec_flat = simulate(flat, seed, duration_s=duration, radar=radar)
    rec_dim = simulate(flat_dim, seed, duration_s=duration, radar=radar)
    rec_wall = simulate(wall, seed, duration_s=duration, radar=radar)
    unnamed = dataclasses.replace(rec_wall, target_normal=None)
    named = PipelineConfig(radar=RadarConfig(tuple(rec_wall.target_normal)))
    return {
        "perp": errors_m(track(rec_flat, seed=0), rec_flat),
        "perp@echo": errors_m(track(rec_dim, seed=0), rec_dim),
        "15 named": errors_m(track(unnamed, named, seed=0), rec_wall),
        "15 as +x": errors_m(track(unnamed, seed=0), rec_wall),
        "echo_db": 20.0 * np.log10(ratio),
    }


def cell(e: np.ndarray) -> str:
    s = ErrorStats.from_errors(e)
    return f"{s.mae_cm:5.2f} {s.medae_cm:5.2f} {s.ae90_cm:5.2f} {s.bias_cm * 10:+5.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=[n for n in SCENES if n != "static"])
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument(
        "--seeds", default=None, help="radar seeds, comma-separated (default: the scene's own)"
    )
    ap.add_argument("--halls", default="2025", help="hall seeds, comma-separated")
    ap.add_argument("--bare", action="store_true", help="plate, floor and noise only")
    args = ap.parse_args()
    radar = RadarModel()
    if args.bare:
        radar = dataclasses.replace(
            radar, static_clutter=False, diffuse_count=0, target_scatterers=False
        )
    halls = [int(h) for h in args.halls.split(",")]
    print("cells: MAE MedAE AE90 (cm) bias (mm)")
    print(
        f"{'scene':<18} {'hall':>4} {'seed':>4} {'echo':>6} | "
        + " | ".join(f"{c:<23}" for c in COLUMNS)
    )
    pooled: dict[str, list] = {c: [] for c in COLUMNS}
    per_hall: dict[int, dict[str, list]] = {h: {c: [] for c in COLUMNS} for h in halls}
    for hall_seed in halls:
        for name in args.scenes:
            seeds = (
                [SCENES[name].default_seed]
                if args.seeds is None
                else [int(s) for s in args.seeds.split(",")]
            )
            for seed in seeds:
                r = run_scene(name, seed, hall_seed, radar, args.duration)
                for c in COLUMNS:
                    pooled[c].append(r[c])
                    per_hall[hall_seed][c].append(r[c])
                print(
                    f"{name:<18} {hall_seed:>4} {seed:>4} {r['echo_db']:+5.2f}dB | "
                    + " | ".join(cell(r[c]) for c in COLUMNS),
                    flush=True,
                )
    print(
        f"{'pooled':<18} {'all':>4} {'':>4} {'':>7} | "
        + " | ".join(cell(np.concatenate(pooled[c])) for c in COLUMNS)
    )
    if len(halls) > 1:
        for h in halls:
            print(
                f"{'pooled':<18} {h:>4} {'':>4} {'':>7} | "
                + " | ".join(cell(np.concatenate(per_hall[h][c])) for c in COLUMNS)
            )
        for c in COLUMNS:
            maes = [ErrorStats.from_errors(np.concatenate(per_hall[h][c])).mae_cm for h in halls]
            print(
                f"{c:<10} MAE over halls: mean {np.mean(maes):.2f} cm, std {np.std(maes):.2f} "
                f"cm, range {min(maes):.2f}-{max(maes):.2f} cm"
            )


if __name__ == "__main__":
    main()
