"""controller_node: runs the active control law at a fixed rate.

Every ``/joint_states`` message is answered with one ``/effort_command``
stamped like the state (one command per state, as the lockstep simulator
needs); the law itself runs at ``control_rate`` in sim time
(:class:`uam_control.controller.controller_core.ControllerCore`). Which law runs comes
from ``/controller/command`` (the supervisor) or, when started alone, from the
parameters ``law``, ``goal_position``, ``duration``. Publishes
``/controller/status`` (reference / feedback / error / output, compute time,
missed deadlines), ``/planned_trajectory`` (DFL plans) and ``/diagnostics``.
If ``/joint_states`` stop for ``state_timeout`` (steady clock), the controller
has nothing to answer: it says so on ``/diagnostics`` and the simulator's
watchdog brakes the robot.
"""

from __future__ import annotations

import functools
import math
import sys
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from uam_control.controller.controller_core import ControllerCore
from uam_control.estimation.model_calibration import calibration_summary
from uam_control.controller.controller_parameters import (CONTROLLER_PARAMETERS,
                                                         model_calibration_from)
from uam_control.kernels import compile_all, kernels_ready_note
from uam_control.laws.registry import make_law, prepare_laws
from uam_control.laws.settings import law_settings_from
from uam_control.laws.law_request import LawError, LawRequest, goal_in_robot_order
from uam_msgs.msg import ControllerCommand, ControllerStatus
from uam_common.ros.node_main import StartupError, run_node
from uam_common.parameters import ParameterError
from uam_common.realtime_priority import RealtimeThread, ensure_normal_scheduler, log_realtime
from uam_common.realtime_rate import BEHIND, OVERRUN, RateMonitor, StampGaps, log_rate_change
from uam_common.robot_spec import load_robot
from uam_common.ros.diagnostics import ERROR, OK, WARN, diagnostic_array
from uam_common.ros.parameters import declare_parameters
from uam_common.ros.stamps import to_seconds, to_time

