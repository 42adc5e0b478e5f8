"""Bistatic geometry of a flat target (numpy; the equations of rust/geometry.rs).

The target surface is the plane ``n . p = d`` with unit normal ``n`` in the radar frame (default
``+x``: the plane ``x = d``) at distance ``d`` along the normal from the radar origin. By the
mirror-image method the reflected ray Tx -> plane -> Rx is as long as the straight line from the
transmitter's image ``tx' = tx - 2 (n . tx - d) n`` to the receiver. With ``a = tx - rx`` and
``b^2 = |a - (n . a) n|^2`` (the baseline across the normal)::

    L(d) = sqrt((2d - n . (tx + rx))^2 + b^2)

which for ``n = +x`` is ``sqrt((2d - tx_x - rx_x)^2 + (tx_y - rx_y)^2 + (tx_z - rx_z)^2)``.
Every function takes an optional ``target_normal`` (any length, normalised; None: +x).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .arguments import as_float_array
from .constants import SPEED_OF_LIGHT_AIR_MPS
from .errors import InputError

#: The default target normal: the plane perpendicular to the radar's x axis.
DEFAULT_TARGET_NORMAL = (1.0, 0.0, 0.0)


def _positions(tx_position_m, rx_position_m) -> tuple[np.ndarray, np.ndarray]:
    tx = as_float_array("tx_position_m", tx_position_m)
    rx = as_float_array("rx_position_m", rx_position_m)
    if tx.shape != (3,) or rx.shape != (3,):
        raise InputError(f"tx/rx positions: expected shape (3,), got {tx.shape} and {rx.shape}")
    return tx, rx


def _dot(p: np.ndarray, q: np.ndarray) -> float:
    """``p . q`` summed left to right, as nalgebra does for 3-vectors (not BLAS's order)."""
    return float(p[0] * q[0] + p[1] * q[1] + p[2] * q[2])


def unit_normal(target_normal=None) -> np.ndarray:
    """``n / |n|`` of a finite non-zero 3-vector (None: +x); ValueError otherwise.

    Scaled by its largest component first (tiny normals do not underflow; multiples of +x stay
    exactly +x), as the core does.
    """
    if target_normal is None:
        return np.array(DEFAULT_TARGET_NORMAL)
    n = np.asarray(target_normal, dtype=np.float64)
    if n.shape != (3,) or not np.all(np.isfinite(n)):
        raise InputError(
            f"target_normal: expected 3 finite numbers, got {np.asarray(target_normal).tolist()!r}"
        )
    scale = np.max(np.abs(n))
    if scale == 0.0:
        raise InputError("target_normal: expected a non-zero vector, got [0, 0, 0]")
    n = n / scale
    return n / np.sqrt(_dot(n, n))


class PlaneGeometry(NamedTuple):
    """The constants of ``L(d)`` for one antenna pair and plane normal."""

    normal: np.ndarray  # unit normal n
    sum_n_m: float  # n . (tx + rx)
    b2_m2: float  # |a - (n . a) n|^2, a = tx - rx
    nearest_plane_m: float  # max(n . tx, n . rx): nearer planes have an antenna beyond them


def plane_geometry(tx_position_m, rx_position_m, target_normal=None) -> PlaneGeometry:
    """Precompute the constants of ``L(d)`` (the same arithmetic as ``Geometry::with_normal``)."""
    tx, rx = _positions(tx_position_m, rx_position_m)
    n = unit_normal(target_normal)
    a = tx - rx
    # a_perp = a - (n . a) n: exact for n = +x, where |a|^2 - (n . a)^2 would round
    a_perp = a - n * _dot(n, a)
    return PlaneGeometry(n, _dot(n, tx + rx), _dot(a_perp, a_perp), max(_dot(n, tx), _dot(n, rx)))


def check_planes(distance_m, plane: PlaneGeometry) -> np.ndarray:
    """``distance_m`` as float64, after checking that every finite plane has both antennas on
    the radar side (``d >= max(n . tx, n . rx)``; NaN passes as "no plane")."""
    d = as_float_array("distance_m", distance_m)
    bad = np.isinf(d) | (d < plane.nearest_plane_m)
    if np.any(bad):
        raise InputError(
            f"distance_m: expected finite plane distances >= {plane.nearest_plane_m!r} m "
            f"(both antennas on the radar side of the plane), got {d[bad].flat[0]!r}"
        )
    return d


def path_of_plane_m(distance_m, plane: PlaneGeometry) -> np.ndarray:
    """``L(d) = sqrt((2d - n . (tx + rx))^2 + b^2)`` from precomputed constants, unchecked (the
    particle filter's twin evaluates it for every particle)."""
    return np.sqrt(
        (2.0 * np.asarray(distance_m, dtype=np.float64) - plane.sum_n_m) ** 2 + plane.b2_m2
    )


def bistatic_path_m(distance_m, tx_position_m, rx_position_m, target_normal=None) -> np.ndarray:
    """``L(d) = |tx' - rx| = sqrt((2d - n . (tx + rx))^2 + b^2)``; every finite ``d`` must put
    the plane beyond both antennas (InputError otherwise)."""
    plane = plane_geometry(tx_position_m, rx_position_m, target_normal)
    return path_of_plane_m(check_planes(distance_m, plane), plane)


def distance_from_path_m(path_m, tx_position_m, rx_position_m, target_normal=None) -> np.ndarray:
    """``d(L) = (n . (tx + rx) + sqrt(max(L^2 - b^2, 0))) / 2``, the exact inverse of ``L(d)``.

    With ``u = n . tx - d`` the image condition ``|a - 2u n|^2 = L^2`` is the quadratic
    ``4u^2 - 4 (n . a) u + |a|^2 - L^2 = 0``; of its two roots this is the plane beyond both
    antennas (the other, ``(n . (tx + rx) - sqrt(L^2 - b^2)) / 2``, has them behind it). For
    ``n = +x`` it is the paper's ``d_obj = (dx + dz / tan(alpha)) / 2`` with
    ``sin(alpha) = dz / L``.
    """
    plane = plane_geometry(tx_position_m, rx_position_m, target_normal)
    path = as_float_array("path_m", path_m)
    return 0.5 * (plane.sum_n_m + np.sqrt(np.maximum(path**2 - plane.b2_m2, 0.0)))


def image_of_tx_m(distance_m, tx_position_m, target_normal=None) -> np.ndarray:
    """The transmitter's mirror image ``tx' = tx - 2 (n . tx - d) n`` for each distance
    (shape ``distance_m.shape + (3,)``)."""
    tx = np.asarray(tx_position_m, dtype=np.float64)
    n = unit_normal(target_normal)
    u = _dot(n, tx) - np.asarray(distance_m, dtype=np.float64)
    return tx - 2.0 * u[..., None] * n


def path_from_excess_delay_m(excess_delay_s, tx_position_m, rx_position_m) -> np.ndarray:
    """L = |tx - rx| + c (tau_peak - tau_LOS): the LOS peak is the timing reference."""
    tx, rx = _positions(tx_position_m, rx_position_m)
    return float(np.linalg.norm(tx - rx)) + SPEED_OF_LIGHT_AIR_MPS * np.asarray(
        excess_delay_s, dtype=np.float64
    )


def path_slope(distance_m, tx_position_m, rx_position_m, target_normal=None) -> np.ndarray:
    """dL/dd = 2 (2d - n . (tx + rx)) / L(d) = 2 cos(beta): about 2, the bistatic factor.

    ``beta`` is the angle between the image ray ``tx' - rx = (2d - n . (tx + rx)) n + a_perp``
    and the normal: moving the plane by ``dd`` moves the image by ``2 dd n``. No ``cos(tilt)``
    factor: ``d`` is measured along the normal. The phase turns by
    ``-(4 pi / lambda) cos(beta) dd``.
    """
    plane = plane_geometry(tx_position_m, rx_position_m, target_normal)
    d = np.asarray(distance_m, dtype=np.float64)
    return 2.0 * (2.0 * d - plane.sum_n_m) / path_of_plane_m(d, plane)


__all__ = [
    "DEFAULT_TARGET_NORMAL",
    "PlaneGeometry",
    "bistatic_path_m",
    "check_planes",
    "distance_from_path_m",
    "image_of_tx_m",
    "path_from_excess_delay_m",
    "path_of_plane_m",
    "path_slope",
    "plane_geometry",
    "unit_normal",
]
