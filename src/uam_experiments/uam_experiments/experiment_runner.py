"""Run one experiment end to end: processes, goal, progress, shutdown.

The runner starts ``recorder_node``, the loop (``control_loop`` in the
``composed`` layout, the realtime default; ``sim_node`` and ``controller_node``
in the ``separate`` one) and ``supervisor_node`` as processes (the installed
executables, what ``ros2 run`` starts) in a ROS domain of their own, each with a
params file written from the experiment, injects the experiment's faults
through ``/sim/inject_fault``, sends the goal to ``/regulate`` or ``/track``,
prints progress from the action feedback, and stops everything once the goal
ends (or the experiment's sim-time or wall-time budget runs out, or the runner
gets SIGINT, SIGTERM or SIGHUP): SIGINT, then SIGTERM, then SIGKILL of each
process group (:mod:`uam_experiments.child_processes`). It does not depend on ``launch``.

It records every ``behind`` or ``overrun`` report of the simulator and the
controller on ``/diagnostics``; a run that misses its criteria after an overrun
is classified as a realtime overrun, not a criteria failure (:func:`classify`).

In lockstep the controller is started with ``wait_for_command``: the
simulator then waits at t = 0 until the goal's first controller command, so
that the goal starts at sim time 0 and the faults' onset times are times
from the start of the goal.
"""

from __future__ import annotations

import os
import random
import re
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.action import ActionClient
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from uam_msgs.action import Regulate, TrackTrajectory
from uam_msgs.msg import SupervisorState
from uam_msgs.srv import InjectFault
from uam_common.parameters import defaults
from uam_experiments.experiment_config import Experiment
from uam_sim.sim_parameters import SIM_PARAMETERS
from uam_control.supervisor.realtime_watch import BEHIND, OVERRUN, diagnostic_number, watched_node
from uam_experiments.child_processes import ChildProcesses, Interrupted

PACKAGE_OF = {"sim_node": "uam_sim", "controller_node": "uam_control",
              "supervisor_node": "uam_control", "recorder_node": "uam_experiments",
              "control_loop": "uam_experiments"}
FAULT_CODES = {"torque_loss": 1, "partial": 2, "stuck": 3}


def install_dir() -> Path:
    """The colcon install tree the executables come from."""
    env = os.environ.get("UAM_INSTALL_DIR")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "uam_experiments" / "lib" / "uam_experiments").is_dir():
            return parent
    raise FileNotFoundError("cannot find the install directory; set UAM_INSTALL_DIR")


def executable(node: str) -> Path:
    package = PACKAGE_OF[node]
    return install_dir() / package / "lib" / package / node


@dataclass
class RunOutcome:
    """What happened, as far as the runner saw it (the bag has the rest)."""

    goal_success: bool = False
    goal_message: str = ""
    result: dict = field(default_factory=dict)
    injected: list = field(default_factory=list)
    wall_time: float = 0.0
    exit_codes: dict = field(default_factory=dict)
    timed_out: bool = False
    error: str = ""
    goal_wall_time: float = float("nan")   # s of wall time from goal sent to its result
    goal_sim_time: float = float("nan")    # s of sim time at the result
    goal_accepted_sim_time: float = float("nan")  # s of sim time when the goal was accepted
    #: realtime: s of sim time of the goal's first feedback (its execution; faults count
    #: from it)
    goal_executing_sim_time: float = float("nan")
    stopped_with: dict = field(default_factory=dict)  # node -> last signal it needed
    interrupted: str = ""            # the signal that interrupted the runner, if one did
    interrupt_exit_code: int = 0     # 128 + that signal
    realtime_reports: list = field(default_factory=list)  # see realtime_report()
    supervisor_stall: float = 0.0    # longest steady s the supervisor said it did not run


#: Exit codes of ``experiment``.
EXIT_CRITERIA_MET = 0
EXIT_CRITERIA_MISSED = 1
EXIT_BAD_EXPERIMENT = 2
EXIT_REALTIME_OVERRUN = 3

