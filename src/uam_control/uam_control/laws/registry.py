"""The laws by name, each built from a request with the controller's own model (no rclpy).

The controller never uses the simulator's internals: its models are the closed
forms of :mod:`uam_control.models` built from the robot file's numbers, scaled
by ``model.mass_scale`` / ``model.inertia_scale`` when a mismatch is studied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

# Every law's module is imported when the controller starts, not at the first request:
# a first import inside the loop would stall it long enough for the simulator's watchdog.
from uam_common.robot_spec import RobotSpec
from uam_control.laws.computed_torque.computed_torque import ComputedTorque
from uam_control.laws.computed_torque.rest_to_rest_quintic import rest_to_rest_quintic
from uam_control.laws.dfl.chain_law import build_chain_dfl, is_paper_xyrr
from uam_control.laws.dfl.chain_plan import ChainPlanError
from uam_control.laws.dfl.modes import Mode
from uam_control.laws.dfl.motion_planner import plan_motion
from uam_control.laws.dfl.plan_error import PlanError
from uam_control.laws.dfl.plan_search import plan_from_state
from uam_control.laws.dfl.singularity_escape import (SingularityEscape, near_singularity,
                                                     needs_escape, plan_escape)
from uam_control.laws.dfl.tracking import TrackingGains
from uam_control.laws.dfl.tracking_law import DFLTracking
from uam_control.laws.gravity.swingup_law import build_swingup, prepare_swingup
from uam_control.laws.law_request import LAWS, LawError, LawRequest
from uam_control.laws.safe.safe_laws import BrakeLaw, HoldLaw, IdleLaw
from uam_control.laws.settings import LawSettings
from uam_control.laws.steering.boundary_approach import (BoundaryApproachSteering,
                                                         on_invariant_set,
                                                         plan_boundary_approach)
from uam_control.laws.steering.elbow.elbow_steering import ElbowSteering
from uam_control.laws.steering.iterative_steering import IterativeSteering
from uam_control.laws.steering.tuning import SteeringTuning
from uam_control.models.closed_form import closed_form_model
from uam_control.models.model_settings import ModelSettings
from uam_control.models.xyrr_model import XYRRModel


def controller_model(robot: RobotSpec, model: ModelSettings):
    """Closed-form model (inertia, bias) of the robot's structure, as the controller knows it."""
    return closed_form_model(model.believed(robot))


@dataclass(frozen=True)
class LawContext:
    """What every law builder gets: the robots, the request, the state, the settings.

    ``robot`` is the robot as built, ``effective`` the robot as the law must treat it
    (failed actuators passive); ``q``, ``qdot`` (robot order, SI) the state at ``time``
    (s), when the law starts; ``control_period`` (s) the period of its evaluations.
    """

    robot: RobotSpec
    effective: RobotSpec
    request: LawRequest
    time: float
    q: np.ndarray
    qdot: np.ndarray
    settings: LawSettings
    control_period: float

    @property
    def model(self):
        return controller_model(self.robot, self.settings.model)

    @property
    def goal(self) -> np.ndarray:
        return np.array(self.request.goal, dtype=float)


def _idle(c: LawContext):
    return IdleLaw(c.robot.n, c.effective.actuated)


def _brake(c: LawContext):
    return BrakeLaw(c.effective.actuated, c.settings.brake.damping, c.effective.effort_limit)


def _hold(c: LawContext):
    return HoldLaw(c.model, c.effective.actuated, np.array(c.q, dtype=float),
                   c.settings.hold.kp, c.settings.hold.kd, c.effective.effort_limit)


def _computed_torque(c: LawContext):
    goal, q, gains = c.goal, c.q, c.settings.computed_torque
    angular = [kind == "hinge" for kind in c.robot.joint_types]
    reference = None
    if c.request.duration > 0.0:
        # A rest-to-rest motion of the requested duration instead of a step.
        unwrapped = np.array(goal)
        for i, is_hinge in enumerate(angular):
            if is_hinge:  # go the short way round
                unwrapped[i] = q[i] + (goal[i] - q[i] + np.pi) % (2 * np.pi) - np.pi
        reference = rest_to_rest_quintic(q, unwrapped, c.request.duration, c.time)
    return ComputedTorque(c.model, goal, gains.kp, gains.kd, c.effective.effort_limit,
                          angular=angular, tolerance=gains.tolerance, reference=reference)