# A reliable KEEP_LAST writer drops what a slow reader (the supervisor, the recorder)
# has not acknowledged once its history is full: 1000 = 1 s of commands at 1 kHz.
# Depth 1: a control loop wants the newest state, never a queue of old ones (a backlog
# would be answered with commands that are stale on arrival).
STATE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
COMMAND_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
STATUS_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class ControllerNode(Node):
    #: Steady s between two runs of the state watchdog.
    WATCHDOG_PERIOD = 0.01

    def __init__(self, in_process: bool = False):
        """``in_process``: a simulator in this process asks for every command
        (:meth:`answer_in_process`, ``control_loop``): no ``/joint_states`` subscription."""
        super().__init__("controller_node")
        p = declare_parameters(self, CONTROLLER_PARAMETERS)
        try:
            robot = load_robot(p["robot"])
        except ParameterError as error:
            raise StartupError(self.get_name(), str(error)) from error
        self.robot = robot
        self.params = p
        period = 1.0 / p["control_rate"]
        settings = law_settings_from(p, validate=False)
        for prepared in prepare_laws(robot, settings):
            self.get_logger().info(f"prepared: {prepared}")
        # Every compiled kernel before the loop (from numba's cache: ~0.5 s), none in it.
        self.kernel_compile_time = compile_all()
        self.get_logger().info(kernels_ready_note(self.kernel_compile_time))
        factory = functools.partial(self._build_law, settings=settings, control_period=period)
        self.core = ControllerCore(robot, p["control_rate"], factory,
                                   brake_damping=p["brake.damping"],
                                   position_filter_bandwidth=p["position_filter_bandwidth"],
                                   # in one process with the simulator a build on its
                                   # loop thread would stop the simulation meanwhile
                                   build_in_background=p["build_laws_in_background"]
                                   or in_process,
                                   calibration=model_calibration_from(p, robot))
        if p["build_laws_in_background"] or in_process:
            # The builder thread and the executor share the GIL: switch often so that a
            # state is answered within a fraction of a period while a plan is searched.
            sys.setswitchinterval(2e-4)
        try:
            goal = tuple(p["goal_position"])
            if goal:
                goal = goal_in_robot_order(robot, [], goal)
            self.core.request_law(LawRequest(p["law"], goal, p["duration"],
                                             passive_joints=tuple(p["passive_joints"])))
        except LawError as error:
            raise StartupError(self.get_name(), f"parameter '{error.field}' "
                                                f"({error})") from error
        self.effort_pub = self.create_publisher(JointState, "/effort_command", COMMAND_QOS)
        self.status_pub = self.create_publisher(ControllerStatus, "/controller/status",
                                                STATUS_QOS)
        self.plan_pub = self.create_publisher(JointTrajectory, "/planned_trajectory",
                                              LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", STATUS_QOS)
        if not in_process:
            self.create_subscription(JointState, "/joint_states", self.on_state, STATE_QOS)
        self.create_subscription(ControllerCommand, "/controller/command", self.on_command,
                                 LATCHED_QOS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_state_steady = None
        self._bad_states = 0
        self._last_bad_state = ""
        self._sequence = 0
        self._law_seen = None
        self._evaluated = 0
        self._last_diag = -math.inf
        self._last_watchdog = math.inf
        self._stalled_total = 0.0        # steady s this node was stalled in all, and
        self._stalled_before_state = 0.0  # how much of it before the last state
        self._state_timed_out = False
        self._effort_msg = JointState()
        self._command_robot = None
        self._command_index = []
        self._commanded = not p["wait_for_command"]
        self._index = None  # state name order -> robot order, cached
        # Uncontended in its own process; in control_loop the simulator's loop thread
        # ticks the core while /controller/command arrives on the executor thread.
        self._core_lock = threading.Lock()
        self.create_timer(self.WATCHDOG_PERIOD, self.on_watchdog_timer, clock=self._steady)
        try:
            self._rate = RateMonitor(None, p["realtime_window"], p["realtime_warn_ratio"],
                                     p["realtime_error_ratio"])
        except ValueError as error:
            raise StartupError(self.get_name(), str(error)) from error
        self._gaps = StampGaps()
        self._rate_state = "ok"
        # The thread that answers the states is the control thread: this one (the
        # executor's) when the controller runs alone; the simulator's loop thread in
        # control_loop, which is under sim_node's realtime_priority.
        self._realtime = RealtimeThread(0 if in_process else p["realtime_priority"],
                                        p["realtime_budget"])
        if in_process and p["realtime_priority"]:
            self.get_logger().info("realtime_priority: in control_loop the controller runs "
                                   "on the simulator's loop thread (sim_node's parameter)")
        entered = self._realtime.enter()
        log_realtime(self.get_logger(), entered, self._realtime.state == "refused")
        self.get_logger().info(
            f"controller_node is up: robot '{robot.name}', law '{p['law']}' at "
            f"{p['control_rate']:g} Hz")

    # ------------------------------------------------------------ laws
    def _build_law(self, robot, effective, request, time, q, qdot, settings, control_period):
        if threading.get_native_id() != self._realtime.thread_id:
            ensure_normal_scheduler()   # a builder thread inherited the control thread's
        law = make_law(robot, effective, request, time, q, qdot, settings, control_period)
        self.get_logger().info(f"law '{request.law}' (#{request.sequence}) starts at "
                               f"t = {time:.3f} s")
        # (a law whose own plan object is not the published form says which one is)
        plan = getattr(law, "published_plan", None) or getattr(law, "plan", None)
        if plan is not None:
            # (a plan after a first motion starts later: plan_start_time)
            self._publish_plan(plan, float(getattr(law, "plan_start_time", time)))
        return law

    def _publish_plan(self, plan, start_time: float) -> None:
        """Publish a DFL plan as a JointTrajectory (positions, velocities, efforts)."""
        step = self.params["plan_sample_period"]
        duration = float(plan.duration)
        msg = JointTrajectory(joint_names=list(self.robot.joint_names))
        msg.header.stamp = to_time(start_time)
        count = max(2, int(round(duration / step)) + 1)
        for t in np.linspace(0.0, duration, count):
            t = float(t)
            q, qdot = plan.state(t)[:2]
            point = JointTrajectoryPoint(positions=[float(v) for v in q],
                                         velocities=[float(v) for v in qdot],
                                         effort=[float(v) for v in plan.effort(t)])
            point.time_from_start.sec = int(t)
            point.time_from_start.nanosec = int(round((t - int(t)) * 1e9))
            msg.points.append(point)
        self.plan_pub.publish(msg)

    def on_command(self, msg: ControllerCommand) -> None:
        try:
            goal = ()
            if len(msg.goal_position):
                goal = goal_in_robot_order(self.robot, msg.joint_names, msg.goal_position)
            request = LawRequest(msg.law, goal, float(msg.duration),
                                 tuple(msg.compensator_start), tuple(msg.compensator_end),
                                 tuple(msg.passive_joints), int(msg.sequence),
                                 tuple(msg.plan_start), tuple(msg.derated_joints),
                                 tuple(float(f) for f in msg.delivered_fractions))
            with self._core_lock:
                self.core.request_law(request)
        except LawError as error:
            self.get_logger().error(f"/controller/command #{msg.sequence} refused: {error}")
            self.core.last_note = f"command #{msg.sequence} refused: {error}"
            return
        self._sequence = int(msg.sequence)
        self._commanded = True

    # ------------------------------------------------------------ ticks
    def _robot_order(self, msg: JointState):
        names = list(msg.name)
        if self._index is None or self._index[0] != names:
            if sorted(names) != sorted(self.robot.joint_names):
                raise ValueError(f"name: joints {names} are not the robot's "
                                 f"{list(self.robot.joint_names)}")
            self._index = (names, np.array([names.index(n) for n in self.robot.joint_names]))
        order = self._index[1]
        q = np.asarray(msg.position, dtype=float)
        qdot = np.asarray(msg.velocity, dtype=float)
        if q.shape != (self.robot.n,) or qdot.shape != (self.robot.n,):
            raise ValueError(f"position/velocity: expected {self.robot.n} values")
        if not math.isfinite(float(q.sum() + qdot.sum())):  # one check for NaN and inf
            raise ValueError("position/velocity: not finite")
        return q[order], qdot[order]

    def on_state(self, msg: JointState) -> None:
        self._last_state_steady = time.monotonic()
        self._stalled_before_state = self._stalled_total
        if not self._commanded:
            return
        try:
            q, qdot = self._robot_order(msg)
        except ValueError as error:
            self._bad_states += 1
            self._last_bad_state = str(error)
            self.get_logger().warn(f"ignored /joint_states: {error}", throttle_duration_sec=1.0)
            return
        with self._core_lock:
            self._answer(msg.header.stamp, q, qdot)
        demoted = self._realtime.check()   # (it may pace: outside the lock)
        if demoted is not None:
            log_realtime(self.get_logger(), demoted, True)

    def answer_in_process(self, stamp_msg, q: np.ndarray, qdot: np.ndarray):
        """The command for one state, for a simulator in this process (``control_loop``).

        Called on the simulator's loop thread, right after it published the state
        ``stamp_msg`` (builtin_interfaces/Time); ``q``, ``qdot`` (n,) in robot order, SI.
        Publishes ``/effort_command`` and the status as :meth:`on_state` does.

        Returns
        -------
        sensor_msgs.msg.JointState or None
            The command (names, efforts, stamp = the state's), or None while the
            controller waits for its first ``/controller/command``.
        """
        self._last_state_steady = time.monotonic()
        self._stalled_before_state = self._stalled_total
        if not self._commanded:
            return None
        with self._core_lock:  # /controller/command arrives on the executor thread
            return self._answer(stamp_msg, q, qdot)

    def _answer(self, stamp_msg, q, qdot) -> JointState:
        stamp = to_seconds(stamp_msg)
        self._rate.record(1, self._gaps.expected(stamp))
        switches = len(self.core.switch_log)
        tick = self.core.on_state(stamp, q, qdot)
        for t, law, note in self.core.switch_log[switches:]:
            if note:
                self.get_logger().error(f"t = {t:.3f} s: {note}")
        effective = self.core.effective
        if effective is not self._command_robot:
            self._command_robot = effective
            self._command_index = [int(i) for i in effective.actuated_indices]
            self._effort_msg.name = [self.robot.joint_names[i] for i in self._command_index]
        cmd = self._effort_msg
        cmd.header.stamp = stamp_msg
        effort = tick.effort
        cmd.effort = [float(effort[i]) for i in self._command_index]
        self.effort_pub.publish(cmd)
        if self.core.law_name != self._law_seen:
            self._law_seen = self.core.law_name
            self._evaluated = 0
        if tick.evaluated:
            self._evaluated += 1
            if (self._evaluated - 1) % self.params["status_decimation"] == 0:
                self._publish_status(stamp_msg, q, qdot, tick)
        return cmd

    def _publish_status(self, stamp, q, qdot, tick) -> None:
        out = tick.output
        effective = self.core.effective
        status = ControllerStatus()
        status.header.stamp = stamp
        status.law = self.core.law_name
        status.phase = out.phase
        status.iteration = int(out.iteration)
        status.command_sequence = self.core.request.sequence
        status.joint_names = list(self.robot.joint_names)
        ref_q = np.asarray(out.reference_position, dtype=float)
        ref_v = np.asarray(out.reference_velocity, dtype=float)
        status.reference_position = ref_q.tolist()
        status.reference_velocity = ref_v.tolist()
        status.feedback_position = q.tolist()
        status.feedback_velocity = qdot.tolist()
        status.error_position = (ref_q - q).tolist()
        status.error_velocity = (ref_v - qdot).tolist()
        status.output_effort = tick.effort.tolist()
        status.actuated_joint_names = [self.robot.joint_names[i]
                                       for i in effective.actuated_indices]
        status.output_acceleration = [float(a) for a in np.ravel(out.acceleration)]
        status.saturated = tick.saturated
        status.goal_reached = bool(out.done)
        status.compute_time = tick.compute_time
        status.compute_time_max = self.core.compute_time_max
        status.ticks = self.core.ticks
        status.missed_deadlines = self.core.missed_deadlines
        status.note = self.core.fallback_note or out.note or ""
        self.status_pub.publish(status)

    # ------------------------------------------------------------ health
    def on_watchdog_timer(self) -> None:
        now = time.monotonic()
        stalled = now - self._last_watchdog
        late = stalled > 0.05
        self._last_watchdog = now
        if late:
            # This node was busy (e.g. planning) or starved: its queue holds the states
            # that came meanwhile; that time is not counted in their silence.
            self._stalled_total += stalled - self.WATCHDOG_PERIOD
            return
        age = None if self._last_state_steady is None else now - self._last_state_steady
        timed_out = (age is not None and
                     age - (self._stalled_total - self._stalled_before_state)
                     > self.params["state_timeout"])
        if timed_out != self._state_timed_out:
            self._state_timed_out = timed_out
            if timed_out:
                self.get_logger().error(f"no /joint_states for {age:.3f} s: not commanding "
                                        f"(the simulator's watchdog brakes the robot)")
            else:
                self.get_logger().info("/joint_states again")
        elif now - self._last_diag < self.params["diagnostics_period"]:
            return   # (the rate is judged at this period too: it is a window of ~1 s)
        self._last_diag = now
        rate = self._rate_report()
        self._say_rate(rate)
        if timed_out:
            level, message = ERROR, f"no /joint_states for {age:.3f} s"
        elif age is None:
            level, message = WARN, "waiting for /joint_states"
        elif rate.state == OVERRUN:
            level, message = ERROR, rate.message
        elif rate.state == BEHIND:
            level, message = WARN, rate.message
        elif self._bad_states:
            level, message = WARN, f"running; {self._bad_states} bad states ignored"
        else:
            level, message = OK, f"running {self.core.law_name}"
        core = self.core
        values = {"law": core.law_name, "command_sequence": core.request.sequence,
                  "ticks": core.ticks, "missed_deadlines": core.missed_deadlines,
                  "compute_time_max_s": core.compute_time_max,
                  "kernel_compile_time_s": self.kernel_compile_time,
                  "seconds_since_state": -1.0 if age is None else age,
                  "bad_states": self._bad_states, "last_bad_state": self._last_bad_state,
                  "note": core.last_note,
                  "passive_joints": ",".join(np.asarray(core.effective.joint_names)
                                             [~core.effective.actuated]),
                  "derated_joints": ",".join(f"{n}:{f:g}" for n, f in
                                             zip(core.request.derated_joints,
                                                 core.request.delivered_fractions)),
                  "model_calibration": calibration_summary(core.calibration),
                  **rate.values(), "realtime_scheduler": self._realtime.state,
                  "realtime_cpu_share": self._realtime.measured_share}
        stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(diagnostic_array(stamp, "uam_control: controller_node",
                                               self.robot.name, level, message, values))

    def _rate_report(self):
        """Whether the states are answered as they come; only once they come at all."""
        if self._last_state_steady is None or self._state_timed_out:
            self._rate.restart()   # no states is the state watchdog's business
        return self._rate.report()

    def _say_rate(self, rate) -> None:
        self._rate_state = log_rate_change(self.get_logger(), self._rate_state, rate,
                                           "states are skipped, not answered")


def main(args=None):
    sys.exit(run_node(ControllerNode, args))


if __name__ == "__main__":
    main()