#: Realtime states recorded (``ok`` and ``n/a`` are not).
REPORTED_REALTIME_STATES = (BEHIND, OVERRUN)
#: How many reports a run keeps (a long overrun reports every diagnostics period).
MAX_REALTIME_REPORTS = 200
_RATE_OF_TARGET = re.compile(r"(\d+(?:\.\d+)?) Hz of (\d+(?:\.\d+)?) Hz")


def realtime_report(status, sim_time: float = float("nan")) -> dict | None:
    """A ``behind`` or ``overrun`` report of sim_node or controller_node, else None.

    Parameters
    ----------
    status : diagnostic_msgs.msg.DiagnosticStatus
        Or anything with ``name``, ``message`` and ``values`` of ``key``/``value``.
    sim_time : float
        When the runner saw it, s of sim time.

    Returns
    -------
    dict or None
        ``node``, ``state``, ``rate_hz``, ``target_hz``, ``window_s``, ``message``,
        ``sim_time``.
    """
    node = watched_node(status.name)
    if node is None:
        return None
    values = {kv.key: kv.value for kv in status.values}
    state = values.get("realtime_state", "")
    # (a lockstep simulator is not paced: its rate is no overrun, whatever it says)
    if state not in REPORTED_REALTIME_STATES or values.get("mode") == "lockstep":
        return None
    return {"node": node, "state": state,
            "rate_hz": diagnostic_number(values.get("realtime_rate_hz")),
            "target_hz": diagnostic_number(values.get("realtime_target_hz")),
            "window_s": diagnostic_number(values.get("realtime_window_s")),
            "message": status.message, "sim_time": sim_time}


#: How the supervisor's abort of a goal names an overrun (``sim_node cannot keep its
#: period: 312 Hz of 1000 Hz over the last 1 s``), and the nodes' own message.
OVERRUN_PHRASES = ("cannot keep its period", "realtime overrun")


def _overrun_from_goal_message(message: str) -> dict | None:
    """The supervisor aborts a goal on an overrun with a message naming the rate."""
    if not any(phrase in message.lower() for phrase in OVERRUN_PHRASES):
        return None
    rate = _RATE_OF_TARGET.search(message)
    node = next((n for n in ("sim_node", "controller_node", "control_loop") if n in message),
                "the realtime loop")
    return {"node": node, "state": "overrun",
            "rate_hz": float(rate.group(1)) if rate else float("nan"),
            "target_hz": float(rate.group(2)) if rate else float("nan"),
            "window_s": float("nan"), "message": message, "sim_time": float("nan")}


def worst_overrun(outcome: RunOutcome) -> dict | None:
    """The overrun report with the lowest share of its target rate (sim_node's first on
    a tie); if no node's report reached the runner, the supervisor's, from the goal's
    message; None without either."""
    overruns = [r for r in outcome.realtime_reports if r["state"] == "overrun"]
    if not overruns:
        return _overrun_from_goal_message(outcome.goal_message)

    def share(report):
        ratio = report["rate_hz"] / report["target_hz"] if report["target_hz"] else 1.0
        return (ratio if ratio == ratio else 1.0, report["node"] != "sim_node")
    return min(overruns, key=share)


def overrun_message(report: dict) -> str:
    """``realtime overrun: sim_node achieved 312 Hz of 1000 Hz``."""
    def hz(value):
        return "?" if value != value else f"{value:.0f}"
    return (f"realtime overrun: {report['node']} achieved {hz(report['rate_hz'])} Hz of "
            f"{hz(report['target_hz'])} Hz")


def classify(outcome: RunOutcome, criteria_met: bool) -> tuple[str, int, str]:
    """The run's outcome, its exit code and a one-line message.

    A run that misses its criteria while a node reported a realtime overrun failed
    because the machine did not keep the rate, not because the control did not work:
    it is a ``realtime_overrun`` (exit 3), not a criteria failure (exit 1). A run that
    meets its criteria is a success whatever was reported on the way.

    Returns
    -------
    outcome : str
        ``interrupted``, ``criteria_met``, ``realtime_overrun`` or ``criteria_missed``.
    exit_code : int
    message : str
    """
    if outcome.interrupted:
        return ("interrupted", outcome.interrupt_exit_code or 128 + signal.SIGINT,
                f"interrupted by {outcome.interrupted}; the nodes were stopped")
    if criteria_met:
        return "criteria_met", EXIT_CRITERIA_MET, "criteria met"
    overrun = worst_overrun(outcome)
    if overrun is not None:
        return "realtime_overrun", EXIT_REALTIME_OVERRUN, overrun_message(overrun)
    return "criteria_missed", EXIT_CRITERIA_MISSED, "CRITERIA MISSED"