def _iterative_steering(c: LawContext):
    s = c.settings.steering
    limits = (float(c.robot.position_min[0]), float(c.robot.position_max[0]))
    q2, q2d = float(c.q[1]), float(c.goal[1])
    if (on_invariant_set(q2, c.qdot, s.velocity_tolerance)
            and abs(math.remainder(q2d - q2, 2.0 * math.pi)) <= s.tolerance):
        # At rest with sin q2 = 0 no input moves q2, and the goal keeps it: a q1 motion
        # (the alignment's PD through the PFL) is the whole of it.
        return HoldLaw(c.model, c.effective.actuated, np.array([c.goal[0], q2]), s.kp, s.kd,
                       c.effective.effort_limit)
    common = dict(effort_limit=float(c.effective.effort_limit[0]),
                  control_period=c.control_period, q1_limits=limits)
    try:
        plan = steering_approach(c.model, c.goal, s, limits)
    except ValueError as error:
        raise LawError("goal", str(error).removeprefix("goal: ")) from error
    try:
        if plan is not None:
            return BoundaryApproachSteering(c.model, c.goal, plan, s, **common)
        return IterativeSteering(c.model, c.goal, s, **common)
    except ValueError as error:
        raise LawError("steering", str(error)) from error


def _elbow_steering(c: LawContext):
    try:
        return ElbowSteering(c.model, c.goal, c.settings.elbow_steering,
                             effort_limit=float(c.effective.effort_limit[0]),
                             control_period=c.control_period)
    except ValueError as error:
        field, _, why = str(error).partition(": ")
        raise LawError("goal" if field == "goal" else "elbow_steering",
                       why if field == "goal" else str(error)) from error


def steering_approach(model, goal, settings, q1_limits):
    """The approach plan of a steering goal on a quadrant boundary, or None
    (:func:`uam_control.laws.steering.boundary_approach.plan_boundary_approach`)."""
    return plan_boundary_approach(
        model, goal, boundary_margin=SteeringTuning().boundary_margin,
        tolerance=settings.tolerance, velocity_tolerance=settings.velocity_tolerance,
        q1_limits=q1_limits)


#: From a moving state, motion times tried after the requested one (multiples of it).
MOVING_START_STRETCH = (2.0, 4.0)
#: m/s, rad/s: joint speeds up to which a state counts as at rest for planning (the
#: default goal velocity tolerance). A robot held after a goal is never exactly at rest;
#: the tracking feedback absorbs what is left.
REST_SPEED = 1e-3


def is_moving(qdot) -> bool:
    """Whether a DFL motion must be planned from the moving state (any joint faster than
    ``REST_SPEED``)."""
    return not bool(np.all(np.abs(np.asarray(qdot, dtype=float)) <= REST_SPEED))  # NaN: moving


def plan_from_moving_state(spec: RobotSpec, q, qdot, goal, duration: float, xi_start=(),
                           xi_goal=()):
    """The DFL plan from a moving state (a goal that preempts one, a switch after a
    fault), as the controller builds it and the supervisor checks it.

    The compensator values the request leaves empty are searched (the defaults are tuned
    for the paper's rest-to-rest example). A regular plan within the effort limits may
    need more time than asked for (the motion has to undo the velocity it starts with),
    so ``MOVING_START_STRETCH`` multiples of ``duration`` are tried before the plan is
    refused (PlanError naming the first refusal and the times tried).
    """
    model = XYRRModel.from_spec(spec)
    limits = dict(position_min=spec.position_min, position_max=spec.position_max)
    durations = [duration] + [k * duration for k in MOVING_START_STRETCH]
    first = None
    for T in durations:
        try:
            return plan_from_state(model, np.array(q, dtype=float),
                                   np.array(qdot, dtype=float), np.array(goal, dtype=float),
                                   T, xi_start or None, xi_goal or None, **limits)
        except PlanError as error:
            if error.parameter in ("q_start", "q_goal", "xi_start", "xi_goal") \
                    and error.time is None:
                raise
            first = first or error
    first.args = (f"{first} (motion times tried: "
                  f"{', '.join(f'{d:g}' for d in durations)} s)",)
    raise first


def _chain_dfl(c: LawContext):
    """dfl_tracking of the other CP-hinged chains (:mod:`uam_control.laws.dfl.chain_law`)."""
    if c.request.law == "dfl_open_loop":
        raise LawError("law", "dfl_open_loop is the paper's XYRR experiment only; this "
                              "chain runs dfl_tracking")
    spec = c.settings.model.believed(c.effective)
    try:
        return build_chain_dfl(spec, c.q, c.qdot, c.goal, c.request.duration, c.time,
                               c.control_period, c.settings.dfl.pole, name=c.request.law)
    except ChainPlanError as error:
        field = {"q_goal": "goal", "q_start": "state"}.get(error.field, error.field)
        raise LawError(field, str(error).partition(": ")[2] or str(error)) from error
    except ValueError as error:   # the believed model is no CP-hinged chain
        raise LawError("model", f"the controller's model of this chain cannot run "
                                f"dfl_tracking: {error}") from error


