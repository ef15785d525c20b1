"""Which law fits a goal on a robot with a given set of working actuators (no rclpy).

This is the paper's conclusion made into a rule: a fully actuated robot runs computed
torque; when actuators fail, the robot that remains is analyzed as Table I does
(:func:`uam_control.analysis.structural_properties.analyze`: integrability of the passive
joints' constraint, gravity, a CP-hinged chain with a known flat output) and gets the law
designed for it (:data:`uam_control.analysis.designed_laws.LAW_RULES`):

=========================================  ======================  ====================
robot (as it remains)                      /regulate               /track
=========================================  ======================  ====================
all joints actuated                        computed_torque         computed_torque (*)
P_a R_u, horizontal (pr)                   iterative_steering      refused
R_a R_u, horizontal (rr_horizontal)        elbow_steering          refused
(XY)_a (nR)_u CP-hinged, n = 1..3, with    dfl_tracking (**)       dfl_tracking
or without gravity (xyr, xyrr, xyrrr, ...)
R_a R_u, R_u R_a under gravity along +x    swingup (****)          refused
integrable constraint (R_u R_a, P_u R_a,   refused (the robot      refused
R_u P_a, horizontal)                       stays on a submanifold)
a designed robot plus working spares       its law, the spare      the same
                                           actuators idled (***)
a stuck joint whose effort nothing         refused (no rest        refused
balances                                   configuration)
anything else                              hold, with the reason   hold
=========================================  ======================  ====================

(*) along a rest-to-rest quintic in joint space of the requested duration; a
derated actuator counts as actuated (the law sees its reduced limit).
(**) a planned rest-to-rest motion of ``regulate_duration`` seconds.
(***) e.g. ``xyrr_full`` without q3 (P_a P_a R_u R_a): ``dfl_tracking`` with q4
treated as passive and commanded 0. The working actuators are tried as a whole, then
every subset by decreasing size (joint order breaks ties): the first for which a law
is designed wins. An idled joint must be free: a stuck actuator delivers its effort
whatever it is sent, so it is never idled into a pattern.
(****) Pendubot, Acrobot: swing-up, LQR catch and balance, to the upright ``(pi, 0)``
(mod 2 pi) only, the goal the law is designed for; other equilibria are refused.

A law the registry does not know (:data:`uam_control.laws.law_request.LAWS`) is never
chosen: the rule table may name laws ahead of their implementation.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from uam_common.robot_spec import RobotSpec
from uam_control.analysis.structural_properties import quick_analysis
from uam_control.laws.law_request import LAWS
from uam_control.supervisor.actuator_health import rest_balances

__all__ = ["LawChoice", "choose_law", "designed_for", "actuation_patterns", "warm_up",
           "describe", "unbalanced_stuck"]

def designed_for(spec: RobotSpec) -> tuple[dict, str]:
    """Goal kind -> law designed for ``spec`` as it is and implemented, and why there is
    none (the analysis is cached: this runs in the supervisor's loop)."""
    props = quick_analysis(spec)
    laws = {kind: law for kind, law in props.designed_laws.items() if law in LAWS}
    missing = sorted(set(props.designed_laws.values()) - set(laws.values()))
    return laws, props.reason or (f"{', '.join(missing)} is not implemented" if missing
                                  else "")


def warm_up(robot: RobotSpec) -> int:
    """Analyze every actuation ``choose_law`` can try on ``robot`` (each subset of its
    actuators), so that the choice after a fault reads a cache instead of taking up to
    ~0.3 s in the supervisor's loop; returns the number analyzed."""
    patterns = list(actuation_patterns(np.asarray(robot.actuated, dtype=bool)))
    for pattern in patterns:
        designed_for(robot.with_changes(actuated=pattern))
    return len(patterns)


def actuation_patterns(working: np.ndarray):
    """The working actuators as a whole, then every non-empty subset, by decreasing size."""
    indices = np.flatnonzero(working)
    for size in range(len(indices), 0, -1):
        for subset in itertools.combinations(indices, size):
            pattern = np.zeros(len(working), dtype=bool)
            pattern[list(subset)] = True
            yield pattern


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
    why_not = ""
    for pattern in actuation_patterns(working):
        laws, reason = designed_for(effective.with_changes(actuated=pattern))
        if pattern.sum() == working.sum() and not why_not:
            why_not = reason
        law = laws.get(goal_kind)
        if law is None:
            continue
        idled = tuple(np.asarray(effective.joint_names)[working & ~pattern].tolist())
        if not idled:
            return LawChoice(law)
        works = "its actuator works" if len(idled) == 1 else "their actuators work"
        return LawChoice(law, idled, f"{', '.join(idled)} idled: {works} but no law is "
                                     f"designed for {describe(effective)}")
    return LawChoice(None, reason=f"no {goal_kind} controller is designed for the "
                                  f"{describe(effective)} robot" +
                                  (f": {why_not}" if why_not else ""))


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