#: SCHED_FIFO priority of the simulator and the controller (ros2_control's default for
#: its control thread); a machine that refuses it runs them normally, with a warning.
REALTIME_PRIORITY = 50


def node_parameters(experiment: Experiment, bag_dir: Path) -> dict:
    """The ros__parameters of every node, from the experiment."""
    lockstep = experiment["mode"] == "lockstep"
    robot = experiment["robot"]
    sim = dict(experiment.nodes["sim_node"], robot=robot, mode=experiment["mode"],
               initial_position=list(experiment["start.position"]))
    if experiment["start.velocity"]:
        sim["initial_velocity"] = list(experiment["start.velocity"])
    # 1 kHz of /joint_states and /effort_command is what the figures and the fault
    # detector need; /clock and the controller status at 100 Hz are plenty and halve
    # the messages every node and the recorder handle.
    sim.setdefault("clock_decimation", 10)
    # The state -> command -> step loop preempts the supervisor and the recorder (and
    # anything else on the machine): in realtime a starved simulator held stale commands
    # for 30 ms and braked, which the supervisor took for an actuator fault.
    sim.setdefault("realtime_priority", REALTIME_PRIORITY)
    controller = dict(experiment.nodes["controller_node"], robot=robot,
                      use_sim_time=True)
    controller.setdefault("wait_for_command", lockstep)
    controller.setdefault("build_laws_in_background", not lockstep)
    controller.setdefault("status_decimation", 10)
    controller.setdefault("realtime_priority", REALTIME_PRIORITY)
    supervisor = dict(experiment.nodes["supervisor_node"], robot=robot, use_sim_time=True)
    # In lockstep, and in realtime with the controller in the simulator's process, the
    # command held over each step is known exactly.
    exact = lockstep or experiment["layout"] == "composed"
    supervisor.setdefault("fault_detection.command_lag", 0 if exact else 1)
    supervisor.setdefault("fault_detection.pairing_margin", 0.0 if exact else 1.5)
    # Below the simulator's watchdog timeout, so that the stretches it braked are skipped.
    timeout = "lockstep_command_timeout" if lockstep else "command_timeout"
    supervisor.setdefault("fault_detection.stall_guard",
                          0.8 * sim.get(timeout, defaults(SIM_PARAMETERS)[timeout]))
    # Pairing by arrival replays the simulator's staleness rule and watchdog: its values.
    for mine, the_sims in (("fault_detection.sim_max_command_age", "max_command_age"),
                           ("fault_detection.sim_command_timeout", "command_timeout")):
        if the_sims in sim:
            supervisor.setdefault(mine, sim[the_sims])
    recorder = dict(experiment.nodes.get("recorder_node", {}), output_dir=str(bag_dir),
                    use_sim_time=True)
    return {"recorder_node": recorder, "sim_node": sim, "controller_node": controller,
            "supervisor_node": supervisor}


def _unflatten(flat: dict) -> dict:
    tree: dict = {}
    for key, value in flat.items():
        node = tree
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return tree