def _dfl(c: LawContext):
    request, s = c.request, c.settings.dfl
    if not is_paper_xyrr(c.effective):
        return _chain_dfl(c)
    moving = not request.plan_start and is_moving(c.qdot)
    mode = Mode.OPEN_LOOP if request.law == "dfl_open_loop" else Mode.TRACKING
    law_options = dict(mode=mode, period=c.control_period, start_time=c.time,
                       open_loop_input=s.open_loop_input, name=request.law,
                       tracking_error_limit=s.tracking_error_limit)
    if not request.plan_start and needs_escape(c.q, c.goal):
        return _escape(c, mode, law_options)
    spec = c.settings.model.believed(c.effective)
    model = XYRRModel.from_spec(spec)
    gains = TrackingGains.from_poles(s.pole)
    try:
        if moving:
            try:
                plan = plan_from_moving_state(spec, c.q, c.qdot, c.goal, request.duration,
                                              request.compensator_start,
                                              request.compensator_end)
            except PlanError:
                # Next to the singularity (a goal sent during the base motion out of it)
                # the plan from the moving state may find no margin: out of it first.
                if not request.plan_start and mode is Mode.TRACKING and near_singularity(c.q):
                    return _escape(c, mode, law_options)
                raise
        else:
            # From rest: the supervisor's trial plan and this one are the same planner's.
            plan = plan_motion(
                model, np.array(request.plan_start or c.q, dtype=float), c.goal,
                request.duration, xi_start=request.compensator_start,
                xi_goal=request.compensator_end,
                defaults=(tuple(s.compensator_start), tuple(s.compensator_end)),
                position_min=spec.position_min, position_max=spec.position_max)
    except PlanError as error:
        raise LawError(error.parameter, str(error)) from error
    return DFLTracking(model, plan, gains, **law_options)


def _escape(c: LawContext, mode: Mode, law_options: dict):
    """A DFL goal no DFL motion can start on (link 4 orthogonal to link 3, or the goal
    across that): a base motion out of it first
    (:mod:`uam_control.laws.dfl.singularity_escape`). The supervisor sends such a goal
    only for /regulate; a rebuild of a /track law (a calibration, a switch after a fault)
    whose state has come that close to the singularity gets it too, since no DFL motion
    can start there, and its time budget is then the law's, not the goal's."""
    if mode is Mode.OPEN_LOOP:
        raise LawError("law", "an open-loop DFL motion cannot start with link 4 orthogonal "
                       "to link 3 (or cross it); the tracking law moves out of it first")
    spec = c.settings.model.believed(c.effective)
    model = XYRRModel.from_spec(spec)
    try:
        escape = plan_escape(model, c.q, c.qdot, c.goal, c.request.duration,
                             position_min=spec.position_min, position_max=spec.position_max)
    except PlanError as error:
        raise LawError(error.parameter, str(error)) from error
    options = dict(law_options, start_time=c.time + escape.duration)
    dfl = DFLTracking(model, escape.plan, TrackingGains.from_poles(c.settings.dfl.pole),
                      **options)
    return SingularityEscape(model, escape, dfl, start_time=c.time,
                             effort_limit=model.effort_limit, name=c.request.law)


def _swingup(c: LawContext):
    return build_swingup(c.model, c.effective, c.goal, c.time, c.q, c.qdot, c.settings.swingup)


#: Law name (``LawRequest.law``, ``ControllerStatus.law``) -> its builder.
LAW_BUILDERS: dict[str, Callable[[LawContext], object]] = {
    "idle": _idle, "brake": _brake, "hold": _hold, "computed_torque": _computed_torque,
    "iterative_steering": _iterative_steering, "elbow_steering": _elbow_steering,
    "dfl_tracking": _dfl, "dfl_open_loop": _dfl,
    "swingup": _swingup,
}
assert set(LAW_BUILDERS) == set(LAWS), "every law of law_request.LAWS has a builder"


def make_law(robot: RobotSpec, effective: RobotSpec, request: LawRequest, time: float,
             q: np.ndarray, qdot: np.ndarray, settings: LawSettings,
             control_period: float):
    """A ready-to-run law for ``request`` starting at ``time`` from state ``(q, qdot)``.

    Parameters
    ----------
    robot : RobotSpec
        The robot as built.
    effective : RobotSpec
        The robot as the law must treat it (failed actuators passive).
    request : LawRequest
        Already checked by :func:`uam_control.laws.law_request.validate_request`.
    settings : LawSettings
        Every law family's settings.
    control_period : float
        s, the period of the law's evaluations.

    Raises
    ------
    LawError
        If the law cannot be built (e.g. a DFL plan that violates the regularity
        conditions); the message names the field.
    """
    builder = LAW_BUILDERS.get(request.law)
    if builder is None:
        raise LawError("law", f"unknown law '{request.law}'")
    return builder(LawContext(robot, effective, request, time, np.asarray(q, dtype=float),
                              np.asarray(qdot, dtype=float), settings, control_period))


def prepare_laws(robot: RobotSpec, settings: LawSettings) -> list[str]:
    """Compute, before the control loop starts, what a law would compute when it is
    requested and takes seconds (the gravity arms' catch regions and swing-up plan);
    returns what was prepared, for the log."""
    return prepare_swingup(controller_model(robot, settings.model), robot, settings.swingup)
