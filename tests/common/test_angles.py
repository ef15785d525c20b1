"""Angle wrapping lands in (-pi, pi] and joint errors go the short way round on hinges only."""

import math

import numpy as np
import pytest

from uam_common.angles import joint_error, wrap_angle, wrap_angles


@pytest.mark.parametrize("x,expected", [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi),
                                        (3 * math.pi, math.pi), (2 * math.pi + 0.1, 0.1),
                                        (-0.1, -0.1), (-2 * math.pi - 0.1, -0.1)])
def test_wrap_angle_maps_onto_the_half_open_interval(x, expected):
    assert wrap_angle(x) == pytest.approx(expected, abs=1e-12)


def test_array_and_scalar_wrapping_agree():
    x = np.linspace(-20.0, 20.0, 2001)
    np.testing.assert_allclose(wrap_angles(x), [wrap_angle(v) for v in x], atol=1e-12)
    assert np.all(np.cos(wrap_angles(x) - x) > 1 - 1e-9)


def test_joint_error_wraps_hinges_and_leaves_slides_alone():
    error = joint_error([3.0, 3.0], [-3.0, -3.0], ("slide_x", "hinge"))
    assert error[0] == pytest.approx(6.0)
    assert error[1] == pytest.approx(6.0 - 2 * math.pi)
