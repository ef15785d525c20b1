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
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from uam_common.parameters import ParameterError
from uam_common.robot_spec import load_robot
from uam_common.ros.diagnostics import diagnostic_array
from uam_common.ros.message_info import subscribe_with_info
from uam_common.ros.node_main import StartupError, run_node
from uam_common.ros.parameters import declare_parameters
from uam_common.ros.polled_subscription import polled_subscription, take_in_reception_order
from uam_common.ros.stamps import to_seconds, to_time
from uam_common.settings import settings_from
from uam_control.supervisor.fault_reaction import FaultReaction
from uam_control.supervisor.goal_server import GoalServer, LatestState
from uam_control.kernels import compile_all, kernels_ready_note
from uam_control.supervisor.law_selection import describe, warm_up
from uam_control.supervisor.goal_settings import GoalSettings, RegulateSettings
from uam_control.supervisor.phase_machine import Phase, PhaseMachine
from uam_control.supervisor.realtime_watch import OverrunWatch, watched_node
from uam_control.supervisor.supervisor_diagnostics import StreamHealth, diagnostic_status
from uam_control.supervisor.supervisor_parameters import SUPERVISOR_PARAMETERS, goal_defaults
from uam_msgs.msg import ActuatorFault, ControllerCommand, ControllerStatus, SupervisorState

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


#: s (steady) a goal waits for the states of a reset's new start: after a reset in place
#: (which need not show in the states), and after one that set the sim time back.
NEW_START_WAIT = 0.5
NEW_START_WAIT_TIME_BACK = 10.0


