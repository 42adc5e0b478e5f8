"""Hard scenes the suite does not contain: other seeds, speeds, reflector placements, stops.

    .venv/bin/python benches/robustness_variants.py [seeds] [variants] [halls]

The demo's robustness table runs each hard scene of `uwbphase.simulator.hard` once, with its
default seed. A tracker can pass that table by luck, so this program asks what a different
realisation of the noise and the capture times (``seeds``), or a scene of the same kind that
nobody tuned anything on (``variants``: faster shuttles, shorter stops, a longer occlusion
while moving fast, 3x the noise, persistent reflectors beside the plate, docking at 0.5-0.8 m,
tracking started while standing still near a wall, the radar mounted at 12 or 45 cm instead of
25 cm), does, and ``halls`` runs the hard scenes in other halls (the benchmark hall's diffuse
scatterers drawn from :data:`OTHER_HALLS`). Scored as the demo scores (errors
from one second after the start, outside each occlusion plus one second; a missing estimate
is off). A program, not a test: it prints what it measures.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace

from uwbphase.evaluate.robustness import row_for
from uwbphase.pipeline import track
from uwbphase.simulator import hard
from uwbphase.simulator.environment import hall
from uwbphase.simulator.hard import HARD_SCENES, HardScene, Reflector, simulate_hard
from uwbphase.simulator.radar import RadarModel
from uwbphase.simulator.scenes import HALL
from uwbphase.simulator.trajectories import Hold, Move, Trajectory

#: Seeds besides each scene's default.
OTHER_SEEDS = (7, 21)
#: Hall seeds besides the benchmark's (2025).
OTHER_HALLS = (1, 2, 3)


def shuttle(a_m: float, b_m: float, speed_mps: float, legs: int) -> Trajectory:
    return Trajectory(
        a_m, tuple(Move(b_m if k % 2 == 0 else a_m, speed_mps) for k in range(legs)), 1.0
    )


def variants() -> list[tuple[str, HardScene]]:
    """Scenes of the suite's kinds, with other numbers (reflectors in world coordinates: the
    plate's plane is x = HALL.plate.x_m, so `px - f` stands `f` in front of it)."""
    px = HALL.plate.x_m
    steps = tuple(x for k in range(8) for x in (Move(4.8 - 0.4 * (k + 1), 0.8), Hold(0.25)))
    beside = Trajectory(1.3, (Move(2.0, 0.3), Move(1.3, 0.3), Move(2.0, 0.5)), 1.0)
    scenes = [
        ("shuttle at 1.5 m/s", HardScene("v", "", shuttle(2.5, 4.5, 1.5, 6), start_s=1.7)),
        ("shuttle at 2.2 m/s", HardScene("v", "", shuttle(2.0, 4.8, 2.2, 6), start_s=1.9)),
        ("0.4 m steps, 0.25 s stops", HardScene("v", "", Trajectory(4.8, steps, 1.0), start_s=0.3)),
        (
            "hidden 1.2 and 0.6 s at 1.4 m/s",
            HardScene("v", "", shuttle(2.0, 4.8, 1.4, 5), occlusions_s=((2.5, 3.7), (6.0, 6.6))),
        ),
        ("3x the receiver noise", replace(HARD_SCENES["noise-2x"], noise_scale=3.0)),
    ]
    for lateral, front, rho in ((1.0, 0.3, 1.0), (1.5, -0.5, 1.0), (2.0, 1.0, 1.5)):
        refl = (Reflector((px - front, lateral, 0.3), rho),)
        label = f"reflector {lateral} m beside, {front} m in front, always"
        scenes.append((label, HardScene("v", "", beside, reflectors=refl)))
    scenes += travelling_reflectors(px)
    for stop_m in (0.5, 0.65, 0.8):
        dock = Trajectory(2.5, (Move(stop_m, 0.5), Hold(2.0), Move(1.5, 0.5)), 1.0)
        scenes.append((f"docking: stop 2 s at {stop_m} m", HardScene("v", "", dock)))
    for start_m in (0.6, 0.8):
        near = Trajectory(start_m, (Hold(0.5), Move(1.0, 0.3), Move(0.55, 0.2)), 1.0)
        scenes.append((f"started standing at {start_m} m", HardScene("v", "", near)))
    # another radar mount: the floor bounce (and the plate-floor paths) at other delays
    for height_m in (0.12, 0.45):
        for name in ("occlusion", "close-range"):
            other = replace(HARD_SCENES[name], radar=RadarModel(mount_height_m=height_m))
            scenes.append((f"{name}, radar {height_m} m above the floor", other))
    return scenes


