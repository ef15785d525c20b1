"""The supervisor's action servers ``/regulate`` and ``/track``: goals in, results out.

Every goal is accepted by the action layer and then validated, so that a bad one ends
at once with ``success=false`` and a message naming the field (a rejected goal carries
no result). An accepted goal is handed to the
:class:`~uam_control.supervisor.phase_machine.PhaseMachine`; the machine's ``finish``
actions end it (:meth:`GoalServer.finish`). Feedback and cancel requests are handled
at the node's publish rate (:meth:`GoalServer.on_publish_tick`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future

from uam_common.robot_spec import RobotSpec
from uam_control.laws.law_request import LawError
from uam_control.models.chain_kinematics import last_centre_of_percussion
from uam_control.supervisor.goal_validation import validate_goal
from uam_control.supervisor.phase_machine import PhaseMachine
from uam_msgs.action import Regulate, TrackTrajectory

__all__ = ["GoalServer", "LatestState", "output_error"]


@dataclass
class LatestState:
    """The last joint state the supervisor took (robot order, SI units, sim time)."""

    time: float = 0.0
    q: np.ndarray | None = None
    qdot: np.ndarray | None = None


def output_error(robot: RobotSpec, status) -> np.ndarray | None:
    """``z_d - z`` of the flat outputs (the last link's CP of an (XY)_a (nR)_u chain: CP4
    of the XYRR robot, eq. 12), shape (2,), m.

    For other robots the error of the first two joints. None when ``status`` (a
    ControllerStatus) carries no reference.
    """
    ref = np.asarray(status.reference_position, dtype=float)
    q = np.asarray(status.feedback_position, dtype=float)
    if ref.shape != (robot.n,) or q.shape != ref.shape or not np.all(np.isfinite(ref)):
        return None
    if robot.structure.startswith("xyr") and robot.joint_types[-1] == "hinge":
        z = last_centre_of_percussion(robot, np.vstack([ref, q]))
        return z[0] - z[1]
    return (ref - q)[:2]


class GoalServer:
    """The two action servers of a supervisor node and the goal running on them.

    Parameters
    ----------
    node : rclpy.node.Node
        Hosts the servers and the logger.
    machine : PhaseMachine
    latest : LatestState
        Shared with the node, which updates it.
    defaults : dict
        :func:`~uam_control.supervisor.supervisor_parameters.goal_defaults`.
    apply : callable
        Carries out the machine's actions (the node's).
    refusal : callable
        ``() -> str | None``: why no goal may start now (None: one may).
    """

    def __init__(self, node, machine: PhaseMachine, latest: LatestState, defaults: dict,
                 apply: Callable, refusal: Callable[[], str | None]):
        self._node = node
        self._machine = machine
        self._robot = machine.robot
        self._latest = latest
        self._defaults = defaults
        self._apply = apply
        self._refusal = refusal
        self._active = None          # (goal_handle, future, action_type)
        self._accepted_at = 0.0
        self._max_output_error = 0.0
        # A reset announced before its states came: goals wait for the new start (or for
        # the deadline, steady s: a reset too small to be seen in the states).
        self._new_start: Future | None = None
        self._new_start_deadline = -math.inf
        self._servers = [
            ActionServer(node, Regulate, "/regulate", execute_callback=self.execute_regulate,
                         goal_callback=self.on_goal_request, cancel_callback=self.on_cancel),
            ActionServer(node, TrackTrajectory, "/track", execute_callback=self.execute_track,
                         goal_callback=self.on_goal_request, cancel_callback=self.on_cancel),
        ]

    @property
    def active(self) -> bool:
        """A goal is running."""
        return self._active is not None

    # ------------------------------------------------------------ new start after a reset
    def hold_until_new_start(self, deadline: float) -> None:
        """Goals wait until the states of a reset's new start came (or steady ``deadline``):
        a goal sent meanwhile would start from the old state and be aborted by the jump."""
        if self._new_start is None or self._new_start.done():
            self._new_start = Future()
        self._new_start_deadline = deadline

    def new_start_seen(self) -> None:
        if self._new_start is not None and not self._new_start.done():
            self._new_start.set_result(True)

    def on_health_tick(self, now: float) -> None:
        """Steady ``now``: release goals held past the new-start deadline."""
        if now > self._new_start_deadline:
            self.new_start_seen()

    # ------------------------------------------------------------ the running goal
    def finish(self, success: bool, message: str) -> None:
        """End the running goal (nothing to do without one)."""
        if self._active is None:
            return
        handle, future, result_type = self._active
        self._active = None
        latest, machine = self._latest, self._machine
        result = result_type.Result(success=success, message=message)
        if latest.q is not None:
            result.final_position = latest.q.tolist()
            if machine.errors is not None:
                result.final_position_error = machine.errors.position.tolist()
        result.failed_joints = list(machine.failed)
        result.elapsed = latest.time - self._accepted_at
        if hasattr(result, "iterations"):
            result.iterations = int(machine.iteration)
        if hasattr(result, "max_output_error"):
            result.max_output_error = float(self._max_output_error)
        if not future.done():
            future.set_result((success, result))

    def on_status(self, status) -> None:
        """A ControllerStatus: the largest output error of the running goal."""
        error = output_error(self._robot, status)
        if error is not None and self._active is not None:
            self._max_output_error = max(self._max_output_error, float(np.hypot(*error)))

    def on_publish_tick(self, status) -> None:
        """Cancel a goal whose cancel was requested, else send its feedback; ``status``
        is the last ControllerStatus (or None)."""
        if self._active is None:
            return
        handle, _, action_type = self._active
        if handle.is_cancel_requested:
            self._apply(self._machine.cancel(self._latest.time, "goal canceled: holding"))
            return
        m = self._machine
        feedback = action_type.Feedback()
        feedback.phase = m.phase.value
        if hasattr(feedback, "active_law"):
            feedback.active_law = m.active_law
            feedback.iteration = int(m.iteration)
            if m.errors is not None:
                feedback.position_error = m.errors.position.tolist()
                feedback.error_norm = m.errors.norm
        else:
            feedback.time_from_start = self._latest.time - self._accepted_at
            error = None if status is None else output_error(self._robot, status)
            if error is not None:
                feedback.output_error = [float(v) for v in error]
                feedback.error_norm = float(np.hypot(*error))
        handle.publish_feedback(feedback)

    # ------------------------------------------------------------ action callbacks
    def on_goal_request(self, goal_request) -> GoalResponse:
        return GoalResponse.ACCEPT

    def on_cancel(self, goal_handle) -> CancelResponse:
        return CancelResponse.ACCEPT

    async def execute_regulate(self, goal_handle):
        g = goal_handle.request
        return await self._execute(goal_handle, Regulate, "regulate", dict(
            joint_names=list(g.joint_names), positions=list(g.positions),
            position_tolerance=g.position_tolerance, velocity_tolerance=g.velocity_tolerance,
            timeout=g.timeout))

    async def execute_track(self, goal_handle):
        g = goal_handle.request
        return await self._execute(goal_handle, TrackTrajectory, "track", dict(
            joint_names=list(g.joint_names), positions=list(g.positions),
            position_tolerance=0.0, velocity_tolerance=0.0, timeout=0.0, duration=g.duration,
            compensator_start=list(g.compensator_start),
            compensator_end=list(g.compensator_end), open_loop=g.open_loop,
            plan_start=list(g.plan_start)))

    async def _execute(self, goal_handle, action_type, kind, fields):
        if self._new_start is not None and not self._new_start.done():
            await self._new_start
        latest = self._latest
        try:
            why = self._refusal()
            if why is not None:
                raise LawError("goal", why)
            goal = validate_goal(self._robot, self._machine.effective, kind, now=latest.time,
                                 defaults=self._defaults, q_now=latest.q,
                                 qdot_now=latest.qdot, stuck=self._machine.stuck, **fields)
        except LawError as error:
            goal_handle.abort()
            self._node.get_logger().warn(f"/{kind} goal refused: {error}")
            return action_type.Result(success=False, message=str(error))
        if self._active is not None:
            self.finish(False, f"preempted by a new {kind} goal")
        future = Future()
        self._active = (goal_handle, future, action_type)
        self._accepted_at = latest.time
        self._max_output_error = 0.0
        self._apply(self._machine.start_goal(goal, latest.time))
        success, result = await future
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif success:
            goal_handle.succeed()
            self._machine.after_done()
        else:
            goal_handle.abort()
        return result
