"""Planar forward kinematics of any robot-file chain, vectorized over samples (no rclpy).

For figures and the analysis of recorded runs: the points where each body starts, where
the last one ends, and the centre of percussion of the last hinge body (the flat output
of the CP-hinged chains, Sect. VI-A). Conventions as in :mod:`uam_common.robot_spec`: a
slide moves along the x / y axis of the previous body's frame, a hinge angle is relative.
"""

from __future__ import annotations

import numpy as np

from uam_common.robot_spec import RobotSpec

__all__ = ["chain_frames", "chain_points", "last_centre_of_percussion"]


def chain_frames(robot: RobotSpec, q) -> tuple[np.ndarray, np.ndarray]:
    """Each body's origin and angle.

    Parameters
    ----------
    robot : RobotSpec
    q : array_like, shape (k, n) or (n,)
        Joint positions, m or rad, robot order.

    Returns
    -------
    origins : ndarray, shape (k, n, 2)
        Joint ``i``'s point on body ``i``, m.
    angles : ndarray, shape (k, n)
        Body ``i``'s angle from the world x axis, rad.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    k, n = q.shape
    origins = np.zeros((k, n, 2))
    angles = np.zeros((k, n))
    o = np.zeros((k, 2))
    phi = np.zeros(k)
    for i, kind in enumerate(robot.joint_types):
        if i > 0:
            o = o + robot.link_length[i - 1] * np.stack([np.cos(phi), np.sin(phi)], axis=1)
        if kind == "hinge":
            phi = phi + q[:, i]
        else:
            base = phi + (0.0 if kind == "slide_x" else 0.5 * np.pi)
            o = o + q[:, i:i + 1] * np.stack([np.cos(base), np.sin(base)], axis=1)
        origins[:, i] = o
        angles[:, i] = phi
    return origins, angles


def chain_points(robot: RobotSpec, q) -> np.ndarray:
    """The chain as a polyline: every hinge's point, then the end of the last body.

    The last body is drawn up to its centre of percussion when it is a hinge body (the
    point the DFL laws steer), else to its ``link_length``.

    Returns
    -------
    ndarray, shape (k, h + 1, 2)
        ``h`` the number of hinges (at least the base point), m.
    """
    origins, angles = chain_frames(robot, q)
    hinges = [i for i, kind in enumerate(robot.joint_types) if kind == "hinge"]
    first = hinges or [robot.n - 1]
    last = robot.n - 1
    reach = (robot.centre_of_percussion(last) if robot.joint_types[last] == "hinge"
             else robot.link_length[last])
    tip = origins[:, last] + reach * np.stack([np.cos(angles[:, last]),
                                                np.sin(angles[:, last])], axis=1)
    return np.concatenate([origins[:, first], tip[:, None, :]], axis=1)


def last_centre_of_percussion(robot: RobotSpec, q) -> np.ndarray:
    """CP of the last body (a hinge body), shape (k, 2), m: the flat output z."""
    if robot.joint_types[-1] != "hinge":
        raise ValueError(f"robot: the last joint of '{robot.name}' is not a hinge")
    return chain_points(robot, q)[:, -1]
