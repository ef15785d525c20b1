"""Planar kinematics of the XYRR robot from its RobotSpec, vectorized (no rclpy)."""

from __future__ import annotations

import numpy as np

from uam_common.robot_spec import RobotSpec


def link_points(robot: RobotSpec, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The base of link 3, CP3 and CP4 of the XYRR robot.

    Link 3 ends at CP3 = (x, y) + l3 e3, the joint of link 4 (l3 = k3); link 4 is taken up
    to its centre of percussion CP4 = CP3 + k4 e4 (the paper's footnote 4).

    Parameters
    ----------
    robot : RobotSpec
        An XYRR robot (joint order x, y, q3, q4; q4 relative to link 3).
    q : ndarray, shape (k, 4) or (4,)

    Returns
    -------
    base, cp3, cp4 : ndarray, each shape (k, 2)
        m.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    l3 = robot.link_length[2]
    k4 = robot.centre_of_percussion(3)
    th3 = q[:, 2]
    th4 = q[:, 2] + q[:, 3]
    base = q[:, :2]
    cp3 = base + l3 * np.stack([np.cos(th3), np.sin(th3)], axis=1)
    return base, cp3, cp3 + k4 * np.stack([np.cos(th4), np.sin(th4)], axis=1)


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
    return link_points(robot, q)[2]
