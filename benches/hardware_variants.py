"""Hard scenes on radars nobody tuned on: one channel, other capture rates, another antenna
spacing, a wider beam, a weaker direct path.

    .venv/bin/python benches/hardware_variants.py [variant ...]

The hard scenes of `uwbphase.simulator.hard` run on the benchmark's radar (two channels at
125 captures/s together, the paper's rover antennas). A tracker whose constants hold only
there would pass them and fail on the next robot, so this program runs a subset of them with
one `RadarModel` knob changed (VARIANTS), the simulation and filter seeds the scenes' own, and
scores them as the demo does (errors from one second after the start, outside each occlusion
plus one second; a missing estimate is off). A program, not a test: it prints what it measures.
"""

from __future__ import annotations

import sys
from dataclasses import replace

from uwbphase.evaluate.robustness import row_for
from uwbphase.pipeline import track
from uwbphase.simulator.hard import HARD_SCENES, simulate_hard
from uwbphase.simulator.radar import RadarModel

VARIANTS = {
    "channel 5 only": RadarModel(channels=(5,)),
    "channel 9 only": RadarModel(channels=(9,)),
    "60 captures/s": RadarModel(capture_rate_hz=60.0),
    "250 captures/s": RadarModel(capture_rate_hz=250.0),
    "tx 0.3 m ahead, 0.1 m up": RadarModel(tx_position_m=(0.3, 0.0, 0.1)),
    "antenna beam wider (pattern exponent 1)": RadarModel(antenna_pattern_exponent=1.0),
    "LOS 2.4x weaker (absorber 0.25)": RadarModel(los_attenuation=0.25),
}
SCENES = ("fast-start", "shuttle-2s", "stop-and-go", "occlusion", "reflector-30cm-front")


def main(argv: list[str]) -> None:
    print("| radar | scene | MedAE (cm) | AE90 (cm) | % > 20 cm | (re)acquire (s) |")
    print("|---|---|---:|---:|---:|---:|")
    for label in argv or list(VARIANTS):
        for name in SCENES:
            seed = HARD_SCENES[name].default_seed
            rec, sc = simulate_hard(replace(HARD_SCENES[name], radar=VARIANTS[label]), seed)
            trk = track(rec, None, seed=seed)
            truth = rec.ground_truth.distance_at(rec.t_s)
            run = (rec.t_s, trk.distance_m, truth, float(rec.t_s[0]), sc.occlusions_s)
            r = row_for(name, [run])
            print(
                f"| {label} | {name} | {r.medae_cm:.2f} | {r.ae90_cm:.2f} | {r.off_percent:.2f} | "
                f"{r.reacquire_s:.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main(sys.argv[1:])
