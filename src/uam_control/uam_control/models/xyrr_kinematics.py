"""Planar kinematics of the XYRR robot from its RobotSpec, vectorized (no rclpy)."""

from __future__ import annotations

import numpy as np

from uam_common.robot_spec import RobotSpec


def cp4(robot: RobotSpec, q: np.ndarray) -> np.ndarray:
    """CP4 = (x, y) + l3 e3 + k4 e4 (eq. 12), the flat outputs z.

    Parameters
    ----------
    robot : RobotSpec
        An XYRR robot (joint order x, y, q3, q4; q4 relative to link 3).
    q : ndarray, shape (k, 4)

    Returns
    -------
    ndarray, shape (k, 2)
        m.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    l3 = robot.link_length[2]
    k4 = robot.centre_of_percussion(3)
    th3 = q[:, 2]
    th4 = q[:, 2] + q[:, 3]
    return np.stack([q[:, 0] + l3 * np.cos(th3) + k4 * np.cos(th4),
                     q[:, 1] + l3 * np.sin(th3) + k4 * np.sin(th4)], axis=1)
