"""Build the control law a request asks for, with the controller's own model (no rclpy).

The controller never uses the simulator's internals: its models are the closed
forms of :mod:`uam_control.models` built from the robot file's numbers, scaled
by ``model.mass_scale`` / ``model.inertia_scale`` when a mismatch is studied.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

# Every law's module is imported here, when the controller starts: imported at the first
# request instead, iterative_steering alone took 140 ms, a stall long enough for the
# simulator's watchdog to brake while the supervisor judged the commands it never applied.
from uam_control.basic_laws import BrakeLaw, HoldLaw, IdleLaw
from uam_control.computed_torque import ComputedTorque
from uam_control.dfl.rest_to_rest_plan import PlanError
from uam_control.dfl.tracking_law import DFLTracking
from uam_control.iterative_steering import IterativeSteering
from uam_control.law_request import LawError, LawRequest
from uam_control.models.pr_model import PRModel
from uam_control.models.xyrr_model import XYRRModel
from uam_control.rest_to_rest_quintic import rest_to_rest_quintic
from uam_sim.robot_spec import RobotSpec


def model_robot(robot: RobotSpec, settings: Mapping[str, Any]) -> RobotSpec:
    """The robot as the controller believes it to be (masses and inertias scaled)."""
    mass_scale = settings.get("model.mass_scale", 1.0)
    inertia_scale = settings.get("model.inertia_scale", 1.0)
    if mass_scale == 1.0 and inertia_scale == 1.0:
        return robot
    return robot.with_changes(link_mass=robot.link_mass * mass_scale,
                              link_inertia=robot.link_inertia * inertia_scale)


def controller_model(robot: RobotSpec, settings: Mapping[str, Any]):
    """Closed-form model (inertia, bias) of the robot's structure, as the controller knows it."""
    believed = model_robot(robot, settings)
    if robot.structure == "pr":
        return PRModel.from_spec(believed)
    return XYRRModel.from_spec(believed)


def make_law(robot: RobotSpec, effective: RobotSpec, request: LawRequest, time: float,
             q: np.ndarray, qdot: np.ndarray, settings: Mapping[str, Any],
             control_period: float):
    """A ready-to-run law for ``request`` starting at ``time`` from state ``(q, qdot)``.

    Parameters
    ----------
    robot : RobotSpec
        The robot as built.
    effective : RobotSpec
        The robot as the law must treat it (failed actuators passive).
    request : LawRequest
        Already checked by :func:`uam_control.law_request.validate_request`.
    settings : mapping
        Validated controller parameters (gains by law).
    control_period : float
        s, the period of the law's evaluations.

    Raises
    ------
    LawError
        If the law cannot be built (e.g. a DFL plan that violates the regularity
        conditions); the message names the field.
    """
    law = request.law
    limit = effective.effort_limit
    if law == "idle":
        return IdleLaw(robot.n, effective.actuated)
    if law == "brake":
        return BrakeLaw(effective.actuated, settings["brake.damping"], limit)
    model = controller_model(robot, settings)
    if law == "hold":
        return HoldLaw(model, effective.actuated, np.array(q, dtype=float),
                       settings["hold.kp"], settings["hold.kd"], limit)
    goal = np.array(request.goal, dtype=float)
    if law == "computed_torque":
        angular = [kind == "hinge" for kind in robot.joint_types]
        reference = None
        if request.duration > 0.0:
            # A rest-to-rest motion of the requested duration instead of a step.
            unwrapped = np.array(goal)
            for i, is_hinge in enumerate(angular):
                if is_hinge:  # go the short way round
                    unwrapped[i] = q[i] + (goal[i] - q[i] + np.pi) % (2 * np.pi) - np.pi
            reference = rest_to_rest_quintic(q, unwrapped, request.duration, time)
        return ComputedTorque(model, goal, settings["computed_torque.kp"],
                              settings["computed_torque.kd"], limit, angular=angular,
                              tolerance=settings["computed_torque.tolerance"],
                              reference=reference)
    if law == "iterative_steering":
        try:
            return IterativeSteering(
                model, goal, kp=settings["steering.kp"], kd=settings["steering.kd"],
                eta1=settings["steering.eta1"], eta2=settings["steering.eta2"],
                tolerance=settings["steering.tolerance"],
                velocity_tolerance=settings["steering.velocity_tolerance"],
                effort_limit=float(limit[0]), control_period=control_period,
                q1_limits=(float(robot.position_min[0]), float(robot.position_max[0])),
                adapt_k2=settings.get("steering.adapt_k2", True))
        except ValueError as error:
            raise LawError("steering", str(error)) from error
    if law in ("dfl_tracking", "dfl_open_loop"):
        # From a moving state (a switch after a fault) the compensator end values are
        # searched: the defaults are tuned for the paper's rest-to-rest example.
        moving = not request.plan_start and bool(np.any(np.asarray(qdot, dtype=float) != 0.0))
        xi_start = request.compensator_start or (
            None if moving else tuple(settings["dfl.compensator_start"]))
        xi_end = request.compensator_end or (
            None if moving else tuple(settings["dfl.compensator_end"]))
        try:
            start = np.array(request.plan_start or q, dtype=float)
            return DFLTracking.from_spec(
                model_robot(effective, settings), start, goal,
                request.duration, xi_start=xi_start, xi_goal=xi_end,
                poles=settings["dfl.pole"],
                mode="open_loop" if law == "dfl_open_loop" else "tracking",
                period=control_period, start_time=time,
                open_loop_input=settings["dfl.open_loop_input"], name=law,
                qdot_start=np.array(qdot, dtype=float) if moving else None)
        except PlanError as error:
            raise LawError(getattr(error, "parameter", "goal_position"), str(error)) from error
    raise LawError("law", f"unknown law '{law}'")
