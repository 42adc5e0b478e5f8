"""Deterministic target-distance trajectories d(t) built from smooth rover moves.

A trajectory is a start distance and a list of segments: :class:`Hold` (stand still) and
:class:`Move` (drive to a distance at a cruise speed). Every move uses a cosine-ramp trapezoid
velocity profile, so velocity and acceleration are continuous and ``|a| <= accel_mps2``:

    ramp up   (0 <= tau < Ta):  v = V (1 - cos(pi tau / Ta)) / 2,   Ta = pi V / (2 A)
    cruise    (Ta <= tau < Ta + Tc):  v = V
    ramp down:                  v = V (1 + cos(pi u / Ta)) / 2,     u = tau - Ta - Tc

peak acceleration ``V pi / (2 Ta) = A``. A move too short to reach ``V`` lowers the cruise speed
to ``V = sqrt(2 A |dd| / pi)`` (no cruise phase). Positions are the closed-form integrals.

Trajectories are pure functions of their parameters: no randomness at evaluation time (the
fine-motion generator draws its irregular moves once from its own fixed seed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["Hold", "Move", "Trajectory", "fine_motion"]


@dataclass(frozen=True)
class Hold:
    """Stand still for ``duration_s``."""

    duration_s: float


@dataclass(frozen=True)
class Move:
    """Drive to ``to_m`` (target distance) with cruise speed ``speed_mps`` (> 0)."""

    to_m: float
    speed_mps: float


@dataclass(frozen=True)
class _Piece:
    t0_s: float
    d0_m: float
    sign: float  # +1 receding, -1 approaching, 0 hold
    cruise_mps: float
    ramp_s: float
    cruise_s: float

    @property
    def duration_s(self) -> float:
        return 2.0 * self.ramp_s + self.cruise_s


@dataclass(frozen=True)
class Trajectory:
    """Target distance d(t) >= 0 along +x, metres, for t in [0, duration_s] (held outside)."""

    start_m: float
    segments: tuple[Hold | Move, ...]
    accel_mps2: float = 1.5
    #: Time the trajectory is extended by at the end (standing still), s.
    tail_s: float = 0.0

    @cached_property
    def _pieces(self) -> tuple[_Piece, ...]:
        pieces: list[_Piece] = []
        t, d = 0.0, float(self.start_m)
        a = float(self.accel_mps2)
        for seg in self.segments:
            if isinstance(seg, Hold):
                if seg.duration_s < 0:
                    raise ValueError(f"Hold duration must be >= 0, got {seg.duration_s}")
                pieces.append(_Piece(t, d, 0.0, 0.0, 0.0, float(seg.duration_s)))
                t += float(seg.duration_s)
                continue
            if seg.speed_mps <= 0:
                raise ValueError(f"Move speed must be > 0, got {seg.speed_mps}")
            delta = float(seg.to_m) - d
            dist = abs(delta)
            if dist == 0.0:
                continue
            v = float(seg.speed_mps)
            ramp = math.pi * v / (2.0 * a)  # Ta = pi V / (2 A)
            if v * ramp > dist:  # two ramps cover V Ta: too short to cruise
                v = math.sqrt(2.0 * a * dist / math.pi)
                ramp = math.pi * v / (2.0 * a)
            cruise = (dist - v * ramp) / v
            pieces.append(_Piece(t, d, math.copysign(1.0, delta), v, ramp, max(cruise, 0.0)))
            t += pieces[-1].duration_s
            d = float(seg.to_m)
        if self.tail_s > 0:
            pieces.append(_Piece(t, d, 0.0, 0.0, 0.0, float(self.tail_s)))
        if not pieces:
            pieces.append(_Piece(0.0, d, 0.0, 0.0, 0.0, 0.0))
        return tuple(pieces)

    @property
    def duration_s(self) -> float:
        last = self._pieces[-1]
        return last.t0_s + last.duration_s

    def _evaluate(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t_s, dtype=np.float64)
        pieces = self._pieces
        starts = np.array([p.t0_s for p in pieces])
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(pieces) - 1)
        d = np.empty_like(t)
        v = np.zeros_like(t)
        acc = np.zeros_like(t)
        for i, p in enumerate(pieces):
            sel = idx == i
            if not np.any(sel):
                continue
            tau = np.clip(t[sel] - p.t0_s, 0.0, p.duration_s)
            if p.sign == 0.0:
                d[sel] = p.d0_m
                continue
            V, Ta, Tc = p.cruise_mps, p.ramp_s, p.cruise_s
            up = tau < Ta
            down = tau >= Ta + Tc
            cr = ~up & ~down
            pos = np.empty_like(tau)
            vel = np.empty_like(tau)
            ac = np.zeros_like(tau)
            w = math.pi / Ta
            # ramp up: s = V/2 (tau - sin(w tau)/w), v = V (1 - cos(w tau)) / 2
            tu = tau[up]
            pos[up] = 0.5 * V * (tu - np.sin(w * tu) / w)
            vel[up] = 0.5 * V * (1.0 - np.cos(w * tu))
            ac[up] = 0.5 * V * w * np.sin(w * tu)
            # cruise: s = V Ta / 2 + V (tau - Ta)
            pos[cr] = 0.5 * V * Ta + V * (tau[cr] - Ta)
            vel[cr] = V
            # ramp down: s = V Ta/2 + V Tc + V/2 (u + sin(w u)/w), v = V (1 + cos(w u)) / 2
            u = tau[down] - Ta - Tc
            pos[down] = 0.5 * V * Ta + V * Tc + 0.5 * V * (u + np.sin(w * u) / w)
            vel[down] = 0.5 * V * (1.0 + np.cos(w * u))
            ac[down] = -0.5 * V * w * np.sin(w * u)
            d[sel] = p.d0_m + p.sign * pos
            v[sel] = p.sign * vel
            acc[sel] = p.sign * ac
        return d, v, acc

    def distance_m(self, t_s: np.ndarray) -> np.ndarray:
        """True target distance d(t) along +x from the radar origin plane, metres."""
        return self._evaluate(t_s)[0]

    def velocity_mps(self, t_s: np.ndarray) -> np.ndarray:
        """dd/dt, m/s (positive: target receding)."""
        return self._evaluate(t_s)[1]

    def acceleration_mps2(self, t_s: np.ndarray) -> np.ndarray:
        """d^2d/dt^2, m/s^2."""
        return self._evaluate(t_s)[2]


def fine_motion(
    center_m: float,
    duration_s: float,
    *,
    seed: int = 8,
    min_step_m: float = 0.01,
    max_step_m: float = 0.20,
    max_offset_m: float = 0.12,
    accel_mps2: float = 1.0,
) -> Trajectory:
    """Irregular back-and-forth steps of 1-20 cm around ``center_m`` (paper: fine-motion trial).

    Steps alternate in direction most of the time, with sizes ~ U(min_step, max_step), speeds
    ~ U(0.05, 0.35) m/s and pauses ~ U(0, 1.2) s, kept within ``center +- max_offset``. The moves
    are drawn once from ``np.random.default_rng(seed)``: a fixed, noise-independent path.
    """
    rng = np.random.default_rng(seed)
    segments: list[Hold | Move] = [Hold(1.5)]
    d = center_m
    direction = 1.0
    t = 1.5
    while t < duration_s - 1.0:
        step = rng.uniform(min_step_m, max_step_m)
        if rng.uniform() < 0.75:
            direction = -direction
        target = d + direction * step
        if abs(target - center_m) > max_offset_m:
            direction = -direction
            target = d + direction * step
            target = float(np.clip(target, center_m - max_offset_m, center_m + max_offset_m))
        speed = rng.uniform(0.05, 0.35)
        pause = rng.uniform(0.0, 1.2)
        segments += [Move(float(target), float(speed)), Hold(float(pause))]
        trial = Trajectory(center_m, tuple(segments), accel_mps2)
        t = trial.duration_s
        d = float(target)
    tail = max(duration_s - Trajectory(center_m, tuple(segments), accel_mps2).duration_s, 0.0)
    return Trajectory(center_m, tuple(segments), accel_mps2, tail_s=tail)
