"""Bistatic geometry of a flat target normal to x (numpy; the equations of rust/geometry.rs).

The target surface is the plane x = d. By the mirror-image method the reflected ray
Tx -> plane -> Rx is as long as the straight line from the transmitter's image
tx' = (2d - tx_x, tx_y, tx_z) to the receiver.
"""

from __future__ import annotations

import numpy as np

from .arguments import as_float_array
from .constants import SPEED_OF_LIGHT_AIR_MPS
from .errors import InputError


def _positions(tx_position_m, rx_position_m) -> tuple[np.ndarray, np.ndarray]:
    tx = as_float_array("tx_position_m", tx_position_m)
    rx = as_float_array("rx_position_m", rx_position_m)
    if tx.shape != (3,) or rx.shape != (3,):
        raise InputError(f"tx/rx positions: expected shape (3,), got {tx.shape} and {rx.shape}")
    return tx, rx


def bistatic_path_m(distance_m, tx_position_m, rx_position_m) -> np.ndarray:
    """L(d) = sqrt((2d - tx_x - rx_x)^2 + (tx_y - rx_y)^2 + (tx_z - rx_z)^2)."""
    tx, rx = _positions(tx_position_m, rx_position_m)
    b2 = (tx[1] - rx[1]) ** 2 + (tx[2] - rx[2]) ** 2
    return np.sqrt((2.0 * as_float_array("distance_m", distance_m) - tx[0] - rx[0]) ** 2 + b2)


def distance_from_path_m(path_m, tx_position_m, rx_position_m) -> np.ndarray:
    """d(L) = (tx_x + rx_x + sqrt(max(L^2 - b^2, 0))) / 2, the exact inverse of L(d).

    This is the paper's d_obj = (dx + dz / tan(alpha)) / 2 with sin(alpha) = dz / L, written
    for general positions (b^2 = (tx_y - rx_y)^2 + (tx_z - rx_z)^2).
    """
    tx, rx = _positions(tx_position_m, rx_position_m)
    b2 = (tx[1] - rx[1]) ** 2 + (tx[2] - rx[2]) ** 2
    path = as_float_array("path_m", path_m)
    return 0.5 * (tx[0] + rx[0] + np.sqrt(np.maximum(path**2 - b2, 0.0)))


def path_from_excess_delay_m(excess_delay_s, tx_position_m, rx_position_m) -> np.ndarray:
    """L = |tx - rx| + c (tau_peak - tau_LOS): the LOS peak is the timing reference."""
    tx, rx = _positions(tx_position_m, rx_position_m)
    return float(np.linalg.norm(tx - rx)) + SPEED_OF_LIGHT_AIR_MPS * np.asarray(
        excess_delay_s, dtype=np.float64
    )


def path_slope(distance_m, tx_position_m, rx_position_m) -> np.ndarray:
    """dL/dd = 2 (2d - tx_x - rx_x) / L(d): about 2, the bistatic factor."""
    tx, rx = _positions(tx_position_m, rx_position_m)
    d = np.asarray(distance_m, dtype=np.float64)
    return 2.0 * (2.0 * d - tx[0] - rx[0]) / bistatic_path_m(d, tx, rx)


__all__ = ["bistatic_path_m", "distance_from_path_m", "path_from_excess_delay_m", "path_slope"]