def travelling_reflectors(px: float) -> list[tuple[str, HardScene]]:
    """A reflector near the plate, static in the same world (it approaches the robot with the
    plate): reflector-30cm-front with other distances, strengths, speeds and durations."""

    def approach(speed_mps: float) -> Trajectory:
        return Trajectory(5.2, (Hold(1.0), Move(1.6, speed_mps), Hold(1.5)), 1.5)

    def near(front_m: float, rho: float, on_off_s=(4.0, 7.0), lateral_m=0.3, height_m=0.45):
        on_s, off_s = on_off_s
        return (Reflector((px - front_m, lateral_m, height_m), rho, on_s=on_s, off_s=off_s),)

    legs = tuple(Move(4.0 if k % 2 == 0 else 2.0, 0.8) for k in range(4))
    cases = [
        ("0.3 m in front, 2x", approach(0.5), near(0.3, 2.0)),
        ("0.3 m behind, 2x", approach(0.5), near(-0.3, 2.0)),
        ("0.2 m in front, 2x", approach(0.5), near(0.2, 2.0)),
        ("0.45 m in front, 2x", approach(0.5), near(0.45, 2.0)),
        ("0.3 m in front, 0.8 m aside", approach(0.5), near(0.3, 1.3, lateral_m=0.8, height_m=0.3)),
        ("0.3 m in front, at 1 m/s", approach(1.0), near(0.3, 1.3, (2.5, 4.0))),
        ("0.25 m in front, shuttle", Trajectory(2.0, legs, 1.0), near(0.25, 1.0, (2.0, 8.0))),
        ("0.3 m in front from the start", approach(0.5), near(0.3, 1.3, (0.0, math.inf))),
        ("0.3 m in front, 2x, from 7 s on", approach(0.5), near(0.3, 2.0, (7.0, math.inf))),
        ("0.3 m in front, at 1 m/s, from 4 s on", approach(1.0), near(0.3, 1.3, (4.0, math.inf))),
    ]
    return [
        (f"travelling reflector {label}", HardScene("v", "", traj, reflectors=refl))
        for label, traj, refl in cases
    ]


def score(label: str, scene: HardScene | str, seed: int) -> None:
    rec, sc = simulate_hard(scene, seed)
    trk = track(rec, None, seed=seed)
    truth = rec.ground_truth.distance_at(rec.t_s)
    r = row_for(label, [(rec.t_s, trk.distance_m, truth, float(rec.t_s[0]), sc.occlusions_s)])
    print(
        f"| {label} | {seed} | {r.medae_cm:.2f} | {r.ae90_cm:.2f} | {r.off_percent:.2f} | "
        f"{r.reacquire_s:.2f} |",
        flush=True,
    )


def in_other_halls() -> None:
    """Each hard scene, with its default seed, in each of :data:`OTHER_HALLS`."""
    benchmark = hard.HALL
    try:
        for hall_seed in OTHER_HALLS:
            hard.HALL = hall(hall_seed)  # (the hard scenes' environment is this module's HALL)
            for name in HARD_SCENES:
                score(f"{name}, hall {hall_seed}", name, HARD_SCENES[name].default_seed)
    finally:
        hard.HALL = benchmark


def main(argv: list[str]) -> None:
    which = set(argv) or {"seeds", "variants", "halls"}
    print("| scene | seed | MedAE (cm) | AE90 (cm) | % > 20 cm | (re)acquire (s) |")
    print("|---|---:|---:|---:|---:|---:|")
    if "seeds" in which:
        for name in HARD_SCENES:
            for seed in OTHER_SEEDS:
                score(name, name, seed)
    if "variants" in which:
        for label, scene in variants():
            # (the mount-height variants keep their scene's own seed)
            seed = scene.default_seed if scene.name != "v" else 3
            score(label, scene, seed)
    if "halls" in which:
        in_other_halls()


if __name__ == "__main__":
    main(sys.argv[1:])
