"""XYRR link points: link 3 from (x, y) to CP3 (length l3), link 4 from CP3 to CP4 (k4)."""

from __future__ import annotations

import numpy as np

from uam_common.robot_spec import load_robot
from uam_control.models.xyrr_kinematics import cp4, link_points

ROBOT = load_robot("xyrr")


def test_link_points_lie_on_the_links():
    rng = np.random.default_rng(0)
    q = rng.uniform(-3.0, 3.0, (50, 4))
    base, cp3, z = link_points(ROBOT, q)
    l3, k4 = ROBOT.link_length[2], ROBOT.centre_of_percussion(3)
    np.testing.assert_array_equal(base, q[:, :2])
    np.testing.assert_allclose(cp3 - base, l3 * np.stack([np.cos(q[:, 2]), np.sin(q[:, 2])], 1),
                               atol=1e-12)
    th4 = q[:, 2] + q[:, 3]            # q4 is relative to link 3
    np.testing.assert_allclose(z - cp3, k4 * np.stack([np.cos(th4), np.sin(th4)], 1), atol=1e-12)
    np.testing.assert_array_equal(cp4(ROBOT, q), z)


def test_one_configuration_gives_one_row():
    base, cp3, z = link_points(ROBOT, np.zeros(4))
    assert base.shape == cp3.shape == z.shape == (1, 2)
    np.testing.assert_allclose(z[0], [ROBOT.link_length[2] + ROBOT.centre_of_percussion(3), 0.0])
