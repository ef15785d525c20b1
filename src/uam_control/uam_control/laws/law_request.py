"""What the controller is asked to run: a law, a goal, the passive and derated joints (no rclpy).

:class:`LawRequest` is the core's mirror of ``uam_msgs/msg/ControllerCommand``;
:func:`validate_request` checks one against a robot before anything changes, and
raises :class:`LawError` naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uam_control.analysis.structural_properties import quick_analysis

from uam_common.robot_spec import RobotSpec

LAWS = ("idle", "hold", "brake", "computed_torque", "iterative_steering", "elbow_steering",
        "dfl_tracking", "dfl_open_loop", "swingup")

#: Laws that need a goal position.
GOAL_LAWS = ("computed_torque", "iterative_steering", "elbow_steering", "dfl_tracking",
             "dfl_open_loop", "swingup")


class LawError(ValueError):
    """A request cannot be run; ``field`` names what is wrong."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field


@dataclass(frozen=True)
class LawRequest:
    """A law to run.

    Attributes
    ----------
    law : str
        One of :data:`LAWS`.
    goal : tuple of float
        Goal joint positions in robot order, m or rad (empty for laws without one).
    duration : float
        Motion time T of a planned rest-to-rest motion, s (DFL only).
    compensator_start, compensator_end : tuple of float
        DFL compensator end values (xi1, xi1', xi1'', xi1'''); empty: defaults.
    passive_joints : tuple of str
        Joints to treat as passive on top of the robot's own (failed actuators).
    sequence : int
        Identifier echoed in the controller status.
    plan_start : tuple of float
        Rest configuration a planned motion starts from, robot order (empty: the
        measured state), for off-trajectory starts.
    derated_joints : tuple of str
        Actuated joints whose actuator delivers only a fraction of what it is sent.
    delivered_fractions : tuple of float
        Per ``derated_joints``: delivered / commanded effort, in (0, 1]. The law plans
        within ``fraction * effort_limit``; the controller sends ``output / fraction``.
    """

    law: str
    goal: tuple = ()
    duration: float = 0.0
    compensator_start: tuple = ()
    compensator_end: tuple = ()
    passive_joints: tuple = ()
    sequence: int = 0
    plan_start: tuple = ()
    derated_joints: tuple = ()
    delivered_fractions: tuple = ()
    extras: dict = field(default_factory=dict, compare=False)


def goal_in_robot_order(robot: RobotSpec, names, positions) -> tuple:
    """Reorder ``positions`` given for ``names`` (empty: robot order) to robot order.

    Raises
    ------
    LawError
        Naming ``joint_names`` (unknown, duplicate, missing joint) or ``positions``
        (wrong length, not finite).
    """
    names = list(names)
    positions = [float(p) for p in positions]
    if not names:
        if len(positions) != robot.n:
            raise LawError("positions", f"expected {robot.n} values (joints "
                                        f"{list(robot.joint_names)}), got {len(positions)}")
        ordered = positions
    else:
        if len(names) != len(positions):
            raise LawError("positions", f"expected one value per joint name ({len(names)}), "
                                        f"got {len(positions)}")
        if len(set(names)) != len(names):
            raise LawError("joint_names", f"duplicate joint names in {names}")
        for k, name in enumerate(names):
            if name not in robot.joint_names:
                raise LawError(f"joint_names[{k}]", f"unknown joint '{name}'; known: "
                                                    f"{list(robot.joint_names)}")
        missing = [n for n in robot.joint_names if n not in names]
        if missing:
            raise LawError("joint_names", f"a goal must give every joint; missing {missing}")
        ordered = [positions[names.index(n)] for n in robot.joint_names]
    for i, value in enumerate(ordered):
        if not math.isfinite(value):
            raise LawError("positions", f"joint '{robot.joint_names[i]}': must be finite, "
                                        f"got {value}")
    return tuple(ordered)


