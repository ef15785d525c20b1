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
R_a R_u, R_u R_a (rr,  swingup (****)          refused
under gravity)
a designed pattern     its law, the spare      the same
plus working spares    actuators idled (***)
a stuck joint whose    refused (no rest        refused
effort nothing         configuration)
balances
anything else          hold (no law designed)  hold
=====================  ======================  ====================

(*) along a rest-to-rest quintic in joint space of the requested duration; a
derated actuator counts as actuated (the law sees its reduced limit).
(**) a planned rest-to-rest motion of ``regulate_duration`` seconds.
(***) e.g. ``xyrr_full`` without q3 (P_a P_a R_u R_a): ``dfl_tracking`` with q4
treated as passive and commanded 0. An idled joint must be free: a stuck actuator
delivers its effort whatever it is sent, so it is never idled into a pattern.
(****) Pendubot, Acrobot: swing-up, LQR catch and balance, to the upright ``(pi, 0)``
(mod 2 pi) only, the goal the law is designed for; other equilibria are refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from uam_common.robot_spec import RobotSpec
from uam_control.supervisor.actuator_health import rest_balances

__all__ = ["LawChoice", "choose_law", "describe", "unbalanced_stuck"]

#: Underactuated robots a law is designed for: structure -> [(actuated, {goal kind: law})].
DESIGNED = {
    "pr": [((True, False), {"regulate": "iterative_steering"})],
    "xyrr": [((True, True, False, False), {"regulate": "dfl_tracking",
                                           "track": "dfl_tracking"})],
    # Pendubot (R_a R_u) and Acrobot (R_u R_a) under gravity: to the upright only
    "rr": [((True, False), {"regulate": "swingup"}), ((False, True), {"regulate": "swingup"})],
}


@dataclass(frozen=True)
class LawChoice:
    """The law for a goal, or why there is none.

    Attributes
    ----------
    law : str or None
        None: no controller is designed for the goal on that robot.
    idled : tuple of str
        Joints with a working actuator the law treats as passive (commanded 0).
    reason : str
        Why there is no law, or which joints are idled and why ("" otherwise).
    """

    law: str | None
    idled: tuple = ()
    reason: str = ""


def choose_law(goal_kind: str, effective: RobotSpec,
               stuck: Mapping[str, float] | None = None) -> LawChoice:
    """The law for ``goal_kind`` ("regulate" or "track") on ``effective``.

    Parameters
    ----------
    effective : RobotSpec
        The robot as it remains (failed and stuck actuators passive).
    stuck : mapping of str to float, optional
        Stuck joints (passive in ``effective``) -> the constant effort they deliver, N
        or N m.
    """
    why = unbalanced_stuck(effective, stuck)
    if why:
        return LawChoice(None, reason=why)
    working = np.asarray(effective.actuated, dtype=bool)
    if working.all():
        return LawChoice("computed_torque")
    no_law = LawChoice(None, reason=f"no {goal_kind} controller is designed for the "
                                    f"{describe(effective)} robot")
    for pattern, laws in DESIGNED.get(effective.structure, ()):
        pattern = np.array(pattern, dtype=bool)
        if np.any(pattern & ~working):
            continue   # the pattern needs an actuator that does not work
        law = laws.get(goal_kind)
        if law is None:
            continue
        idled = tuple(np.asarray(effective.joint_names)[working & ~pattern].tolist())
        if not idled:
            return LawChoice(law)
        works = "its actuator works" if len(idled) == 1 else "their actuators work"
        return LawChoice(law, idled, f"{', '.join(idled)} idled: {works} but no law is "
                                     f"designed for {describe(effective)}")
    return no_law


def unbalanced_stuck(effective: RobotSpec, stuck: Mapping[str, float] | None) -> str:
    """Why no rest configuration exists (a stuck joint whose effort nothing balances at
    rest, named with its effort), or "" when every stuck effort is balanced."""
    for name, effort in (stuck or {}).items():
        if not rest_balances(effective, name, effort):
            unit = "N m" if effective.joint_types[effective.index(name)] == "hinge" else "N"
            return (f"the actuator of {name} is stuck at {effort:+.3g} {unit}: nothing "
                    f"balances a constant effort on an unactuated joint of this robot (no "
                    f"gravity), so no rest configuration exists")
    return ""


def describe(effective: RobotSpec) -> str:
    """A human name of the robot that remains, e.g. ``P_a R_u``."""
    parts = []
    for kind, act in zip(effective.joint_types, effective.actuated):
        letter = {"slide_x": "P", "slide_y": "P", "hinge": "R"}[kind]
        parts.append(f"{letter}_{'a' if act else 'u'}")
    return " ".join(parts)
