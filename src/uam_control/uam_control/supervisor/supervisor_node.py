"""supervisor_node: goals in, phases sequenced, actuator faults detected and survived.

Action servers ``/regulate`` and ``/track`` validate goals (bad input: the goal
ends at once with ``success=false`` and a message naming the field), tell the
controller which law to run on ``/controller/command``, send feedback (phase,
iteration, errors) and, on cancel, bring the robot to a hold. A fault detector
on generalized-momentum residuals watches ``/joint_states`` and
``/effort_command`` only; an isolated fault is published on ``/faults``, the
joint is marked passive and the law designed for the robot that remains takes
over. If joint states or the controller stop (steady clock), the goal is
aborted and the robot sent to its safe state; ``/supervisor/state`` and
``/diagnostics`` say so. The decisions are :mod:`uam_control.supervisor.phase_machine`'s.

A state set by ``/sim/reset`` is not a motion: a state that no motion within
``reset_detection.max_acceleration`` reaches from the last one, or a sim time
that goes back (:mod:`uam_control.faults.state_jump`), or the simulator's
``/sim/reset_event`` (it may come after the first states of the new start),
restarts the fault observer there and aborts a running goal ("the robot's state
was reset"). Faults already isolated stay: the supervisor learns of a repair
only from the user, through ``/supervisor/clear_faults`` (std_srvs/Trigger;
refused while a goal runs), not from ``clear_faults`` of ``/sim/reset``, which it
does not see. While ``sim_node`` or ``controller_node`` report
``realtime_state`` ``overrun`` on ``/diagnostics``
(:mod:`uam_control.supervisor.realtime_watch`), goals are refused and the running one is
aborted.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from uam_control.faults.fault_detection import FAULT_DETECTION_PARAMETERS, FaultDetectionConfig, \
    FaultMonitor
from uam_control.faults.fault_supervision import FaultSupervision
from uam_control.supervisor.goal_validation import validate_goal
from uam_control.laws.registry import controller_model
from uam_control.models.model_settings import ModelSettings
from uam_common.settings import settings_from
from uam_control.laws.law_request import LawError
from uam_control.supervisor.law_selection import describe
from uam_control.supervisor.phase_machine import FAULT, PhaseMachine
from uam_common.ros.polled_subscription import polled_subscription, take_in_reception_order
from uam_control.supervisor.realtime_watch import OverrunWatch, watched_node
from uam_control.faults.state_jump import StateJumpDetector
from uam_control.supervisor.supervisor_parameters import SUPERVISOR_PARAMETERS, goal_defaults
from uam_control.models.xyrr_kinematics import cp4
from uam_msgs.action import Regulate, TrackTrajectory
from uam_msgs.msg import ActuatorFault, ControllerCommand, ControllerStatus, SupervisorState
from uam_common.ros.message_info import subscribe_with_info
from uam_common.ros.node_main import StartupError, run_node
from uam_common.parameters import ParameterError
from uam_common.robot_spec import load_robot
from uam_common.ros.diagnostics import ERROR, OK, WARN, diagnostic_array
from uam_common.ros.parameters import declare_parameters
from uam_common.ros.stamps import to_seconds, to_time

STREAM_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
EVENT_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /diagnostics of the other nodes: periodic, a lost one is replaced by the next (best
#: effort also matches a best-effort publisher).
DIAGNOSTICS_IN_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
KIND_CODES = {"unknown": ActuatorFault.KIND_UNKNOWN, "torque_loss": ActuatorFault.KIND_TORQUE_LOSS,
              "partial": ActuatorFault.KIND_PARTIAL, "stuck": ActuatorFault.KIND_STUCK}


def _arrival(info) -> float | None:
    """DDS receive time of a message (s), from rclpy's MessageInfo, or None."""
    try:
        stamp = info["received_timestamp"]
    except (TypeError, KeyError):
        return None
    return stamp * 1e-9 if stamp else None


