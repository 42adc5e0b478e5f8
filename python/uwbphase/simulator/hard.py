"""Hard scenes: what makes a tracker lose its target, in the benchmark hall.

Each scene is a trajectory plus, where it needs one, a time-varying change of the world: the
plate hidden for a while (occlusion), or a strong reflector that comes and goes. They test
robust acquisition, loss detection and recovery (docs/robustness.md); none of them tunes
anything. A scene returns its recording and the time windows a fair evaluation leaves out
(occlusions: no method can see the target then).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..io import GroundTruth, Recording
from .environment import (
    PATH_CLUTTER,
    PATH_PLATE,
    PATH_PLATE_FLOOR,
    PATH_TARGET_SCATTERER,
    Environment,
    PathSet,
)
from .radar import RadarModel, capture_schedule, simulate_plate
from .scenes import HALL
from .trajectories import Hold, Move, Trajectory

__all__ = ["HardScene", "HARD_SCENES", "simulate_hard"]

#: Fraction of the plate's amplitude left while it is hidden (a person or a box in front of it).
OCCLUDED_GAIN = 0.03
#: Seconds over which an occluder or a transient reflector fades in or out.
FADE_S = 0.1


@dataclass(frozen=True)
class Reflector:
    """A point reflector (world position, m; strength rho, m) present from ``on_s`` to
    ``off_s`` (inf: always)."""

    position_m: tuple[float, float, float]
    rho_m: float
    phase_rad: float = 0.5
    on_s: float = 0.0
    off_s: float = float("inf")


@dataclass(frozen=True)
class HardScene:
    """A trajectory, optional occlusions and reflectors, and where tracking starts."""

    name: str
    description: str
    trajectory: Trajectory
    start_s: float = 0.0
    occlusions_s: tuple[tuple[float, float], ...] = ()
    reflectors: tuple[Reflector, ...] = ()
    noise_scale: float = 1.0
    default_seed: int = 100
    radar: RadarModel = field(default_factory=RadarModel)


def _window(t: np.ndarray, on: float, off: float) -> np.ndarray:
    """1 inside [on, off], 0 outside, linear fades of FADE_S at both ends."""
    rise = np.clip((t - on) / FADE_S + 0.5, 0.0, 1.0)
    fall = np.clip((off - t) / FADE_S + 0.5, 0.0, 1.0)
    return np.minimum(rise, fall)


def _path_gain(scene: HardScene, n_extra: int) -> Callable[[np.ndarray, PathSet], np.ndarray]:
    """Per-path gains: the plate's paths dimmed in the occlusions, the scene's reflectors (the
    last ``n_extra`` clutter paths) switched on and off."""

    def gain(t: np.ndarray, paths: PathSet) -> np.ndarray:
        g = np.ones((t.shape[0], paths.kind.shape[0]))
        plate = np.isin(paths.kind, (PATH_PLATE, PATH_PLATE_FLOOR, PATH_TARGET_SCATTERER))
        for on, off in scene.occlusions_s:
            hidden = _window(t, on, off)[:, None]
            g[:, plate] *= 1.0 - (1.0 - OCCLUDED_GAIN) * hidden
        clutter = np.flatnonzero(paths.kind == PATH_CLUTTER)
        for col, r in zip(clutter[len(clutter) - n_extra :], scene.reflectors, strict=True):
            g[:, col] *= _window(t, r.on_s, r.off_s)
        return g

    return gain


def _environment(scene: HardScene) -> Environment:
    if not scene.reflectors:
        return HALL
    pos = np.array([r.position_m for r in scene.reflectors], dtype=np.float64)
    return replace(
        HALL,
        clutter_m=np.vstack([HALL.clutter_m, pos]),
        clutter_rho_m=np.concatenate([HALL.clutter_rho_m, [r.rho_m for r in scene.reflectors]]),
        clutter_phase_rad=np.concatenate(
            [HALL.clutter_phase_rad, [r.phase_rad for r in scene.reflectors]]
        ),
    )


def simulate_hard(scene: HardScene | str, seed: int | None = None) -> tuple[Recording, HardScene]:
    """The scene's recording from its start time on (times keep the scene's clock)."""
    if isinstance(scene, str):
        try:
            scene = HARD_SCENES[scene]
        except KeyError:
            known = ", ".join(HARD_SCENES)
            raise ValueError(f"unknown hard scene {scene!r}; known: {known}") from None
    seed = scene.default_seed if seed is None else int(seed)
    radar = scene.radar
    if scene.noise_scale != 1.0:
        radar = replace(
            radar, noise_std=tuple((c, s * scene.noise_scale) for c, s in radar.noise_std)
        )
    s_schedule, s_radar = np.random.SeedSequence(seed).spawn(2)
    t, ch = capture_schedule(scene.trajectory.duration_s, radar, np.random.default_rng(s_schedule))
    keep = t >= scene.start_s
    t, ch = t[keep], ch[keep]
    tg = np.arange(scene.start_s, scene.trajectory.duration_s, 0.01)
    rec = simulate_plate(
        scene.trajectory.distance_m(t),
        t,
        ch,
        radar,
        s_radar,
        environment=_environment(scene),
        ground_truth=GroundTruth(tg, scene.trajectory.distance_m(tg)),
        source=f"uwbphase hard scene {scene.name}, seed {seed}",
        path_gain=_path_gain(scene, len(scene.reflectors)),
    )
    return rec, scene


def _build() -> dict[str, HardScene]:
    plate_x = HALL.plate.x_m
    shuttle = tuple(Move(4.0 if k % 2 == 0 else 2.5, 1.0) for k in range(10))
    stop_go = tuple(s for k in range(1, 7) for s in (Move(5.0 - 0.55 * k, 1.0), Hold(0.6))) + tuple(
        s for k in range(1, 4) for s in (Move(1.7 + 0.8 * k, 1.0), Hold(0.6))
    )
    approach = Trajectory(5.2, (Hold(1.0), Move(1.6, 0.5), Hold(1.5)), 1.5)
    scenes = [
        HardScene(
            "fast-start",
            "Tracking starts at 2.5 m/s in the middle of a 5.8 -> 1.2 m dash, then back at 2 m/s.",
            Trajectory(5.8, (Move(1.2, 2.5), Hold(1.0), Move(4.8, 2.0), Hold(1.0)), 5.0),
            start_s=0.6,
        ),
        HardScene(
            "shuttle-2s",
            "Shuttle 2.5 <-> 4.0 m at 1 m/s reversing every ~2 s; tracking starts mid-leg.",
            Trajectory(2.5, shuttle, 3.0),
            start_s=0.9,
        ),
        HardScene(
            "stop-and-go",
            "0.55-0.8 m steps at 1 m/s with 0.6 s stops, 5.0 -> 1.7 -> 4.1 m; starts mid-step.",
            Trajectory(5.0, stop_go, 3.0),
            start_s=0.5,
        ),
        HardScene(
            "noise-2x",
            "Legs at 0.4-1.5 m/s between 1.4 and 5.6 m with twice the receiver noise.",
            Trajectory(
                1.4,
                (Move(2.6, 0.4), Move(4.2, 0.9), Move(5.6, 1.3), Move(2.8, 1.5), Move(1.5, 0.6)),
                1.5,
            ),
            start_s=1.0,
            noise_scale=2.0,
        ),
        HardScene(
            "reflector-elsewhere",
            "Approach 5.2 -> 1.6 m at 0.5 m/s; for 3 s a reflector shows up 0.8 m in front of the "
            "plate, beside the lane (a cart pushed into view), placed to be about 1-2x the "
            "plate's echo (point-scatterer vs plate spreading, antenna gains left out).",
            approach,
            reflectors=(Reflector((plate_x - 0.8, 0.5, 0.4), 1.0, on_s=4.0, off_s=7.0),),
        ),
        HardScene(
            "reflector-30cm-front",
            "Approach 5.2 -> 1.6 m at 0.5 m/s; for 3 s a reflector stands 30 cm in front of the "
            "plate, placed to be about 1-2x the plate's echo (spreading only, as above).",
            approach,
            reflectors=(Reflector((plate_x - 0.3, 0.3, 0.45), 1.3, on_s=4.0, off_s=7.0),),
        ),
        HardScene(
            "occlusion",
            "Shuttle 2.0 <-> 4.5 m at 0.8 m/s; the plate is hidden for 0.5, 1.0 and 1.5 s.",
            Trajectory(2.0, tuple(Move(4.5 if k % 2 == 0 else 2.0, 0.8) for k in range(5)), 1.5),
            occlusions_s=((3.0, 3.5), (7.0, 8.0), (11.5, 13.0)),
        ),
        HardScene(
            "close-range",
            "Close range: 1.1 -> 0.5 -> 1.1 -> 0.6 m at 0.2-0.4 m/s (the echo 1.9-4.5 bins after "
            "the LOS).",
            Trajectory(
                1.1,
                (Hold(1.0), Move(0.5, 0.2), Hold(1.0), Move(1.1, 0.3), Hold(1.0), Move(0.6, 0.4)),
                1.5,
            ),
        ),
    ]
    return {s.name: s for s in scenes}


#: The hard scenes, by name.
HARD_SCENES: dict[str, HardScene] = _build()
