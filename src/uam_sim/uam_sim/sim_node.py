"""sim_node: steps the MuJoCo model of a passive-joint robot and publishes its state.

Publishes ``/joint_states`` (all joints: position, velocity, applied effort)
and ``/clock``; applies ``/effort_command`` (sensor_msgs/JointState, by joint
name); rejects and counts bad commands; brakes the actuated joints when valid
commands stop (steady-clock watchdog); serves ``/sim/inject_fault`` and
``/sim/reset`` (each reset counted, announced on ``/sim/reset_event``,
std_msgs/Header: stamp = sim time of the new state, frame_id = the count, before the
first state of the new start); reports on ``/diagnostics``. The loop itself is
:class:`uam_sim.sim_loop.SimLoop` (no rclpy); this file is the ROS shell.
"""

from __future__ import annotations

import functools
import math
import sys
import threading

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from uam_msgs.srv import InjectFault, ResetSim
from uam_sim.engine import SimEngine
from uam_common.ros.node_main import StartupError, run_node
from uam_common.parameters import ParameterError
from uam_common.realtime_priority import RealtimeThread, log_realtime
from uam_common.realtime_rate import BEHIND, OVERRUN, RateMonitor, log_rate_change
from uam_common.robot_spec import load_robot
from uam_common.ros.diagnostics import ERROR, OK, WARN, diagnostic_array
from uam_common.ros.parameters import declare_parameters
from uam_common.ros.stamps import to_seconds, to_time
from uam_sim.sim_loop import SimLoop, StateSample
from uam_sim.sim_parameters import SIM_PARAMETERS, per_joint, steps_per_publish

FAULT_KINDS = {InjectFault.Request.TORQUE_LOSS: "torque_loss",
               InjectFault.Request.PARTIAL: "partial",
               InjectFault.Request.STUCK: "stuck"}

#: Reliable and deep enough (1 s at 1 kHz) that a slow reader (recorder, supervisor)
#: loses nothing: a KEEP_LAST writer drops what is not acknowledged once it is full.
STATE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
#: /sim/reset_event: a node that subscribes late still learns of the last reset.
RESET_EVENT_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


