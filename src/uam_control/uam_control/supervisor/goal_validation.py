"""Check /regulate and /track goals before anything changes (no rclpy).

Every check raises :class:`~uam_control.laws.law_request.LawError` naming the goal
field: NaN or inf, wrong lengths, unknown or duplicate joints, a position
outside the joint range (unreachable), negative tolerances or timeouts, a
duration < 0 (0 is "as fast as the limits allow" for a DFL motion, > 0 for the
others), compensator values of the wrong length, a DFL motion nothing fits in (regularity,
effort or position limits: naming the shortest duration found that fits), or a goal kind no controller is designed for on the
robot as it is now (among them: a stuck actuator whose effort nothing balances, so
that no rest configuration exists), or a P_a R_u goal from rest on the passive joint's
invariant set (sin q2 = 0: no input moves q2) that asks q2 to move, or an XYRR /track
goal from a start with link 4 orthogonal to link 3 or across that (a /regulate goal
moves the base out of it first).
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.laws.dfl.chain_law import chain_plan, is_paper_xyrr
from uam_control.laws.dfl.chain_plan import ChainPlanError
from uam_control.laws.dfl.motion_planner import plan_motion
from uam_control.laws.dfl.plan_checks import C34_MIN
from uam_control.laws.dfl.plan_error import PlanError
from uam_control.laws.dfl.singularity_escape import (near_singularity, needs_escape,
                                                     plan_escape)
from uam_control.laws.gravity.swingup_balance import upright_goal_error
from uam_control.laws.law_request import LawError, goal_in_robot_order
from uam_control.laws.registry import (MOVING_START_STRETCH, is_moving,
                                       plan_from_moving_state, steering_approach)
from uam_control.laws.steering.boundary_approach import INVARIANT_SIN, on_invariant_set
from uam_control.laws.steering.elbow.nilpotent import DEGENERATE_SIN2
from uam_control.laws.steering.settings import SteeringSettings
from uam_control.models.pr_model import PRModel
from uam_control.models.xyrr_model import XYRRModel
from uam_control.supervisor.law_selection import choose_law
from uam_control.supervisor.phase_machine import Goal
from uam_common.robot_spec import RobotSpec


def _finite_non_negative(field: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0.0:
        raise LawError(field, f"must be a finite number >= 0, got {value}")
    return value


def validate_goal(robot: RobotSpec, effective: RobotSpec, kind: str, joint_names, positions,
                  *, position_tolerance: float, velocity_tolerance: float, timeout: float,
                  defaults: dict, now: float, duration: float = 0.0,
                  compensator_start=(), compensator_end=(), open_loop: bool = False,
                  plan_start=(), q_now=None, stuck=None, qdot_now=None) -> Goal:
    """A checked :class:`Goal`, or :class:`LawError` naming the field.

    Parameters
    ----------
    robot, effective : RobotSpec
        The robot as built, and as it remains after detected faults.
    kind : {"regulate", "track"}
    defaults : dict
        ``position_tolerance``, ``velocity_tolerance``, ``timeout`` used where the
        goal gives 0; ``timeout_margin`` added to T for track goals.
    q_now : ndarray, optional
        The current joint positions; a DFL motion is trial-planned from them so
        that a motion the planner refuses is refused here, before the goal starts.
    stuck : mapping of str to float, optional
        Stuck joints (passive in ``effective``) -> their constant effort, N or N m.
    qdot_now : ndarray, optional
        The current joint velocities (with ``q_now``: a steering goal from rest on the
        passive joint's invariant set is refused).
    """
    position = goal_in_robot_order(robot, joint_names, positions)
    for i, name in enumerate(robot.joint_names):
        lo, hi = robot.position_min[i], robot.position_max[i]
        if not lo <= position[i] <= hi:
            raise LawError("positions", f"joint '{name}' goal {position[i]} is outside its "
                                        f"range [{lo}, {hi}]: unreachable")
    ptol = _finite_non_negative("position_tolerance", position_tolerance) or \
        defaults["position_tolerance"]
    vtol = _finite_non_negative("velocity_tolerance", velocity_tolerance) or \
        defaults["velocity_tolerance"]
    tmo = _finite_non_negative("timeout", timeout)
    duration = float(duration)
    if kind == "track" and (not math.isfinite(duration) or duration < 0.0):
        raise LawError("duration", f"must be >= 0 s (0: as fast as the limits allow), got "
                                   f"{duration}")
    for field, values in (("compensator_start", compensator_start),
                          ("compensator_end", compensator_end)):
        values = list(values)
        if len(values) not in (0, 4):
            raise LawError(field, f"expected 0 or 4 values (xi1, xi1', xi1'', xi1'''), got "
                                  f"{len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise LawError(field, f"must be finite, got {values}")
    plan_start = tuple(float(v) for v in plan_start)
    if plan_start:
        if kind != "track":
            raise LawError("plan_start", "only a track goal plans a motion")
        if len(plan_start) != robot.n or not all(math.isfinite(v) for v in plan_start):
            raise LawError("plan_start", f"expected 0 or {robot.n} finite values, got "
                                         f"{list(plan_start)}")
    choice = choose_law(kind, effective, stuck)
    law = choice.law
    if law is None:
        also = kind == "track" and choose_law("regulate", effective, stuck).law is not None
        raise LawError("goal", choice.reason + ("; use /regulate" if also else ""))
    if law == "swingup" and upright_goal_error(position):
        raise LawError("positions", upright_goal_error(position))
    if law == "elbow_steering" and abs(math.sin(2.0 * position[1])) < DEGENERATE_SIN2:
        raise LawError("positions", f"elbow goal {position[1]:.6g} rad: the elbow straight, "
                                    f"folded or at a right angle (sin 2 q2 = 0) is where the "
                                    f"nilpotent approximation of elbow_steering loses rank; "
                                    f"the arm cannot be steered to it")
    if law == "iterative_steering" and q_now is not None and qdot_now is not None:
        _check_passive_can_move(effective, q_now, qdot_now, position, ptol, vtol)
    if law == "iterative_steering" and not (
            q_now is not None and qdot_now is not None
            and on_invariant_set(q_now[1], qdot_now, vtol)):
        # (from the invariant set a goal that keeps q2 is a q1 motion: no approach)
        _check_boundary_approach(effective, position)
    chain = law == "dfl_tracking" and not is_paper_xyrr(effective)
    if chain:
        # the chain the law runs on: idled spare actuators are passive for it
        _check_chain_goal(effective.with_passive(choice.idled), kind, q_now, qdot_now,
                          position, duration, plan_start, compensator_start,
                          compensator_end, open_loop, defaults)
        if kind != "track":
            duration = defaults["regulate_duration"]
    if kind == "track" and duration == 0.0 and law != "dfl_tracking":
        raise LawError("duration", f"must be > 0 s for {law} (0, as fast as the limits "
                                   f"allow, is for DFL motions)")
    paper_dfl = law == "dfl_tracking" and not chain
    if paper_dfl and q_now is not None and not plan_start \
            and needs_escape(q_now, position):
        # Link 4 orthogonal to link 3 at the start, or the goal across that: one DFL
        # motion cannot do it; /regulate moves the base out of it first.
        duration = _escape_trial(effective, kind, q_now, qdot_now, position, defaults)
    elif paper_dfl and q_now is not None and not plan_start \
            and qdot_now is not None and is_moving(qdot_now):
        # A goal that preempts a moving robot: checked as the controller plans it, from
        # the moving state (the motion may be stretched).
        try:
            duration = _moving_trial(effective, q_now, qdot_now, position,
                                     duration if kind == "track"
                                     else defaults["regulate_duration"],
                                     compensator_start, compensator_end, defaults)
        except LawError:
            # Next to the singularity (a goal sent during the base motion out of it):
            # /regulate moves out of it first, as the controller will.
            if kind == "track" or not near_singularity(q_now):
                raise
            duration = _escape_trial(effective, kind, q_now, qdot_now, position, defaults)
    elif paper_dfl and q_now is not None:
        if kind == "track":
            duration = _trial_plan(effective, plan_start or q_now, position, duration,
                                   compensator_start, compensator_end, defaults)
        else:
            # /regulate: the default motion time, or the shortest that fits if longer.
            duration = _trial_plan(effective, q_now, position, defaults["regulate_duration"],
                                   compensator_start, compensator_end, defaults,
                                   stretch=True)
    if kind == "track":
        moving = qdot_now is not None and bool(np.any(np.abs(qdot_now) > vtol))
        if law == "dfl_tracking" and moving and not plan_start:
            # From a moving state (a goal that preempts one) the controller may stretch
            # the motion (MOVING_START_STRETCH): the goal is given that long.
            tmo = tmo or max(MOVING_START_STRETCH) * duration + defaults["timeout_margin"]
        tmo = tmo or duration + defaults["timeout_margin"]
    else:
        tmo = tmo or defaults["timeout"]
        duration = duration if law == "dfl_tracking" and q_now is not None else 0.0
    return Goal(kind, tuple(position), ptol, vtol, tmo, duration,
                tuple(compensator_start), tuple(compensator_end), bool(open_loop), now,
                plan_start)


def _check_passive_can_move(effective, q_now, qdot_now, goal, ptol, vtol) -> None:
    """From rest with sin q2 = 0 no input moves q2 (q2'' = sin(q2) q1''/k2 and q2' = 0):
    a goal that needs q2 to move is unreachable from there, whatever the law does."""
    q2, v = float(q_now[1]), np.abs(np.asarray(qdot_now, dtype=float))
    moves_q2 = abs(math.remainder(float(goal[1]) - q2, 2.0 * math.pi)) > ptol
    if abs(math.sin(q2)) < INVARIANT_SIN and (v <= vtol).all() and moves_q2:
        name = effective.joint_names[1]
        raise LawError("positions", (
            f"unreachable from the current state: the robot is at rest with the passive "
            f"joint '{name}' at {q2:.4g} rad, where sin({name}) = 0, and there "
            f"{name}'' = sin({name}) q1''/k2 = 0 whatever the input: no law can move "
            f"{name} to {float(goal[1]):.4g} rad. Start the simulator with '{name}' away "
            f"from 0 and pi (sim_node initial_position, /sim/reset)"))


def _check_boundary_approach(effective, goal) -> None:
    """A goal on a quadrant boundary is reached by a manoeuvre (laws/steering/
    boundary_approach.py) that does not exist for every goal: refused here, as the
    controller would refuse it (the registry's planner; steering tolerances at their
    defaults)."""
    limits = (float(effective.position_min[0]), float(effective.position_max[0]))
    try:
        steering_approach(PRModel.from_spec(effective), (float(goal[0]), float(goal[1])),
                          SteeringSettings(), limits)
    except ValueError as error:
        raise LawError("positions", str(error).removeprefix("goal: ")) from error


def _escape_trial(effective, kind, q_now, qdot_now, goal, defaults) -> float:
    """The DFL motion time after the first motion out of the singularity (s), as the
    controller will plan it (:func:`uam_control.laws.dfl.singularity_escape.plan_escape`
    on its model); LawError naming why for a /track goal or when nothing is found."""
    model, spec = _controller_model(effective, defaults)
    c0, cg = math.cos(float(q_now[3])), math.cos(float(goal[3]))
    if kind == "track":
        where = ("link 4 is (nearly) orthogonal to link 3 at the start" if abs(c0) < C34_MIN
                 else "the goal has link 4 on the other side of orthogonal to link 3")
        raise LawError("q_start" if abs(c0) < C34_MIN else "positions", (
            f"{where} (cos q4 = {c0:.3g} -> {cg:.3g}): no DFL motion starts there or "
            f"crosses it (regularity condition c34 != 0). /regulate moves the base out of "
            f"it first"))
    qdot = np.zeros(4) if qdot_now is None else np.asarray(qdot_now, dtype=float)
    try:
        escape = plan_escape(model, np.asarray(q_now, dtype=float), qdot,
                             np.asarray(goal, dtype=float), defaults["regulate_duration"],
                             position_min=spec.position_min, position_max=spec.position_max)
    except PlanError as error:
        raise LawError(error.parameter, f"the planner refuses this motion: {error}") from error
    return float(escape.plan.duration)


def _moving_trial(effective, q_now, qdot_now, goal, duration, xi_start, xi_end,
                  defaults) -> float:
    """The motion time the controller will plan from the moving state (s),
    :func:`uam_control.laws.registry.plan_from_moving_state` on the model it is told;
    ``duration`` 0 (as fast as the limits allow) is first planned from rest at ``q_now``."""
    _, spec = _controller_model(effective, defaults)
    if duration == 0.0:
        duration = _trial_plan(effective, q_now, goal, 0.0, xi_start, xi_end, defaults)
    try:
        return float(plan_from_moving_state(spec, q_now, qdot_now, goal, duration,
                                            tuple(xi_start), tuple(xi_end)).duration)
    except PlanError as error:
        raise LawError(error.parameter, f"the planner refuses this motion from the moving "
                       f"state: {error}") from error


def _check_chain_goal(law_spec, kind, q_now, qdot_now, goal, duration, plan_start,
                      compensator_start, compensator_end, open_loop, defaults) -> None:
    """A DFL goal on a CP-hinged chain other than the paper's XYRR: the options it does
    not have are refused naming them, and the rest-to-rest plan is built as the controller
    will build it (LawError naming ``positions`` for a goal that is no rest configuration
    or is on another branch, ``duration`` for a motion the slides cannot drive, ``state``
    when moving, ``model`` when the believed model is no CP-hinged chain)."""
    if kind == "track" and float(duration) == 0.0:
        raise LawError("duration", "must be > 0 s on this chain (0, as fast as the limits "
                                   "allow, is planned for the paper's XYRR robot only)")
    if open_loop:
        raise LawError("open_loop", "the open-loop DFL experiment is the paper's XYRR robot "
                                    "only; this chain runs dfl_tracking")
    for field, given in (("plan_start", plan_start), ("compensator_start", compensator_start),
                         ("compensator_end", compensator_end)):
        if given:
            raise LawError(field, "is for the paper's XYRR robot; the other chains plan "
                                  "from the measured rest")
    if q_now is None:
        return
    settings = defaults.get("model")
    spec = settings.believed(law_spec) if settings is not None else law_spec
    qdot = np.zeros(law_spec.n) if qdot_now is None else qdot_now
    T = float(duration) if kind == "track" else defaults["regulate_duration"]
    try:
        chain_plan(spec, q_now, qdot, goal, T)
    except ChainPlanError as error:
        # (a singular plan, xi_*, is a motion too fast or too far for its time: the
        # compensator's ends are not the user's to choose on these chains)
        field = {"q_goal": "positions", "q_start": "state", "effort_limit": "duration",
                 "xi_start": "duration", "xi_goal": "duration",
                 "carriage_limits": "positions"}.get(error.field,
                                                                   error.field)
        raise LawError(field, f"no regular DFL plan of {T:g} s: "
                              f"{str(error).partition(': ')[2] or error}") from error
    except ValueError as error:   # the believed model is no CP-hinged chain
        raise LawError("model", f"the controller's model of this chain cannot run "
                                f"dfl_tracking: {error}") from error


def _controller_model(effective, defaults):
    """The XYRR model the controller is told (``defaults["model"]``), and its spec."""
    settings = defaults.get("model")
    spec = settings.believed(effective) if settings is not None else effective
    return XYRRModel.from_spec(spec), spec


def _trial_plan(effective, q_now, goal, duration, xi_start, xi_end, defaults,
                stretch: bool = False) -> float:
    """The motion time the controller will plan with (s): ``duration``, or with 0 the
    fastest that fits (:func:`uam_control.laws.dfl.motion_planner.plan_motion`, the
    controller's own planner, on the model the controller is told: ``defaults["model"]``);
    ``stretch``: the shortest that fits if ``duration`` does not. LawError naming why when
    nothing fits."""
    model, spec = _controller_model(effective, defaults)
    args = (model, np.asarray(q_now, dtype=float), np.asarray(goal, dtype=float))
    options = dict(xi_start=tuple(xi_start), xi_goal=tuple(xi_end),
                   defaults=(tuple(defaults["compensator_start"]),
                             tuple(defaults["compensator_end"])),
                   position_min=spec.position_min, position_max=spec.position_max)
    try:
        try:
            return float(plan_motion(*args, duration, **options).duration)
        except PlanError as error:
            shortest = getattr(error, "shortest", None)
            if not (stretch and shortest):
                raise
            return float(shortest)        # (a plan at it was found: it fits)
    except PlanError as error:
        raise LawError(error.parameter, f"the planner refuses this motion: {error}") from error
