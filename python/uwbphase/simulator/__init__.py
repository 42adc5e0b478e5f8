"""Physical simulator of the bistatic DW3000 UWB radar and the paper's benchmark scenes.

Modules, one concept each: :mod:`.pulse` (band-limited CIR pulse), :mod:`.environment` (floor,
plate, clutter and diffuse paths by the image method), :mod:`.trajectories` (smooth rover motion),
:mod:`.radar` (oscillators, CIR window, AGC, noise: :class:`RadarModel`, :func:`simulate_plate`),
:mod:`.scenes` (:data:`SCENES`, :func:`simulate`). Pure numpy; no compiled code.

``uwbphase.simulate`` is the function :func:`simulate`; this package was called
``uwbphase.simulate`` until 0.1 (python/uwbphase/simulate/ is its deprecated alias).
"""

from __future__ import annotations

from .environment import Environment, PathSet, Plate, hall, propagation_paths
from .pulse import pulse
from .radar import (
    RadarModel,
    antenna_gain,
    capture_schedule,
    simulate_plate,
    specular_echo_amplitude,
)
from .scenes import (
    EXTRA_SCENES,
    SCENES,
    SIMULATOR_VERSION,
    WALL_PANEL,
    SceneSpec,
    list_scenes,
    simulate,
    tilted,
)
from .trajectories import Hold, Move, Trajectory, fine_motion

__all__ = [
    "EXTRA_SCENES",
    "SCENES",
    "WALL_PANEL",
    "tilted",
    "SIMULATOR_VERSION",
    "Environment",
    "Hold",
    "Move",
    "PathSet",
    "Plate",
    "RadarModel",
    "SceneSpec",
    "Trajectory",
    "antenna_gain",
    "capture_schedule",
    "fine_motion",
    "hall",
    "list_scenes",
    "propagation_paths",
    "pulse",
    "simulate",
    "simulate_plate",
    "specular_echo_amplitude",
]