class SimNode(Node):
    def __init__(self, in_process_controller=None):
        """``in_process_controller``: ``controller_node``'s ``answer_in_process`` when both
        run in one process (``control_loop``, realtime only); then the command of every
        state comes from it on the loop thread, not from ``/effort_command``."""
        super().__init__("sim_node")
        p = declare_parameters(self, SIM_PARAMETERS)
        if in_process_controller is not None and p["mode"] != "realtime":
            raise StartupError(self.get_name(), "parameter 'mode': control_loop runs in "
                                                "realtime only (lockstep: the four nodes)")
        self._in_process_controller = in_process_controller
        try:
            robot = load_robot(p["robot"])
            steps = steps_per_publish(p["physics_dt"], p["publish_rate"])
            friction = per_joint(p, "friction", robot)
            limits = per_joint(p, "effort_limits", robot)
            q0 = per_joint(p, "initial_position", robot)
            v0 = per_joint(p, "initial_velocity", robot)
            engine = SimEngine(robot, physics_dt=p["physics_dt"], friction=friction,
                               effort_limit=limits)
            engine.reset(np.zeros(robot.n) if q0 is None else q0, v0)
        except (ParameterError, ValueError) as error:
            raise StartupError(self.get_name(), str(error)) from error
        self.robot = robot
        self.params = p
        self.command_timeout = p["lockstep_command_timeout" if p["mode"] == "lockstep"
                                 else "command_timeout"]
        self.loop = SimLoop(engine, steps, p["mode"], self.command_timeout,
                            p["max_command_age"], p["brake_damping"],
                            resend_period=p["lockstep_resend_period"],
                            position_noise=p["position_noise"],
                            velocity_noise=p["velocity_noise"],
                            rng=np.random.default_rng(p["noise_seed"]),
                            supervisor_lag=p["lockstep_supervisor_lag"],
                            supervisor_timeout=p["lockstep_supervisor_timeout"])
        self.state_pub = self.create_publisher(JointState, "/joint_states", STATE_QOS)
        self.clock_pub = (self.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
                          if p["publish_clock"] else None)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        if in_process_controller is None:
            self.create_subscription(JointState, "/effort_command", self.on_command,
                                     COMMAND_QOS)
        else:
            self.loop.answer_in_process = self._answer_in_process
        if p["mode"] == "lockstep":
            self.create_subscription(Header, "/supervisor/progress", self.on_supervisor_progress,
                                     COMMAND_QOS)
        self.create_service(InjectFault, "/sim/inject_fault", self.on_inject_fault)
        self.create_service(ResetSim, "/sim/reset", self.on_reset)
        self.reset_pub = self.create_publisher(Header, "/sim/reset_event", RESET_EVENT_QOS)
        self._state_msg = JointState(name=list(robot.joint_names))
        self._publish_lock = threading.Lock()
        self._published = 0
        self._clock_every = p["clock_decimation"]
        self._clock_msg = ClockMsg()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_every = p["diagnostics_period"]
        self._last_diag = -math.inf
        self._last_braking = False
        self._rate_mark = (self._steady.now().nanoseconds * 1e-9, 0)
        self._achieved_rate = 0.0
        self.create_timer(0.02, self.on_diagnostics_timer, clock=self._steady)
        self.viewer = None
        if p["viewer"]:
            self.viewer = self._open_viewer(engine)
            if self.viewer is not None:
                self.loop.on_step = self._sync_viewer
        # On SIGINT rclpy shuts the context down first; stop the loop before it publishes
        # into a dead context.
        self.context.on_shutdown(self.loop.stop)
        # Only the loop thread runs under SCHED_FIFO (it enters it itself): the executor,
        # which handles the services and the signals, stays under the normal scheduler.
        self.loop.realtime = RealtimeThread(p["realtime_priority"], p["realtime_budget"])
        self.loop.on_realtime_note = functools.partial(log_realtime, self.get_logger())
        try:
            self.loop.rate = RateMonitor(p["publish_rate"], p["realtime_window"],
                                         p["realtime_warn_ratio"], p["realtime_error_ratio"])
        except ValueError as error:
            raise StartupError(self.get_name(), str(error)) from error
        self._rate_state = "ok"
        self._thread = threading.Thread(target=self._run_loop, name="sim_loop", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"sim_node is up: robot '{robot.name}' ({robot.structure}), mode {p['mode']}, "
            f"physics_dt {p['physics_dt']} s, {steps} step(s) per state at "
            f"{p['publish_rate']:g} Hz, command_timeout {self.command_timeout} s")

    # ------------------------------------------------------------ loop thread
    def _run_loop(self) -> None:
        try:
            self.loop.run(self.publish_state)
        except Exception as error:  # noqa: BLE001 - report, never die silently
            if self.context.ok():
                self.get_logger().fatal(f"simulation loop stopped: {error}")
                raise
        finally:
            self.loop.stop()

    def publish_state(self, state: StateSample) -> None:
        # Called from the loop thread and (lockstep) from the command callback; in
        # lockstep with the loop's lock held (so nothing here may take it).
        with self._publish_lock:
            self._publish_state(state)

    def _publish_state(self, state: StateSample) -> None:
        stamp = to_time(state.time)
        self._published += 1
        if self.clock_pub is not None and self._published % self._clock_every == 1 % \
                self._clock_every:
            self._clock_msg.clock = stamp
            self.clock_pub.publish(self._clock_msg)
        msg = self._state_msg
        msg.header.stamp = stamp
        msg.position = state.position.tolist()
        msg.velocity = state.velocity.tolist()
        msg.effort = state.effort.tolist()
        self.state_pub.publish(msg)

    def _sync_viewer(self) -> None:
        """Every 20th period, show the engine's state (``SimLoop.on_step``: the loop's lock
        is held, so the data do not change under the viewer)."""
        if self.loop.stats.periods % 20 == 0:
            self.viewer.sync()

    def _answer_in_process(self, state: StateSample) -> None:
        # The loop thread, right after publishing `state`.
        try:
            command = self._in_process_controller(to_time(state.time), state.position,
                                                  state.velocity)
        except Exception as error:  # noqa: BLE001 - as a dead controller process would be:
            if not self.context.ok():  # no command, and the watchdog brakes
                return
            self.get_logger().error(f"in-process controller failed: {type(error).__name__}: "
                                    f"{error}", throttle_duration_sec=1.0)
            return
        if command is None:
            return
        problem = self.loop.on_command(command.name, command.effort, state.time)
        if problem is not None:
            self.get_logger().warn(f"rejected the in-process command: {problem}",
                                   throttle_duration_sec=1.0)

    def _recent_latency_p50_ms(self) -> float:
        # The last 1000 only: copying the whole log (up to 1e6, 17 min at 1 kHz) would hold
        # the GIL for milliseconds, which the loop thread would wait out.
        log = self.loop.latencies
        recent = [log[-k] for k in range(1, min(len(log), 1000) + 1)]
        return 1e3 * float(np.median(recent)) if recent else -1.0

    # ------------------------------------------------------------ callbacks
    def on_command(self, msg: JointState) -> None:
        problem = self.loop.on_command(msg.name, msg.effort, to_seconds(msg.header.stamp),
                                       self.publish_state)
        if problem is not None:
            self.get_logger().warn(f"rejected /effort_command: {problem}",
                                   throttle_duration_sec=1.0)

    def on_supervisor_progress(self, msg: Header) -> None:
        self.loop.on_supervisor_progress(to_seconds(msg.stamp), self.publish_state)

    def on_inject_fault(self, request, response):
        response.success = False
        kind = FAULT_KINDS.get(request.kind)
        if kind is None:
            response.message = (f"kind: must be TORQUE_LOSS (1), PARTIAL (2) or STUCK (3), "
                                 f"got {request.kind}")
            return response
        if not request.at_once and not math.isfinite(request.at_time):
            response.message = f"at_time: must be a finite sim time in s, got {request.at_time}"
            return response
        if kind != "partial" and request.fraction != 0.0:
            response.message = "fraction: only PARTIAL faults take a fraction; leave it 0"
            return response
        try:
            fault = self.loop.inject_fault(request.joint_name, kind, request.fraction,
                                           None if request.at_once else request.at_time)
        except ValueError as error:
            response.message = str(error)
            return response
        response.success = True
        response.onset_time = fault.onset
        response.message = (f"{kind} fault on '{request.joint_name}' from t = {fault.onset:.6f} s")
        self.get_logger().warn(f"fault injected: {response.message}")
        return response

    def on_reset(self, request, response):
        response.success = False
        robot = self.robot
        names = list(request.joint_names) or list(robot.joint_names)
        try:
            if len(request.joint_names) and len(set(names)) != len(names):
                raise ValueError(f"joint_names: duplicate names in {names}")
            if len(request.positions) != len(names):
                raise ValueError(f"positions: expected {len(names)} values (one per joint "
                                 f"name), got {len(request.positions)}")
            if len(request.velocities) not in (0, len(names)):
                raise ValueError(f"velocities: expected 0 or {len(names)} values, "
                                 f"got {len(request.velocities)}")
            with self.loop.lock:
                q = self.loop.engine.q
                qdot = self.loop.engine.qdot
            qdot[:] = 0.0
            for k, name in enumerate(names):
                if name not in robot.joint_names:
                    raise ValueError(f"joint_names[{k}]: unknown joint '{name}'; known: "
                                     f"{list(robot.joint_names)}")
                i = robot.joint_names.index(name)
                q[i] = request.positions[k]
                if len(request.velocities):
                    qdot[i] = request.velocities[k]
            for label, values in (("positions", request.positions),
                                  ("velocities", request.velocities)):
                for k, value in enumerate(values):
                    if not math.isfinite(value):
                        raise ValueError(f"{label}[{k}]: must be finite, got {value}")
            count = self.loop.reset(q, qdot, request.reset_time, request.clear_faults,
                                    announce=self._announce_reset)
        except ValueError as error:
            response.message = str(error)
            return response
        response.success = True
        response.message = (f"state set to q = {q.tolist()}, qdot = {qdot.tolist()} "
                            f"(reset #{count})")
        return response

    def _announce_reset(self, count: int, time: float) -> None:
        # Called with the loop's lock held, before the first state of the new start.
        event = Header(frame_id=str(count))
        event.stamp = to_time(time)
        self.reset_pub.publish(event)

    def on_diagnostics_timer(self) -> None:
        now = self._steady.now().nanoseconds * 1e-9
        braking = self.loop.braking
        if braking == self._last_braking and now - self._last_diag < self._diag_every:
            return   # (the rate is judged at this period too: it is a window of ~1 s)
        rate = self.loop.rate_report()
        mark_time, mark_count = self._rate_mark
        published = self.loop.stats.published
        if now - mark_time >= 0.5 * self._diag_every:
            self._achieved_rate = (published - mark_count) / (now - mark_time)
            self._rate_mark = (now, published)
        self._last_diag = now
        stats = self.loop.stats
        age = self.loop.watchdog_age()
        self._say_rate(rate)
        if braking:
            level, message = ERROR, (f"watchdog: no valid /effort_command for "
                                     f"{age:.3f} s (> {self.command_timeout} s); "
                                     f"actuated joints braked")
        elif rate.state == OVERRUN:
            level, message = ERROR, rate.message
        elif rate.state == BEHIND:
            level, message = WARN, rate.message
        elif sum(stats.rejected.values()):
            level, message = WARN, f"running; {sum(stats.rejected.values())} commands rejected"
        else:
            level, message = OK, "running"
        if braking != self._last_braking:
            # One call site per severity: rclpy refuses a severity change at a call site.
            if braking:
                self.get_logger().error(message)
            else:
                self.get_logger().info("watchdog: valid commands again; brake released")
        self._last_braking = braking
        with self.loop.lock:
            sim_time = self.loop.engine.time
            faults = [f"{f.joint_name}:{f.kind}@{f.onset:.3f}" for f in self.loop.engine.faults]
        values = {"mode": self.params["mode"], "sim_time": sim_time,
                  "published_states": published, "achieved_rate_hz": self._achieved_rate,
                  "physics_steps": stats.steps, "commands_accepted": stats.accepted,
                  "watchdog_braking": braking, "watchdog_trips": stats.watchdog_trips,
                  "seconds_since_valid_command": -1.0 if age is None else age,
                  "realtime_overruns": stats.overruns, "duplicate_commands": stats.duplicates,
                  "supervisor_waits": stats.supervisor_waits,
                  "periods": stats.periods, "on_time_periods": stats.on_time_periods,
                  "latency_p50_ms": self._recent_latency_p50_ms(),
                  "supervisor_timeouts": stats.supervisor_timeouts,
                  "reset_count": stats.resets,
                  "faults": ",".join(faults),
                  "last_rejection": stats.last_rejection,
                  **rate.values(), "realtime_scheduler": self.loop.realtime.state,
                  "realtime_cpu_share": self.loop.realtime.measured_share}
        for reason, count in self.loop.rejection_counts().items():
            values[f"rejected_{reason}"] = count
        self.diag_pub.publish(diagnostic_array(to_time(sim_time), "uam_sim: sim_node",
                                               self.robot.name, level, message, values))

    def _say_rate(self, rate) -> None:
        self._rate_state = log_rate_change(self.get_logger(), self._rate_state, rate,
                                           "the loop cannot keep its period")

    # ------------------------------------------------------------ lifecycle
    def _open_viewer(self, engine):
        try:
            import mujoco.viewer
            return mujoco.viewer.launch_passive(engine.model, engine.data)
        except Exception as error:  # no display, no GL: say so and run headless
            self.get_logger().warn(f"viewer unavailable ({error}); running headless")
            return None

    def close(self) -> None:
        self.loop.stop()
        self._thread.join(timeout=1.0)
        if self.params["latency_log"]:
            np.save(self.params["latency_log"], np.array(self.loop.latencies))
        if self.viewer is not None:
            self.viewer.close()


def main(args=None):
    # The loop thread must get the GIL back at once when its period is due, not after the
    # default 5 ms switch interval.
    sys.setswitchinterval(2e-4)
    sys.exit(run_node(SimNode, args))


if __name__ == "__main__":
    main()
