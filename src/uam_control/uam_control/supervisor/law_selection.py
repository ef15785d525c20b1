"""Which law fits a goal on a robot with a given set of working actuators (no rclpy).

This is the paper's conclusion made into a table: a fully actuated robot runs
computed torque; when actuators fail, the robot that remains is one of the
paper's underactuated robots and gets the controller designed for it.

=====================  ======================  ====================
robot (as it remains)  /regulate               /track
=====================  ======================  ====================
all joints actuated    computed_torque         computed_torque (*)
P_a R_u (pr)           iterative_steering      refused
(XY)_a (RR)_u (xyrr)   dfl_tracking (**)       dfl_tracking
anything else          hold (no law designed)  hold
=====================  ======================  ====================

(*) along a rest-to-rest quintic in joint space of the requested duration.
(**) a planned rest-to-rest motion of ``regulate_duration`` seconds.
"""

from __future__ import annotations

from uam_common.robot_spec import RobotSpec


def law_for(goal_kind: str, effective: RobotSpec) -> str | None:
    """The law for ``goal_kind`` ("regulate" or "track") on ``effective``, or None.

    None means no controller is designed for that goal on that robot.
    """
    actuated = list(effective.actuated)
    if all(actuated):
        return "computed_torque"
    if effective.structure == "pr" and actuated == [True, False]:
        return "iterative_steering" if goal_kind == "regulate" else None
    if effective.structure == "xyrr" and actuated == [True, True, False, False]:
        return "dfl_tracking"
    return None


def describe(effective: RobotSpec) -> str:
    """A human name of the robot that remains, e.g. ``P_a R_u``."""
    parts = []
    for kind, act in zip(effective.joint_types, effective.actuated):
        letter = {"slide_x": "P", "slide_y": "P", "hinge": "R"}[kind]
        parts.append(f"{letter}_{'a' if act else 'u'}")
    return " ".join(parts)
