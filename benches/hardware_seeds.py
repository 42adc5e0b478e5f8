"""Hard scenes at one capture rate over filter seeds: how many seeds fail the 0.5 % bar.

    .venv/bin/python benches/hardware_seeds.py RATE N_SEEDS SCENE[,SCENE...]

RATE is the radar's capture rate over all channels (captures/s), or `builtin` for the
benchmark's radar (`RadarModel()`, 125 captures/s). Each scene is simulated once with its own
seed (`HARD_SCENES[name].default_seed`) and tracked with the default configuration at filter
seeds 0 .. N_SEEDS - 1, scored as `benches/hardware_variants.py` and the demo score (errors from
one second after the start, outside each occlusion plus one second). Prints, per scene, the
failing seeds (over 0.5 % of samples more than 20 cm off), the % per seed, the mean MedAE and
the worst (re)acquisition time per seed. A program, not a test: it prints what it measures.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from uwbphase.evaluate.robustness import row_for
from uwbphase.pipeline import track
from uwbphase.simulator.hard import HARD_SCENES, simulate_hard
from uwbphase.simulator.radar import RadarModel

#: the demo's bar: at most this % of samples more than 20 cm off
BAR_PERCENT = 0.5


def main(argv: list[str]) -> None:
    if len(argv) != 3:
        sys.exit(__doc__)
    rate, n_seeds, scenes = argv[0], int(argv[1]), argv[2].split(",")
    radar = RadarModel() if rate == "builtin" else RadarModel(capture_rate_hz=float(rate))
    for name in scenes:
        rec, sc = simulate_hard(
            replace(HARD_SCENES[name], radar=radar), HARD_SCENES[name].default_seed
        )
        truth = rec.ground_truth.distance_at(rec.t_s)
        rows = []
        for fs in range(n_seeds):
            trk = track(rec, None, seed=fs)
            run = (rec.t_s, trk.distance_m, truth, float(rec.t_s[0]), sc.occlusions_s)
            rows.append(row_for(name, [run]))
        off = np.array([r.off_percent for r in rows])
        print(
            f"{rate} {name}: {int((off > BAR_PERCENT).sum())} of {n_seeds} seeds fail; % per seed "
            + " ".join(f"{o:.2f}" for o in off)
            + f"; MedAE mean {np.mean([r.medae_cm for r in rows]):.2f} cm; (re)acquire per seed "
            + " ".join(f"{r.reacquire_s:.2f}" for r in rows),
            flush=True,
        )


if __name__ == "__main__":
    main(sys.argv[1:])