class SupervisorNode(Node):
    #: Steady s between two runs of its 50 Hz timers beyond which this node was stalled.
    STALL = 0.1
    TIMER_PERIOD = 0.02

    def __init__(self):
        super().__init__("supervisor_node")
        p = declare_parameters(self, SUPERVISOR_PARAMETERS)
        try:
            robot = load_robot(p["robot"])
            self.machine = PhaseMachine(
                robot, settings_from(GoalSettings, p, "goal.", validate=False),
                settings_from(RegulateSettings, p, validate=False))
            self.reaction = FaultReaction.from_parameters(robot, self.machine, p)
            self.overrun = OverrunWatch(p["overrun_report_timeout"])
            # the Table I analyses of every robot a fault can leave, before the loop runs
            warm_up(robot)
            # the observer's and detector's kernels too (from numba's cache: ~0.5 s)
            self.kernel_compile_time = compile_all()
        except (ParameterError, ValueError) as error:
            raise StartupError(self.get_name(), str(error)) from error
        self.robot = robot
        self.params = p
        self.latest = LatestState()
        self.health = StreamHealth(p["state_timeout"], p["controller_timeout"],
                                   p["controller_steady_timeout"])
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
        self.goals = GoalServer(self, self.machine, self.latest, goal_defaults(p), self._apply,
                                self._goal_refusal)
        self._index = None
        self._status_seen = None     # last ControllerStatus
        self._health_ok = True
        self._last_run = math.inf    # steady s a timer of this node last ran
        self._last_stall_log = -math.inf
        self._stall = (-math.inf, 0.0)    # (steady s it ended, how long, s)
        self._last_diag = -math.inf
        self._overrun_text = ""
        self.create_timer(1.0 / p["state_publish_rate"], self.on_publish_timer,
                          clock=self._steady)
        self.create_timer(self.TIMER_PERIOD, self.on_health_timer, clock=self._steady)
        self.get_logger().info(kernels_ready_note(self.kernel_compile_time))
        self.get_logger().info(
            f"supervisor_node is up: robot '{robot.name}', fault detection "
            f"{'on' if self.reaction.supervision else 'off'}")

    # ------------------------------------------------------------ helpers
    def _recent_stall(self, now: float) -> float:
        """The longest stall of this node that ended within the last 5 steady s (s; 0
        if none): said on /diagnostics (``stalled_s``) so that a run can tell a loaded
        machine from a broken stack."""
        ended, length = self._stall
        return length if now - ended <= 5.0 else 0.0

    def _ran(self, now: float) -> bool:
        """A timer runs at steady ``now``; True if this node had stalled before it."""
        stalled = now - self._last_run
        self._last_run = now
        if stalled <= self.STALL:
            return False
        # This node did not run (a trial plan, a busy machine): the messages that came
        # meanwhile are still queued; that time is not counted in their silence.
        self.health.stalled(stalled - self.TIMER_PERIOD)
        self._stall = (now, max(stalled, self._recent_stall(now)))
        if now - self._last_stall_log > 5.0:
            self._last_stall_log = now
            self.get_logger().warn(
                f"supervisor_node did not run for {stalled:.2f} s (steady): that time is "
                "not counted in the streams' silence (their messages are queued)")
        return True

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
                self.goals.finish(action.success, action.message)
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
                                plan_start=list(request.plan_start),
                                derated_joints=list(request.derated_joints),
                                delivered_fractions=list(request.delivered_fractions))
        t = self.latest.time
        msg.header.stamp = to_time(t)
        self.command_pub.publish(msg)
        self.reaction.law_switched(t)
        self.get_logger().info(f"controller command #{request.sequence}: {request.law}"
                               + (f" to {np.round(request.goal, 6).tolist()}" if request.goal
                                  else ""))

    def _goal_refusal(self) -> str | None:
        """Why no goal may start now (None: one may)."""
        if self.latest.q is None:
            return "no /joint_states received yet: the robot's state is unknown"
        if self.machine.phase == Phase.FAULT and not self._health_ok:
            return f"the stack is not healthy: {self.machine.message}"
        if self._overrun_text and self.params["realtime_overrun_policy"] == "abort":
            return f"{self._overrun_text}; goal refused"
        return None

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
        self.health.saw_state(self._steady_now())
        try:
            q = self._robot_order(msg.name, msg.position)
            qdot = self._robot_order(msg.name, msg.velocity)
        except (ValueError, IndexError):
            return
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qdot))):
            return
        t = to_seconds(msg.header.stamp)
        self.latest.time, self.latest.q, self.latest.qdot = t, q, qdot
        jump = self.reaction.state_jump(t, q, qdot)
        if jump is not None:
            self._state_was_set(f"the robot's state was reset: {jump}")
            self.goals.new_start_seen()
        actions, faults = self.reaction.on_state(t, q, qdot, _arrival(info))
        self._apply(actions)
        for report, new_law in faults:
            self._publish_fault(report, new_law)
        self._apply(self.machine.on_state(t, q, qdot))
        if t >= self._next_progress:
            # Tell a lockstep simulator how far the supervisor is (it waits if we lag).
            self._next_progress = t + self.params["progress_period"]
            progress = Header()
            progress.stamp = msg.header.stamp
            self.progress_pub.publish(progress)

    def _state_was_set(self, why: str, since: float | None = None) -> None:
        """The latest state was set (/sim/reset), not reached: the observer and the
        sim-time bookkeeping start again there, a running goal ends."""
        latest = self.latest
        self._next_progress = -math.inf   # tell a lockstep simulator at once
        self.health.time_was_set(latest.time)
        self._apply(self.reaction.state_was_set(latest.time, latest.q, latest.qdot, why, since))

    def on_reset_event(self, msg: Header) -> None:
        """/sim/reset_event: stamp = sim time of the new state, frame_id = reset count."""
        try:
            count = int(msg.frame_id)
        except ValueError:
            return
        t_reset = to_seconds(msg.stamp)
        if not self.reaction.reset_event(count, t_reset, self.latest.q is not None):
            return
        # States of the old start may still be queued (a loaded machine): a goal waits
        # for the new start's. When the sim time went back, the new start shows for sure
        # (as a time that goes back), so the wait can be long; otherwise it may not show.
        went_back = self.latest.q is not None and \
            self.latest.time > t_reset + self.reaction.reset.settle
        self._state_was_set(f"the robot's state was reset (/sim/reset #{count} at t = "
                            f"{t_reset:.3f} s)", since=t_reset)
        self.goals.hold_until_new_start(
            self._steady_now() + (NEW_START_WAIT_TIME_BACK if went_back else NEW_START_WAIT))

    def on_clear_faults(self, request, response):
        """/supervisor/clear_faults: the user repaired the actuators."""
        if self.goals.active:
            response.success = False
            response.message = ("refused: a goal is running; cancel it or let it end, then "
                                "clear the faults with the robot at rest")
            return response
        failed = list(self.machine.failed)
        latest = self.latest
        self._apply(self.machine.clear_faults(latest.time))
        restarted = self.reaction.clear_faults(latest.time, latest.q, latest.qdot)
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
        supervision = self.reaction.supervision
        if supervision is not None and self.overrun.lockstep is not None and \
                supervision.pair_exactly(self.overrun.lockstep):
            self.get_logger().info(
                "the simulator runs in "
                + ("lockstep: states and commands are paired exactly" if supervision.exact
                   else "realtime: states and commands are paired as fault_detection.* say"))
        self._check_overrun(now)

    def _check_overrun(self, now: float) -> None:
        text = "; ".join(self.overrun.overruns(now))
        abort = self.params["realtime_overrun_policy"] == "abort"
        if text and abort and self.goals.active:
            self._apply(self.machine.cancel(self.latest.time, f"{text}; goal aborted"))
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
        self.health.on_command(stamp, self.latest.time, self._steady_now())
        if self.reaction.supervision is None:
            return
        effort = np.zeros(self.robot.n)
        for name, value in zip(msg.name, msg.effort):
            if name in self.robot.joint_names:
                effort[self.robot.joint_names.index(name)] = value
        self.reaction.on_command(stamp, effort, time.monotonic(), _arrival(info))

    def on_status(self, msg: ControllerStatus) -> None:
        self.health.saw_status(self._steady_now())
        self._status_seen = msg
        self._apply(self.machine.on_controller_status(
            msg.law, msg.phase, msg.iteration, msg.goal_reached, to_seconds(msg.header.stamp),
            msg.command_sequence, msg.note))
        self.goals.on_status(msg)

    def _publish_fault(self, report, new_law: str) -> None:
        msg = ActuatorFault(joint_name=report.joint_name, kind=KIND_CODES[report.kind],
                            onset_time=report.onset_time, detection_time=report.detection_time,
                            residual=report.residual, threshold=report.threshold,
                            delivered_fraction=(report.delivered_fraction
                                                if math.isfinite(report.delivered_fraction)
                                                else 0.0),
                            stuck_effort=float(report.stuck_effort),
                            new_law=new_law, message=report.message())
        msg.header.stamp = to_time(report.isolation_time)
        self.fault_pub.publish(msg)

    # ------------------------------------------------------------ timers
    def on_publish_timer(self) -> None:
        m = self.machine
        self.goals.on_publish_tick(self._status_seen)
        now = self._steady_now()
        self._ran(now)
        msg = SupervisorState(phase=m.phase.value, active_law=m.active_law,
                              goal_kind=m.goal.kind if m.goal is not None else "",
                              iteration=int(m.iteration), joint_names=list(self.robot.joint_names),
                              passive_joints=m.passive_joints, failed_joints=list(m.failed),
                              joint_states_ok=self.health.states_ok(now),
                              controller_ok=self.health.controller_ok(now, self.latest.time),
                              message=m.message)
        msg.header.stamp = to_time(self.latest.time)
        if m.goal is not None:
            msg.goal_position = list(m.goal.position)
        if m.errors is not None:
            msg.position_error = m.errors.position.tolist()
            msg.velocity_error = m.errors.velocity.tolist()
            msg.error_norm = m.errors.norm
        residuals = self.reaction.residuals
        if residuals is not None:
            msg.residuals, msg.residual_thresholds = residuals
        self.state_pub.publish(msg)

    def on_health_timer(self) -> None:
        now = self._steady_now()
        self.goals.on_health_tick(now)
        if self._ran(now):
            return
        states_ok, controller_ok = self.health.judged(now, self.latest.time)
        healthy = states_ok and controller_ok
        if healthy != self._health_ok:
            self._health_ok = healthy
            if not healthy:
                self._apply(self.machine.on_health(states_ok, controller_ok, self.latest.time))
            else:
                self.get_logger().info("joint states and controller status arrive again")
        now = self._steady_now()
        self._check_overrun(now)   # (a report not repeated expires)
        overrun = self._overrun_text
        stalled = self._recent_stall(now)
        if now - self._last_diag < 1.0 and healthy and not overrun and not stalled:
            return
        if now - self._last_diag < 0.2:
            return
        self._last_diag = now
        behind = "; ".join(self.overrun.behind(now))
        if stalled:
            behind = "; ".join(filter(None, [
                behind, f"supervisor_node did not run for {stalled:.2f} s"]))
        level, message = diagnostic_status(
            self.machine, healthy, overrun, behind,
            abort_on_overrun=self.params["realtime_overrun_policy"] == "abort")
        m = self.machine
        values = {"phase": m.phase.value, "active_law": m.active_law,
                  "joint_states_ok": states_ok, "controller_ok": controller_ok,
                  "failed_joints": ",".join(m.failed), **self.reaction.diagnostic_values(),
                  "realtime_overrun": overrun, "realtime_behind": behind,
                  "stalled_s": f"{stalled:.3f}",
                  "kernel_compile_time_s": self.kernel_compile_time}
        self.diag_pub.publish(diagnostic_array(to_time(self.latest.time),
                                               "uam_control: supervisor_node",
                                               self.robot.name, level, message, values))


def main(args=None):
    sys.exit(run_node(SupervisorNode, args))


if __name__ == "__main__":
    main()
