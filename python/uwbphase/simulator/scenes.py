"""The benchmark scenes: the paper's 8 trajectories (1.29-5.65 m, up to 1.7 m/s) and the 55 s
static trial, all in the same simulated hall (the paper recorded everything in one lab).

A scene is data (:class:`SceneSpec`): its trajectory is a deterministic function of time and its
environment is fixed, so every noise seed sees the same motion in the same hall. Only the radar's
random state (capture jitter, oscillator phases, AGC, noise, MOCAP noise) depends on the seed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..arguments import as_float, as_int
from ..errors import InputError
from ..io import GroundTruth, Recording
from .environment import Environment, Plate, hall
from .radar import RadarModel, capture_schedule, simulate_plate
from .trajectories import Hold, Move, Trajectory, fine_motion

__all__ = [
    "SIMULATOR_VERSION",
    "SceneSpec",
    "SCENES",
    "EXTRA_SCENES",
    "WALL_PANEL",
    "list_scenes",
    "tilted",
    "simulate",
]

SIMULATOR_VERSION = "0.1"

#: The hall shared by all scenes (fixed clutter + 200 diffuse scatterers from seed 2025).
HALL = hall(2025)


@dataclass(frozen=True)
class SceneSpec:
    """One benchmark scene: a named, described, reproducible trajectory in a fixed hall."""

    name: str
    description: str
    duration_s: float
    default_seed: int
    trajectory: Trajectory
    environment: Environment = field(default=HALL, compare=False)

    def distance_m(self, t_s: np.ndarray) -> np.ndarray:
        """True plate distance at ``t_s`` (no MOCAP noise), metres."""
        return self.trajectory.distance_m(t_s)

    def velocity_mps(self, t_s: np.ndarray) -> np.ndarray:
        """True rate of change of the distance at ``t_s``, m/s."""
        return self.trajectory.velocity_mps(t_s)


def _scene(name: str, description: str, seed: int, trajectory: Trajectory) -> SceneSpec:
    return SceneSpec(name, description, float(math.ceil(trajectory.duration_s)), seed, trajectory)


def _build() -> dict[str, SceneSpec]:
    a = 1.5  # rover acceleration limit, m/s^2
    scenes = [
        _scene(
            "traj1-approach",
            "Slow approach 5.6 -> 1.35 m at 0.5 m/s (below both phase-ambiguity speeds).",
            1,
            Trajectory(5.6, (Hold(3.0), Move(1.35, 0.5), Hold(3.0)), a),
        ),
        _scene(
            "traj2-recede",
            "Recede 1.3 -> 5.5 m at 0.65 m/s (ambiguous for ch 9 only), then creep back to "
            "4.0 m at 0.3 m/s.",
            2,
            Trajectory(1.3, (Hold(2.0), Move(5.5, 0.65), Hold(1.5), Move(4.0, 0.3), Hold(2.0)), a),
        ),
        _scene(
            "traj3-fast",
            "Fastest trial: full-range sweeps 5.65 <-> 1.29 m at 1.7 m/s (above both "
            "ambiguity speeds), then 1.2 m/s to 3.5 m.",
            3,
            Trajectory(
                5.65,
                (
                    Hold(1.5),
                    Move(1.29, 1.7),
                    Hold(1.5),
                    Move(5.6, 1.7),
                    Hold(1.5),
                    Move(1.35, 1.7),
                    Hold(1.5),
                    Move(3.5, 1.2),
                    Hold(1.5),
                ),
                a,
            ),
        ),
        _scene(
            "traj4-shuttle",
            "Shuttle between 2.0 and 4.5 m at 1.0 m/s, six legs with short stops.",
            4,
            Trajectory(
                2.0,
                (Hold(1.5),)
                + tuple(
                    s for k in range(6) for s in (Move(4.5 if k % 2 == 0 else 2.0, 1.0), Hold(0.8))
                ),
                a,
            ),
        ),
        _scene(
            "traj5-stop-and-go",
            "Stop-and-go approach 5.4 -> 1.5 m in 0.65 m steps (~0.8 m/s) with 1.5 s stops, "
            "then back to 4.0 m at 1.0 m/s.",
            5,
            Trajectory(
                5.4,
                (Hold(1.5),)
                + tuple(s for k in range(1, 7) for s in (Move(5.4 - 0.65 * k, 0.8), Hold(1.5)))
                + (Move(4.0, 1.0), Hold(1.5)),
                a,
            ),
        ),
        _scene(
            "traj6-slow",
            "Slow moves: 3.0 -> 1.6 m at 0.3 m/s, 1.6 -> 4.8 m at 0.35 m/s, 4.8 -> 3.2 m "
            "at 0.2 m/s.",
            6,
            Trajectory(
                3.0,
                (
                    Hold(1.5),
                    Move(1.6, 0.3),
                    Hold(2.0),
                    Move(4.8, 0.35),
                    Hold(2.0),
                    Move(3.2, 0.2),
                    Hold(1.5),
                ),
                a,
            ),
        ),
        _scene(
            "traj7-mixed-speed",
            "Legs at 0.4, 0.9, 1.3, 1.5 and 0.6 m/s between 1.4 and 5.6 m: every speed regime "
            "of the paper's speed analysis.",
            7,
            Trajectory(
                1.4,
                (
                    Hold(1.5),
                    Move(2.6, 0.4),
                    Hold(0.5),
                    Move(4.2, 0.9),
                    Hold(0.5),
                    Move(5.6, 1.3),
                    Hold(1.0),
                    Move(2.8, 1.5),
                    Hold(0.5),
                    Move(1.5, 0.6),
                    Hold(1.5),
                ),
                a,
            ),
        ),
        _scene(
            "fine-motion",
            "Irregular back-and-forth steps of 1-20 cm at 0.05-0.35 m/s around 2.5 m.",
            8,
            fine_motion(2.5, 30.0, seed=8),
        ),
        _scene(
            "static",
            "Robot and plate still for 55 s, plate at 3.38 m (target near CIR bin 28): phase "
            "drift-cancellation trial.",
            9,
            Trajectory(3.38, (Hold(55.0),), a),
        ),
    ]
    return {s.name: s for s in scenes}


#: The benchmark scenes, in order: the 8 trajectories, then "static".
SCENES: dict[str, SceneSpec] = _build()


def list_scenes() -> list[SceneSpec]:
    """All benchmark scenes in order."""
    return list(SCENES.values())


#: A wall panel (4 m wide steel sheet): wide enough that, turned by 15 degrees, the specular
#: point (``d tan 15 deg`` beside its centre line: 1.5 m at 5.65 m) and its first Fresnel zone
#: (radius ``sqrt(lambda d / 2)``, 0.36 m at 5.65 m on channel 5) stay on its face over the
#: benchmark's distances. Its edge scatterers sit at +-2 m; the rest as the benchmark plate.
WALL_PANEL = Plate(
    width_m=4.0,
    attached_m=((0.0, 2.0, 0.34), (0.0, -2.0, 0.34)) + Plate().attached_m[2:],
)


def tilted(
    spec: SceneSpec, tilt_deg: float, plate: Plate | None = None, *, hall_seed: int = 2025
) -> SceneSpec:
    """``spec`` with its plate (default: :data:`WALL_PANEL`) turned by ``tilt_deg`` about the
    vertical axis; the trajectory is the distance along the plate's normal.

    ``hall_seed`` draws the hall's diffuse scatterers (:func:`.environment.hall`; 2025: the
    benchmark hall). For the same distance along the normal a turned plate puts the robot at
    another place in the hall (``x = plate.x_m - d / cos(tilt)``), so its echo meets other
    diffuse scatterers; comparing tilts fairly means averaging over several halls.
    """
    panel = dataclasses.replace(plate or WALL_PANEL, tilt_deg=float(tilt_deg))
    seed = as_int("hall_seed", hall_seed)
    hall_note = "" if seed == 2025 else f" Hall seed {seed}."
    return dataclasses.replace(
        spec,
        name=f"{spec.name}-tilt{tilt_deg:g}deg" + ("" if seed == 2025 else f"-hall{seed}"),
        description=f"{spec.description} Plate turned {tilt_deg:g} deg about the vertical."
        + hall_note,
        environment=hall(seed, plate=panel),
    )


def _build_extra() -> dict[str, SceneSpec]:
    wall = dataclasses.replace(
        tilted(SCENES["traj1-approach"], 15.0),
        name="tilted-wall",
        description="A 4 m wall panel turned 15 deg about the vertical (its normal 15 deg off the "
        "radar's x axis), approached as in traj1-approach (5.6 -> 1.35 m along the normal at "
        "0.5 m/s).",
    )
    return {wall.name: wall}


#: Scenes beyond the paper's benchmark (not in :data:`SCENES`, so not in the demo).
EXTRA_SCENES: dict[str, SceneSpec] = _build_extra()


def _resolve(scene: str | SceneSpec) -> SceneSpec:
    if isinstance(scene, SceneSpec):
        return scene
    try:
        return {**SCENES, **EXTRA_SCENES}[scene]
    except (KeyError, TypeError):
        known = ", ".join([*SCENES, *EXTRA_SCENES])
        raise InputError(f"unknown scene {scene!r}; known scenes: {known}") from None


def simulate(
    scene: str | SceneSpec,
    seed: int | None = None,
    *,
    duration_s: float | None = None,
    radar: RadarModel | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Recording:
    """Simulate one scene; returns a :class:`~uwbphase.io.Recording` with 100 Hz ground truth.

    ``seed`` None uses the scene's default seed; ``duration_s`` truncates the scene (quick runs);
    ``progress(done, total)`` is called once per synthesised block of captures.
    Reproducibility: same scene, seed, duration, radar model and package version give
    bit-identical arrays (numpy PCG64 streams spawned from ``np.random.SeedSequence(seed)``).
    """
    spec = _resolve(scene)
    radar = radar or RadarModel()
    seed = spec.default_seed if seed is None else as_int("seed", seed)
    if seed < 0:
        raise InputError(f"seed: expected an integer >= 0, got {seed}")
    duration = spec.duration_s
    if duration_s is not None:
        duration_s = as_float("duration_s", duration_s)
        if not duration_s > 0:
            raise InputError(f"duration_s: expected a number > 0, got {duration_s}")
        duration = min(duration_s, spec.duration_s)
    s_schedule, s_radar, s_mocap = np.random.SeedSequence(seed).spawn(3)
    t, ch = capture_schedule(duration, radar, np.random.default_rng(s_schedule))
    d = spec.trajectory.distance_m(t)
    # MOCAP ground truth at 100 Hz: d(t_g) + N(0, sigma_mocap^2)
    tg = (
        np.arange(int(np.floor(duration * radar.ground_truth_rate_hz + 1e-9)) + 1)
        / radar.ground_truth_rate_hz
    )
    dg = spec.trajectory.distance_m(tg) + np.random.default_rng(s_mocap).normal(
        0.0, radar.ground_truth_noise_m, tg.shape[0]
    )
    source = f"uwbphase simulator {SIMULATOR_VERSION}, scene {spec.name}, seed {seed}"
    return simulate_plate(
        d,
        t,
        ch,
        radar,
        s_radar,
        environment=spec.environment,
        ground_truth=GroundTruth(tg, dg),
        source=source,
        progress=progress,
    )