class Processes(ChildProcesses):
    """The nodes of one run: each in a session of its own with a parent-death signal,
    stopped SIGINT -> SIGTERM -> SIGKILL by process group (never by name)."""

    def start_node(self, name: str, *params_files: Path):
        args = [str(executable(name)), "--ros-args"]
        for path in params_files:
            args += ["--params-file", str(path)]
        return self.start(args, name)

    def log_text(self, name: str) -> str:
        child = self.by_name(name)
        return child.output() if child is not None else ""

    def wait_up(self, names, timeout: float = 240.0) -> None:
        # (a gravity arm's controller optimizes its swing-up plan before it is up: up to
        # ~30 s on this machine the first time, ~100 s on one 3.4x slower)
        deadline = time.monotonic() + timeout
        pending = list(names)
        while pending and time.monotonic() < deadline:
            for name in list(pending):
                # control_loop says "controller_node is up" before its simulator is built
                if ("sim_node is up" if name == "control_loop" else "is up") in \
                        self.log_text(name):
                    pending.remove(name)
                elif self.by_name(name).poll() is not None:
                    raise RuntimeError(f"{name} exited with {self.by_name(name).returncode}:\n"
                                       f"{self.log_text(name)[-2000:]}")
            time.sleep(0.05)
        if pending:
            raise RuntimeError(f"{pending} did not come up within {timeout} s")

    def stop_in_order(self, waves) -> dict:
        """Stop the nodes wave by wave (each wave together); exit codes by name."""
        codes = {}
        for wave in waves:
            present = [name for name in wave if self.by_name(name) is not None]
            if present:
                codes.update(self.stop(*present))
        codes.update(self.stop_all())   # anything not named
        return codes


