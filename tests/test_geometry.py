"""Physics of the bistatic geometry: mirror image, its inverse, the factor of two."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from uwbphase._core import _testing
from uwbphase.constants import SPEED_OF_LIGHT_AIR_MPS, wavelength_m
from uwbphase.geometry import (
    bistatic_path_m,
    distance_from_path_m,
    path_from_excess_delay_m,
    path_slope,
)

ROVER_TX = np.array([0.186, 0.0, 0.181])
ROVER_RX = np.zeros(3)


def test_mirror_image_equals_explicit_reflection_point():
    # Tx -> point on the plane x = d -> Rx, with the specular point found by the image method
    d = 2.0
    image = np.array([2 * d - ROVER_TX[0], ROVER_TX[1], ROVER_TX[2]])
    t = (d - ROVER_RX[0]) / (image[0] - ROVER_RX[0])
    point = ROVER_RX + t * (image - ROVER_RX)
    assert point[0] == pytest.approx(d)
    explicit = np.linalg.norm(point - ROVER_TX) + np.linalg.norm(point - ROVER_RX)
    assert bistatic_path_m(d, ROVER_TX, ROVER_RX) == pytest.approx(explicit, rel=1e-12)


def test_paper_distance_formula():
    # d_obj = (dx + dz / tan(alpha)) / 2 with sin(alpha) = dz / L (paper, eq. distance_function)
    for path in (2.7, 5.0, 11.3):
        alpha = np.arcsin(0.181 / path)
        paper = (0.186 + 0.181 / np.tan(alpha)) / 2
        assert distance_from_path_m(path, ROVER_TX, ROVER_RX) == pytest.approx(paper, rel=1e-12)
        assert _testing.distance_from_path_m(np.array([path]), ROVER_TX, ROVER_RX)[
            0
        ] == pytest.approx(paper, rel=1e-12)


@given(st.floats(0.3, 30.0))
def test_round_trip(d):
    path = bistatic_path_m(d, ROVER_TX, ROVER_RX)
    assert distance_from_path_m(path, ROVER_TX, ROVER_RX) == pytest.approx(d, rel=1e-12)


@pytest.mark.parametrize("d", [1.29, 3.0, 5.65])
def test_bistatic_factor_is_about_two(d):
    slope = path_slope(d, ROVER_TX, ROVER_RX)
    assert 1.99 < slope <= 2.0
    h = 1e-6
    numeric = (
        bistatic_path_m(d + h, ROVER_TX, ROVER_RX) - bistatic_path_m(d - h, ROVER_TX, ROVER_RX)
    ) / (2 * h)
    assert slope == pytest.approx(numeric, rel=1e-6)


def test_quarter_wavelength_displacement_wraps_phase_by_pi():
    for fc in (6489.6e6, 7987.2e6):
        lam = wavelength_m(fc)
        d = 2.5
        dL = bistatic_path_m(d + lam / 4, ROVER_TX, ROVER_RX) - bistatic_path_m(
            d, ROVER_TX, ROVER_RX
        )
        # phase of a path: -2 pi L / lambda
        assert abs(-2 * np.pi * dL / lam) == pytest.approx(np.pi, rel=2e-3)


def test_wavelengths_and_sample_length():
    assert wavelength_m(6489.6e6) == pytest.approx(0.0462, abs=1e-4)
    assert wavelength_m(7987.2e6) == pytest.approx(0.0375, abs=1e-4)
    # one CIR sample of excess delay is about 30 cm of path
    assert path_from_excess_delay_m(1 / (2 * 499.2e6), ROVER_TX, ROVER_RX) - np.linalg.norm(
        ROVER_TX
    ) == pytest.approx(0.30, abs=0.001)
    assert SPEED_OF_LIGHT_AIR_MPS < 299_792_458.0