class SupervisorNode(Node):
    def __init__(self):
        super().__init__("supervisor_node")
        p = declare_parameters(self, SUPERVISOR_PARAMETERS)
        try:
            robot = load_robot(p["robot"])
            detector_names = {spec[0] for spec in FAULT_DETECTION_PARAMETERS}
            detector_values = {k: (v[0] if isinstance(v, list) and len(v) == 1 else v)
                               for k, v in p.items() if k in detector_names}
            config = FaultDetectionConfig.from_parameters(detector_values).validated(robot.n)
            self.jumps = StateJumpDetector(p["reset_detection.max_acceleration"],
                                           p["reset_detection.position_tolerance"],
                                           p["reset_detection.velocity_tolerance"])
            self.overrun = OverrunWatch(p["overrun_report_timeout"])
        except (ParameterError, ValueError) as error:
            raise StartupError(self.get_name(), str(error)) from error
        self.robot = robot
        self.params = p
        self.machine = PhaseMachine(robot, settle_time=p["goal.settle_time"],
                                    long_settle_time=p["goal.long_settle_time"],
                                    regulate_duration=p["regulate_duration"],
                                    regulate_dfl_duration=p["regulate_dfl_duration"])
        self.faults = None
        if p["fault_detection.enabled"]:
            # The controller's closed forms (checked against MuJoCo's model in the tests):
            # ~4 us per sample instead of ~40 us for the generic model.
            monitor = FaultMonitor(controller_model(robot, settings_from(ModelSettings, p, "model.",
                                                                        validate=False)),
                                   robot.joint_names,
                                   robot.actuated, robot.effort_limit, config)
            by_arrival = (p["fault_detection.pair_by_arrival"]
                          and p["fault_detection.command_lag"] > 0)
            self.faults = FaultSupervision(monitor, p["fault_detection.grouping_window"],
                                           max_command_gap=p["fault_detection.max_command_gap"],
                                           command_lag=p["fault_detection.command_lag"],
                                           pairing_margin=p["fault_detection.pairing_margin"],
                                           pairing_window=p["fault_detection.pairing_window"],
                                           pair_by_arrival=by_arrival,
                                           stale_age=p["fault_detection.sim_max_command_age"],
                                           command_timeout=p["fault_detection.sim_command_timeout"],
                                           stall_guard=p["fault_detection.stall_guard"])
        self.command_pub = self.create_publisher(ControllerCommand, "/controller/command",
                                                 LATCHED_QOS)
        self.state_pub = self.create_publisher(SupervisorState, "/supervisor/state", STREAM_QOS)
        self.fault_pub = self.create_publisher(ActuatorFault, "/faults", EVENT_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", STREAM_QOS)
        self.progress_pub = self.create_publisher(Header, "/supervisor/progress", STREAM_QOS)
        self._next_progress = -math.inf
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._polled = []
        if p["stream_intake"] == "poll":
            self._polled = [
                (polled_subscription(self, JointState, "/joint_states", STREAM_QOS),
                 self.on_state),
                (polled_subscription(self, JointState, "/effort_command", STREAM_QOS),
                 self.on_effort_command)]
            self.create_timer(p["stream_poll_period"], self.on_poll_timer, clock=self._steady)
        else:
            subscribe_with_info(self, JointState, "/joint_states", self.on_state, STREAM_QOS)
            subscribe_with_info(self, JointState, "/effort_command", self.on_effort_command,
                                STREAM_QOS)
        self.create_subscription(ControllerStatus, "/controller/status", self.on_status,
                                 STREAM_QOS)
        self.create_subscription(Header, "/sim/reset_event", self.on_reset_event, EVENT_QOS)
        self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics,
                                 DIAGNOSTICS_IN_QOS)
        self.create_service(Trigger, "/supervisor/clear_faults", self.on_clear_faults)
        self._servers = [
            ActionServer(self, Regulate, "/regulate", execute_callback=self.execute_regulate,
                         goal_callback=self.on_goal_request, cancel_callback=self.on_cancel),
            ActionServer(self, TrackTrajectory, "/track", execute_callback=self.execute_track,
                         goal_callback=self.on_goal_request, cancel_callback=self.on_cancel),
        ]
        self._last_state_steady = None
        self._last_status_steady = None
        self._last_command_time = -math.inf
        self._last_command_steady = -math.inf
        self._time = 0.0
        self._q = None
        self._qdot = None
        self._index = None
        self._active = None          # (goal_handle, future, result_type)
        self._status_seen = None     # last ControllerStatus
        self._health_ok = True
        self._last_health = math.inf
        self._last_diag = -math.inf
        self._first_state_time = None
        self._reset_count_seen = 0
        self._restarts_since_event = []   # sim times the state was found set, since the
        self._overrun_text = ""           # last /sim/reset_event
        # A reset announced before its states came: goals wait for the new start (or for
        # the deadline, steady s: a reset too small to be seen in the states).
        self._new_start: Future | None = None
        self._new_start_deadline = -math.inf
        self.create_timer(1.0 / p["state_publish_rate"], self.on_publish_timer,
                          clock=self._steady)
        self.create_timer(0.02, self.on_health_timer, clock=self._steady)
        self.get_logger().info(
            f"supervisor_node is up: robot '{robot.name}', fault detection "
            f"{'on' if self.faults else 'off'}")

    # ------------------------------------------------------------ helpers
    def _steady_now(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _robot_order(self, names, values):
        names = list(names)
        if self._index is None or self._index[0] != names:
            if sorted(names) != sorted(self.robot.joint_names):
                raise ValueError(f"joints {names} are not the robot's")
            self._index = (names, np.array([names.index(n) for n in self.robot.joint_names]))
        return np.asarray(values, dtype=float)[self._index[1]]

    def _apply(self, actions) -> None:
        for action in actions:
            if action.kind == "command":
                self._send(action.request)
            elif action.kind == "finish":
                self._finish(action.success, action.message)
            elif action.kind == "log":
                # One call site per severity (rclpy refuses a change at one call site).
                if action.level == "error":
                    self.get_logger().error(action.message)
                elif action.level == "warn":
                    self.get_logger().warn(action.message)
                else:
                    self.get_logger().info(action.message)

    def _send(self, request) -> None:
        msg = ControllerCommand(sequence=request.sequence, law=request.law,
                                joint_names=list(self.robot.joint_names) if request.goal else [],
                                goal_position=list(request.goal), duration=request.duration,
                                compensator_start=list(request.compensator_start),
                                compensator_end=list(request.compensator_end),
                                passive_joints=list(request.passive_joints),
                                plan_start=list(request.plan_start))
        msg.header.stamp = to_time(self._time)
        self.command_pub.publish(msg)
        if self.faults is not None:
            self.faults.law_switched(self._time)
        self.get_logger().info(f"controller command #{request.sequence}: {request.law}"
                               + (f" to {np.round(request.goal, 6).tolist()}" if request.goal
                                  else ""))

    def _finish(self, success: bool, message: str) -> None:
        if self._active is None:
            return
        handle, future, result_type = self._active
        self._active = None
        result = result_type.Result(success=success, message=message)
        if self._q is not None:
            result.final_position = self._q.tolist()
            errors = self.machine.errors
            if errors is not None:
                result.final_position_error = errors.position.tolist()
        result.failed_joints = list(self.machine.failed)
        result.elapsed = self._time - self._accepted_at
        if hasattr(result, "iterations"):
            result.iterations = int(self.machine.iteration)
        if hasattr(result, "max_output_error"):
            result.max_output_error = float(self._max_output_error)
        if not future.done():
            future.set_result((success, result))

    # ------------------------------------------------------------ streams
    def on_poll_timer(self) -> None:
        """stream_intake=poll: the states and commands that arrived, in reception order."""
        take_in_reception_order(self._polled)

    def close(self) -> None:
        for subscription, _ in self._polled:  # not the node's: it would not destroy them
            subscription.destroy()
        self._polled = []

    def on_state(self, msg: JointState, info) -> None:
        # (two parameters: rclpy then passes the MessageInfo, whose DDS receive time pairs
        # states with commands in realtime)
        self._last_state_steady = self._steady_now()
        try:
            q = self._robot_order(msg.name, msg.position)
            qdot = self._robot_order(msg.name, msg.velocity)
        except (ValueError, IndexError):
            return
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qdot))):
            return
        t = to_seconds(msg.header.stamp)
        self._time, self._q, self._qdot = t, q, qdot
        if self._first_state_time is None:
            self._first_state_time = t
        jump = self.jumps.check(t, q, qdot)
        if jump is not None:
            self._state_was_set(f"the robot's state was reset: {jump}")
            self._new_start_seen()
        if self.faults is not None:
            for report in self.faults.on_state(t, q, qdot, _arrival(info)):
                self.get_logger().error(f"FAULT: {report.message()}")
            group = self.faults.ready_group(t)
            if group:
                # One event: the law that takes over is the one for all of them together.
                self._apply(self.machine.on_fault([r.joint_name for r in group], t))
                for report in group:
                    self._publish_fault(report, self.machine.active_law)
        self._apply(self.machine.on_state(t, q, qdot))
        if t >= self._next_progress:
            # Tell a lockstep simulator how far the supervisor is (it waits if we lag).
            self._next_progress = t + self.params["progress_period"]
            progress = Header()
            progress.stamp = msg.header.stamp
            self.progress_pub.publish(progress)

    def _state_was_set(self, why: str, since: float | None = None) -> None:
        """The state at ``self._time`` was set (/sim/reset), not reached: the observer and
        the sim-time bookkeeping start again there, a running goal ends."""
        t = self._time
        self._next_progress = -math.inf   # tell a lockstep simulator at once
        self._last_command_time = min(self._last_command_time, t)
        if self.faults is not None:
            self.faults.restart(t, self._q, self._qdot,
                                settle=self.params["reset_detection.settle"], since=since)
        self._restarts_since_event.append(t)
        self.get_logger().warn(f"{why}; fault observer restarted at t = {t:.6f} s")
        self._apply(self.machine.on_reset(t, why))

    def on_reset_event(self, msg: Header) -> None:
        """/sim/reset_event: stamp = sim time of the new state, frame_id = reset count."""
        try:
            count = int(msg.frame_id)
        except ValueError:
            return
        t_reset = to_seconds(msg.stamp)
        first = self._reset_count_seen == 0
        if count <= self._reset_count_seen:
            return
        self._reset_count_seen = count
        settle = self.params["reset_detection.settle"]
        seen = any(t_reset - 1e-9 <= t <= t_reset + settle for t in self._restarts_since_event)
        self._restarts_since_event = []
        if self._q is None or seen:
            return
        if first and t_reset < self._first_state_time:
            return  # (transient local) a reset from before this node took any state
        self._state_was_set(f"the robot's state was reset (/sim/reset #{count} at t = "
                            f"{t_reset:.3f} s)", since=t_reset)
        # The states of the new start may still be on their way (another topic): a goal
        # sent now would start from the old state and be aborted by the jump.
        if self._new_start is None or self._new_start.done():
            self._new_start = Future()
        self._new_start_deadline = self._steady_now() + 0.5

    def _new_start_seen(self) -> None:
        if self._new_start is not None and not self._new_start.done():
            self._new_start.set_result(True)

    def on_clear_faults(self, request, response):
        """/supervisor/clear_faults: the user repaired the actuators."""
        if self._active is not None:
            response.success = False
            response.message = ("refused: a goal is running; cancel it or let it end, then "
                                "clear the faults with the robot at rest")
            return response
        failed = list(self.machine.failed)
        self._apply(self.machine.clear_faults(self._time))
        restarted = ""
        if self.faults is not None:
            if self._q is not None:
                self.faults.restart(self._time, self._q, self._qdot,
                                    settle=self.params["reset_detection.settle"],
                                    forget_reports=True)
            else:
                self.faults.monitor.detector.reset()
            restarted = "; fault observer restarted"
        response.success = True
        response.message = ((f"cleared the actuator faults of {failed}: the robot is "
                             f"{describe(self.robot)} again" if failed
                             else "no actuator fault to clear") + restarted)
        self._last_diag = -math.inf
        return response

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = self._steady_now()
        for status in msg.status:
            if watched_node(status.name):
                self.overrun.on_status(status.name, status.message,
                                       {kv.key: kv.value for kv in status.values}, now)
        self._check_overrun(now)

    def _check_overrun(self, now: float) -> None:
        text = "; ".join(self.overrun.overruns(now))
        abort = self.params["realtime_overrun_policy"] == "abort"
        if text and abort and self._active is not None:
            self._apply(self.machine.cancel(self._time, f"{text}; goal aborted"))
        if text == self._overrun_text:
            return
        self._overrun_text = text
        self._last_diag = -math.inf   # say so now
        if text and abort:
            self.get_logger().error(f"{text}: goals are refused until it keeps its period")
        elif text:
            self.get_logger().warn(f"{text} (realtime_overrun_policy warn: goals go on)")
        else:
            self.get_logger().info("realtime periods kept again")

    def on_effort_command(self, msg: JointState, info) -> None:
        stamp = to_seconds(msg.header.stamp)
        # (a command time ahead of the states is from before a reset of the sim time)
        if stamp > self._last_command_time or self._last_command_time > self._time + 1.0:
            self._last_command_time = stamp
        self._last_command_steady = self._steady_now()
        if self.faults is None:
            return
        effort = np.zeros(self.robot.n)
        for name, value in zip(msg.name, msg.effort):
            if name in self.robot.joint_names:
                effort[self.robot.joint_names.index(name)] = value
        self.faults.on_command(to_seconds(msg.header.stamp), effort, time.monotonic(),
                               _arrival(info))

    def on_status(self, msg: ControllerStatus) -> None:
        self._last_status_steady = self._steady_now()
        self._status_seen = msg
        self.machine.on_controller_status(msg.law, msg.phase, msg.iteration, msg.goal_reached,
                                          to_seconds(msg.header.stamp))
        error = self._output_error(msg)
        if error is not None and self._active is not None:
            self._max_output_error = max(self._max_output_error, float(np.hypot(*error)))

    def _output_error(self, status):
        """z_d - z of the flat outputs (CP4 of the XYRR robot, eq. 12), m; for other robots
        the error of the first two joints. None without a reference."""
        ref = np.asarray(status.reference_position, dtype=float)
        q = np.asarray(status.feedback_position, dtype=float)
        if ref.shape != (self.robot.n,) or q.shape != ref.shape or not np.all(np.isfinite(ref)):
            return None
        if self.robot.structure == "xyrr":
            z = cp4(self.robot, np.vstack([ref, q]))
            return z[0] - z[1]
        return (ref - q)[:2]

    def _publish_fault(self, report, new_law: str) -> None:
        msg = ActuatorFault(joint_name=report.joint_name, kind=KIND_CODES[report.kind],
                            onset_time=report.onset_time, detection_time=report.detection_time,
                            residual=report.residual, threshold=report.threshold,
                            delivered_fraction=(report.delivered_fraction
                                                if math.isfinite(report.delivered_fraction)
                                                else 0.0),
                            new_law=new_law, message=report.message())
        msg.header.stamp = to_time(report.isolation_time)
        self.fault_pub.publish(msg)

    # ------------------------------------------------------------ actions
    def on_goal_request(self, goal_request) -> GoalResponse:
        # Every goal is accepted so that a bad one can be answered with a message that
        # names the field (a rejected goal carries no result).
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
        p = self.params
        defaults = goal_defaults(p)
        if self._new_start is not None and not self._new_start.done():
            await self._new_start
        try:
            if self._q is None:
                raise LawError("goal", "no /joint_states received yet: the robot's state is "
                                       "unknown")
            if self.machine.phase == FAULT and not self._health_ok:
                raise LawError("goal", f"the stack is not healthy: {self.machine.message}")
            if self._overrun_text and p["realtime_overrun_policy"] == "abort":
                raise LawError("goal", f"{self._overrun_text}; goal refused")
            goal = validate_goal(self.robot, self.machine.effective, kind, now=self._time,
                                 defaults=defaults, q_now=self._q, **fields)
        except LawError as error:
            goal_handle.abort()
            self.get_logger().warn(f"/{kind} goal refused: {error}")
            return action_type.Result(success=False, message=str(error))
        if self._active is not None:
            self._finish(False, f"preempted by a new {kind} goal")
        future = Future()
        self._active = (goal_handle, future, action_type)
        self._accepted_at = self._time
        self._max_output_error = 0.0
        actions = self.machine.start_goal(goal, self._time)
        self._apply(actions)
        success, result = await future
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif success:
            goal_handle.succeed()
            self.machine.after_done()
        else:
            goal_handle.abort()
        return result

    # ------------------------------------------------------------ timers
    def on_publish_timer(self) -> None:
        m = self.machine
        if self._active is not None:
            handle = self._active[0]
            if handle.is_cancel_requested:
                self._apply(m.cancel(self._time, "goal canceled: holding"))
            else:
                self._publish_feedback(handle)
        msg = SupervisorState(phase=m.phase, active_law=m.active_law,
                              goal_kind=m.goal.kind if m.goal is not None else "",
                              iteration=int(m.iteration), joint_names=list(self.robot.joint_names),
                              passive_joints=m.passive_joints, failed_joints=list(m.failed),
                              joint_states_ok=self._states_ok(), controller_ok=self._controller_ok(),
                              message=m.message)
        msg.header.stamp = to_time(self._time)
        if m.goal is not None:
            msg.goal_position = list(m.goal.position)
        if m.errors is not None:
            msg.position_error = m.errors.position.tolist()
            msg.velocity_error = m.errors.velocity.tolist()
            msg.error_norm = m.errors.norm
        if self.faults is not None:
            msg.residuals = self.faults.monitor.residual.tolist()
            msg.residual_thresholds = self.faults.monitor.thresholds.tolist()
        self.state_pub.publish(msg)

    def _publish_feedback(self, handle) -> None:
        m = self.machine
        action_type = self._active[2]
        feedback = action_type.Feedback()
        feedback.phase = m.phase
        if hasattr(feedback, "active_law"):
            feedback.active_law = m.active_law
            feedback.iteration = int(m.iteration)
            if m.errors is not None:
                feedback.position_error = m.errors.position.tolist()
        else:
            feedback.time_from_start = self._time - self._accepted_at
            status = self._status_seen
            error = None if status is None else self._output_error(status)
            if error is not None:
                feedback.output_error = [float(v) for v in error]
                feedback.error_norm = float(np.hypot(*error))
            handle.publish_feedback(feedback)
            return
        if m.errors is not None:
            feedback.error_norm = m.errors.norm
        handle.publish_feedback(feedback)

    def _states_ok(self) -> bool:
        age = None if self._last_state_steady is None else \
            self._steady_now() - self._last_state_steady
        return age is not None and age <= self.params["state_timeout"]

    def _controller_ok(self) -> bool:
        if self._last_status_steady is None:
            return False
        if self._steady_now() - self._last_status_steady > \
                self.params["controller_steady_timeout"]:
            return False
        # Sim time went on without commands, and none came for a while: the controller is
        # not commanding. (Either alone is not enough: a lockstep loop that waits stops both
        # sim time and commands; a busy supervisor may see states before their commands.)
        return not (self._time - self._last_command_time > self.params["controller_timeout"]
                    and self._steady_now() - self._last_command_steady > 0.25)

    def on_health_timer(self) -> None:
        now = self._steady_now()
        if now > self._new_start_deadline:
            self._new_start_seen()
        late = now - self._last_health > 0.1
        self._last_health = now
        if late:
            # This node was busy (a trial plan): the messages that came meanwhile are still
            # queued; judge their absence only once they had a chance to be taken.
            return
        started = self._last_state_steady is not None
        states_ok = self._states_ok() or not started
        controller_ok = self._controller_ok() or self._last_status_steady is None
        healthy = states_ok and controller_ok
        if healthy != self._health_ok:
            self._health_ok = healthy
            if not healthy:
                self._apply(self.machine.on_health(states_ok, controller_ok, self._time))
            else:
                self.get_logger().info("joint states and controller status arrive again")
        now = self._steady_now()
        self._check_overrun(now)   # (a report not repeated expires)
        overrun = self._overrun_text
        if now - self._last_diag < 1.0 and healthy and not overrun:
            return
        if now - self._last_diag < 0.2:
            return
        self._last_diag = now
        behind = "; ".join(self.overrun.behind(now))
        if not healthy:
            level, message = ERROR, self.machine.message
        elif overrun and self.params["realtime_overrun_policy"] == "abort":
            level, message = ERROR, f"{overrun}: goals refused"
        elif overrun:
            level, message = WARN, overrun
        elif self.machine.failed:
            level, message = WARN, f"running without the actuators of {self.machine.failed}"
        elif behind:
            level, message = WARN, behind
        else:
            level, message = OK, f"phase {self.machine.phase}"
        values = {"phase": self.machine.phase, "active_law": self.machine.active_law,
                  "joint_states_ok": states_ok, "controller_ok": controller_ok,
                  "failed_joints": ",".join(self.machine.failed),
                  "fdi_samples": self.faults.samples if self.faults else 0,
                  "fdi_paused_samples": self.faults.paused_samples if self.faults else 0,
                  "fdi_state_gaps": self.faults.gaps if self.faults else 0,
                  "fdi_restarts": self.faults.restarts if self.faults else 0,
                  "state_resets_seen": self.jumps.jumps, "sim_reset_count": self._reset_count_seen,
                  "realtime_overrun": overrun, "realtime_behind": behind}
        self.diag_pub.publish(diagnostic_array(to_time(self._time), "uam_control: supervisor_node",
                                               self.robot.name, level, message, values))


def main(args=None):
    sys.exit(run_node(SupervisorNode, args))


if __name__ == "__main__":
    main()