def run(experiment: Experiment, out: Path, progress=print) -> RunOutcome:
    """Run ``experiment`` with outputs in ``out`` (bag, logs, params)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    (out / "params").mkdir(exist_ok=True)
    bag_dir = out / "bag"
    if bag_dir.exists() and any(bag_dir.iterdir()):
        raise FileExistsError(f"{bag_dir} exists and is not empty: choose another --out")
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(100, 200)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    params = node_parameters(experiment, bag_dir)
    files = {}
    for name, values in params.items():
        path = out / "params" / f"{name}.yaml"
        path.write_text(yaml.safe_dump({name: {"ros__parameters": _unflatten(values)}},
                                       sort_keys=False))
        files[name] = path
    outcome = RunOutcome()
    started = time.monotonic()
    # As a context manager the processes turn SIGINT, SIGTERM and SIGHUP of the runner
    # into Interrupted, and nothing leaves the block running.
    with Processes(out / "logs") as procs:
        try:
            procs.start_node("recorder_node", files["recorder_node"])
            loop = ["sim_node", "controller_node"]
            if experiment["layout"] == "composed":
                loop = ["control_loop"]
                procs.start_node("control_loop", files["sim_node"], files["controller_node"])
            else:
                for name in loop:
                    procs.start_node(name, files[name])
            procs.start_node("supervisor_node", files["supervisor_node"])
            procs.wait_up(["recorder_node", *loop, "supervisor_node"])
            progress(f"[{experiment.name}] nodes up (ROS_DOMAIN_ID "
                     f"{os.environ['ROS_DOMAIN_ID']}, layout {experiment['layout']})")
            _drive(experiment, outcome, progress, started)
        except Exception as error:  # noqa: BLE001 - reported in the summary, never lost
            outcome.error = f"{type(error).__name__}: {error}"
            progress(f"[{experiment.name}] error: {outcome.error}")
        except KeyboardInterrupt as stop:   # Ctrl-C, SIGTERM, SIGHUP of the runner
            outcome.interrupted = stop.args[0] if isinstance(stop, Interrupted) else "SIGINT"
            outcome.interrupt_exit_code = (stop.exit_code if isinstance(stop, Interrupted)
                                           else 128 + signal.SIGINT)
            progress(f"[{experiment.name}] interrupted ({outcome.interrupted}): "
                     f"stopping the nodes")
        finally:
            # The supervisor first (it would report the loop it watches as lost), the
            # recorder last, so that it gets everything the others said on the way out.
            outcome.exit_codes = procs.stop_in_order(
                [["supervisor_node"], ["control_loop", "controller_node", "sim_node"],
                 ["recorder_node"]])
            outcome.stopped_with = {c.name: c.stopped_with for c in procs.children}
            outcome.wall_time = time.monotonic() - started
    return outcome


def _drive(experiment: Experiment, outcome: RunOutcome, progress, started: float) -> None:
    context = rclpy.Context()
    # SIGINT and SIGTERM are the runner's (Interrupted, then the nodes are stopped):
    # rclpy's handlers would only end the spin.
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("experiment_runner", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    latest = {"t": 0.0, "seen": False}

    def on_clock(msg):
        latest["t"] = msg.clock.sec + msg.clock.nanosec * 1e-9
        latest["seen"] = True

    # /clock (decimated) rather than the 1 kHz states: the runner only needs the time.
    node.create_subscription(Clock, "/clock", on_clock, 10)
    supervisor_sees_states = [False]

    def on_supervisor_state(msg):
        supervisor_sees_states[0] = supervisor_sees_states[0] or bool(msg.joint_states_ok)

    node.create_subscription(SupervisorState, "/supervisor/state", on_supervisor_state, 10)
    recorder_matched: dict = {}

    def on_diagnostics(msg):
        for status in msg.status:
            report = realtime_report(status, latest["t"])
            if report is not None and len(outcome.realtime_reports) < MAX_REALTIME_REPORTS:
                first_overrun = report["state"] == "overrun" and not any(
                    r["state"] == "overrun" for r in outcome.realtime_reports)
                outcome.realtime_reports.append(report)
                if first_overrun:
                    progress(f"[{experiment.name}] {report['node']}: "
                             f"{status.message or overrun_message(report)}")
            if status.name == "uam_control: supervisor_node":
                stalled = diagnostic_number(
                    next((kv.value for kv in status.values if kv.key == "stalled_s"), None))
                if stalled > outcome.supervisor_stall:
                    outcome.supervisor_stall = stalled
            if status.name == "uam_experiments: recorder_node":
                recorder_matched.update({kv.key[len("publishers "):]: kv.value
                                         for kv in status.values
                                         if kv.key.startswith("publishers ")})

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 50)

    def recorder_ready():
        return bool(recorder_matched) and all(v not in ("", "0")
                                              for v in recorder_matched.values())

    def spin_until(predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            executor.spin_once(timeout_sec=0.05)
        return predicate()

    fault_client = node.create_client(InjectFault, "/sim/inject_fault")

    def arm_faults(offset: float) -> None:
        """Each fault at sim time ``offset + at_time``."""
        for fault in experiment.faults:
            client = fault_client
            if not spin_until(client.service_is_ready, 30):
                raise RuntimeError("/sim/inject_fault is not available")
            request = InjectFault.Request(joint_name=fault["joint"],
                                          kind=FAULT_CODES[fault["kind"]],
                                          fraction=float(fault["fraction"]), at_once=False,
                                          at_time=offset + float(fault["at_time"]))
            future = client.call_async(request)
            spin_until(future.done, 30)
            response = future.result()
            if response is None or not response.success:
                raise RuntimeError(f"fault injection refused: "
                                   f"{getattr(response, 'message', 'no answer')}")
            outcome.injected.append(dict(fault, onset_time=response.onset_time))
            progress(f"[{experiment.name}] fault armed: {response.message}")

    # Lockstep: sim time stands still until the goal's first command, so the faults'
    # times count from the start. Realtime: the simulator has been running while the
    # stack came up; they count from the goal's execution (its first feedback).
    realtime = experiment["mode"] == "realtime"
    try:
        if experiment.faults and not spin_until(fault_client.service_is_ready, 30):
            # (before the goal: in realtime the faults are armed right after it)
            raise RuntimeError("/sim/inject_fault is not available")
        if not realtime:
            arm_faults(0.0)
        kind = experiment["goal.action"]
        action_type = Regulate if kind == "regulate" else TrackTrajectory
        client = ActionClient(node, action_type, f"/{kind}")
        if not spin_until(client.server_is_ready, 30):
            raise RuntimeError(f"/{kind} action server is not available")
        # A goal sent before the supervisor has a joint state is refused ("the robot's
        # state is unknown"): the action server can be up before the first state lands.
        if not spin_until(lambda: supervisor_sees_states[0], 30):
            raise RuntimeError("the supervisor reports no /joint_states")
        # Discovery can take seconds under load: a topic the recorder has not matched yet
        # loses what is published on it meanwhile (the first command, a fault report).
        if not spin_until(recorder_ready, 30):
            missing = sorted(t for t, v in recorder_matched.items() if v in ("", "0"))
            raise RuntimeError(f"the recorder has no publisher matched on {missing or 'any topic'}"
                               f" after 30 s")
        # Realtime: the sim time of the goal's acceptance and execution are this node's
        # /clock, which it may match seconds late on a loaded machine.
        if realtime and not spin_until(lambda: latest["seen"], 30):
            raise RuntimeError("no /clock from the simulator after 30 s")
        if kind == "regulate":
            goal = Regulate.Goal(positions=list(experiment["goal.positions"]),
                                 position_tolerance=experiment["goal.position_tolerance"],
                                 velocity_tolerance=experiment["goal.velocity_tolerance"],
                                 timeout=experiment["goal.timeout"] or experiment["duration"])
        else:
            goal = TrackTrajectory.Goal(positions=list(experiment["goal.positions"]),
                                        duration=experiment["goal.duration"],
                                        compensator_start=list(
                                            experiment["goal.compensator_start"]),
                                        compensator_end=list(experiment["goal.compensator_end"]),
                                        open_loop=experiment["goal.open_loop"],
                                        plan_start=list(experiment["goal.plan_start"]))
        last_print = [0.0]
        executing = [False]

        def on_feedback(msg):
            fb = msg.feedback
            executing[0] = True
            now = time.monotonic()
            if now - last_print[0] >= 2.0:
                last_print[0] = now
                extra = f", iteration {fb.iteration}" if hasattr(fb, "iteration") else ""
                progress(f"[{experiment.name}] t = {latest['t']:7.2f} s  phase "
                         f"{fb.phase:12s}{extra}  |error| {fb.error_norm:.2e}")

        goal_sent = time.monotonic()
        send = client.send_goal_async(goal, feedback_callback=on_feedback)
        if not spin_until(send.done, 30) or not send.result().accepted:
            raise RuntimeError("the goal was not accepted")
        outcome.goal_accepted_sim_time = latest["t"]
        if realtime:
            # From the goal's execution, which its first feedback says has begun: on a
            # loaded machine the supervisor may start it a second after the acceptance,
            # and a fault armed from the acceptance then strikes as the motion begins.
            spin_until(lambda: executing[0], 30)
            outcome.goal_executing_sim_time = latest["t"]
            arm_faults(latest["t"])
        result_future = send.result().get_result_async()
        wall_budget = experiment["wall_timeout"]
        spin_until(lambda: result_future.done() or latest["t"] > experiment["duration"] or
                   time.monotonic() - started > wall_budget, wall_budget)
        if result_future.done():
            outcome.goal_wall_time = time.monotonic() - goal_sent
            outcome.goal_sim_time = latest["t"]
            result = result_future.result().result
            outcome.goal_success = bool(result.success)
            outcome.goal_message = result.message
            outcome.result = {k: (list(v) if hasattr(v, "__len__") and not isinstance(v, str)
                                  else v) for k, v in
                              ((f, getattr(result, f)) for f in
                               result.get_fields_and_field_types())}
            progress(f"[{experiment.name}] goal {'succeeded' if result.success else 'failed'}"
                     f" at t = {latest['t']:.2f} s: {result.message}")
            # Let the robot hold for a moment so that the end state is on record (or
            # until the sim time the experiment is scored over).
            t_end = max(latest["t"] + 0.5, experiment["run_until"])
            spin_until(lambda: latest["t"] >= t_end, max(30.0, wall_budget))
        else:
            outcome.timed_out = True
            outcome.goal_message = (f"no result within the budget (sim t = {latest['t']:.1f} s,"
                                    f" wall {time.monotonic() - started:.0f} s)")
            progress(f"[{experiment.name}] {outcome.goal_message}")
            cancel = send.result().cancel_goal_async()
            spin_until(cancel.done, 5)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