def effective_robot(robot: RobotSpec, passive_joints, derated_joints=(),
                    delivered_fractions=()) -> RobotSpec:
    """The robot as the controller must treat it: its own passive joints plus the
    requested ones, and the derated joints' limits scaled by their fractions.

    Raises
    ------
    LawError
        Naming ``passive_joints[k]``, ``derated_joints[k]`` (unknown, repeated, passive)
        or ``delivered_fractions[k]`` (a count that differs, not in (0, 1]).
    """
    for k, name in enumerate(passive_joints):
        if name not in robot.joint_names:
            raise LawError(f"passive_joints[{k}]", f"unknown joint '{name}'")
    effective = robot.with_passive(passive_joints) if passive_joints else robot
    if len(delivered_fractions) != len(derated_joints):
        raise LawError("delivered_fractions", f"expected one per derated joint "
                                              f"({len(derated_joints)}), got "
                                              f"{len(delivered_fractions)}")
    if not derated_joints:
        return effective
    limits = effective.effort_limit.copy()
    for k, (name, fraction) in enumerate(zip(derated_joints, delivered_fractions)):
        if name not in robot.joint_names:
            raise LawError(f"derated_joints[{k}]", f"unknown joint '{name}'; known: "
                                                   f"{list(robot.joint_names)}")
        if name in derated_joints[:k]:
            raise LawError(f"derated_joints[{k}]", f"joint '{name}' is given twice")
        i = robot.index(name)
        if not effective.actuated[i]:
            raise LawError(f"derated_joints[{k}]", f"joint '{name}' is passive: only an "
                                                   f"actuated joint can be derated")
        fraction = float(fraction)
        if not (math.isfinite(fraction) and 0.0 < fraction <= 1.0):
            raise LawError(f"delivered_fractions[{k}]", f"joint '{name}': must be in (0, 1], "
                                                        f"got {fraction}")
        limits[i] *= fraction
    return effective.with_changes(effort_limit=limits)


def delivered_gain(robot: RobotSpec, request: LawRequest) -> np.ndarray:
    """Delivered / commanded effort per joint, robot order, shape (n,): the request's
    fractions on its derated joints, 1 elsewhere (the request already validated)."""
    gain = np.ones(robot.n)
    for name, fraction in zip(request.derated_joints, request.delivered_fractions):
        gain[robot.index(name)] = float(fraction)
    return gain


def validate_request(robot: RobotSpec, request: LawRequest) -> RobotSpec:
    """Check a request against the robot; returns the effective robot.

    Raises
    ------
    LawError
        Naming the field: unknown law, a goal of the wrong length or outside the
        joint range, a duration <= 0, a law that does not fit the robot's actuation,
        a derated joint that is unknown or passive, a fraction outside (0, 1].
    """
    if request.law not in LAWS:
        raise LawError("law", f"unknown law '{request.law}'; known: {list(LAWS)}")
    effective = effective_robot(robot, request.passive_joints, request.derated_joints,
                                request.delivered_fractions)
    if request.law in GOAL_LAWS:
        if len(request.goal) != robot.n:
            raise LawError("goal_position", f"expected {robot.n} values (joints "
                                            f"{list(robot.joint_names)}), got {len(request.goal)}")
        goal = np.asarray(request.goal, dtype=float)
        if not np.all(np.isfinite(goal)):
            raise LawError("goal_position", f"must be finite, got {list(request.goal)}")
        for i, name in enumerate(robot.joint_names):
            lo, hi = robot.position_min[i], robot.position_max[i]
            if not lo <= goal[i] <= hi:
                raise LawError("goal_position", f"joint '{name}' goal {goal[i]} is outside its "
                                                f"range [{lo}, {hi}]: unreachable")
    passive = set(np.asarray(effective.joint_names)[~effective.actuated])
    structure = effective.structure
    if request.law == "computed_torque" and passive:
        raise LawError("law", f"computed_torque needs every joint actuated; passive: "
                              f"{sorted(passive)}")
    if request.law == "iterative_steering" and not (
            structure == "pr" and list(effective.actuated) == [True, False]):
        raise LawError("law", "iterative_steering is designed for the P_a R_u robot "
                              "(prism actuated, revolute joint passive)")
    if request.law == "elbow_steering" and not (
            structure == "rr" and list(effective.actuated) == [True, False]
            and not np.any(effective.gravity)):
        raise LawError("law", "elbow_steering is designed for the horizontal R_a R_u arm "
                              "(shoulder actuated, elbow passive, no gravity)")
    if request.law in ("dfl_tracking", "dfl_open_loop"):
        paper = structure == "xyrr" and list(effective.actuated) == [True, True, False, False]
        if not (paper or quick_analysis(effective).designed_laws.get("track")
                == "dfl_tracking"):
            raise LawError("law", f"{request.law} is designed for the (XY)_a (nR)_u chains "
                                  "hinged at the centres of percussion (x, y actuated, the "
                                  "hinges passive), n = 1..3")
        if not (math.isfinite(request.duration) and request.duration > 0.0):
            raise LawError("duration", f"must be > 0 s, got {request.duration}")
        if len(request.plan_start) not in (0, robot.n) or \
                not all(math.isfinite(v) for v in request.plan_start):
            raise LawError("plan_start", f"expected 0 or {robot.n} finite values, got "
                                         f"{list(request.plan_start)}")
        for label, values in (("compensator_start", request.compensator_start),
                              ("compensator_end", request.compensator_end)):
            if len(values) not in (0, 4):
                raise LawError(label, f"expected 0 or 4 values (xi1, xi1', xi1'', xi1'''), "
                                      f"got {len(values)}")
            if not all(math.isfinite(v) for v in values):
                raise LawError(label, f"must be finite, got {list(values)}")
    return effective
