"""Closed loop at 1 kHz in realtime mode with sim, controller, supervisor and recorder running.

The supervisor regulates the PR robot by iterative steering (the paper's example) for
``seconds``. Everything is measured where it happens, so that this process adds no load
(it only reads ``/diagnostics``): the simulator counts the states it published and the
periods whose command answered the state they started from (``on_time_periods``), and
logs every state-to-command latency (publication of state t to arrival of the command
stamped t, on its own steady clock; ``latency_log``); CPU per node comes from /proc.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import Children, cpu_seconds, executable, percentiles  # noqa: E402


def run(children: Children, seconds: float = 30.0, executor: str = "single",
        bag_dir: Path | None = None, nice_background: int = 0, realtime_priority: int = 0,
        supervisor_intake: str = "executor", layout: str = "separate") -> dict:
    """One configuration of the stack.

    ``nice_background``: niceness of the supervisor and the recorder (off the control
    path), so that the scheduler serves the simulator and the controller first;
    ``realtime_priority``: SCHED_FIFO priority of the simulator and the controller (0: the
    normal scheduler); ``supervisor_intake``: the supervisor's ``stream_intake``;
    ``layout``: ``separate`` (sim_node and controller_node, the state -> command path
    through DDS) or ``composed`` (``control_loop``: both in one process, the command asked
    for on the simulator's loop thread; the supervisor then pairs exactly, command_lag 0).
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.action import ActionClient
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from uam_msgs.action import Regulate

    env = {"UAM_EXECUTOR": executor}
    label = f"{executor}_p{realtime_priority}_n{nice_background}_{supervisor_intake}_{layout}"
    bag_dir = Path(bag_dir or Path(children.log_dir) / f"bench_bag_{label}")
    if bag_dir.exists():
        import shutil
        shutil.rmtree(bag_dir)
    latency_file = Path(children.log_dir) / f"latency_{label}.npy"
    latency_file.unlink(missing_ok=True)
    nodes = {
        "sim_node": [executable("uam_sim", "sim_node"), "--ros-args", "-p", "robot:=pr",
                     "-p", "initial_position:=[1.0, -0.7853981633974483]",
                     "-p", f"latency_log:={latency_file}", "-p", "diagnostics_period:=0.5",
                     "-p", f"realtime_priority:={realtime_priority}"],
        "controller_node": [executable("uam_control", "controller_node"), "--ros-args",
                            "-p", "robot:=pr", "-p", f"realtime_priority:={realtime_priority}"],
        "supervisor_node": [executable("uam_control", "supervisor_node"), "--ros-args",
                            "-p", "robot:=pr", "-p", f"stream_intake:={supervisor_intake}"],
        "recorder_node": [executable("uam_experiments", "recorder_node"), "--ros-args",
                          "-p", f"output_dir:={bag_dir}"],
    }
    if layout == "composed":
        sim_args = nodes.pop("sim_node")[2:]
        nodes.pop("controller_node")
        composed = [executable("uam_experiments", "control_loop"), "--ros-args"]
        for i in range(0, len(sim_args), 2):   # ["-p", "name:=value"] -> per node
            composed += ["-p", f"sim_node:{sim_args[i + 1]}"]
        composed += ["-p", "controller_node:robot:=pr",
                     "-p", f"controller_node:realtime_priority:={realtime_priority}"]
        nodes = {"control_loop": composed, **nodes}
        nodes["supervisor_node"] += ["-p", "fault_detection.command_lag:=0",
                                     "-p", "fault_detection.pairing_margin:=0.0"]
    background = ("supervisor_node", "recorder_node")
    procs = {}
    context = node = exe = None
    # Whatever fails (a node that does not come up, a supervisor that never sees the
    # stack, an exception here), the stack of this configuration is stopped before the
    # next one starts: left running under SCHED_FIFO it would starve the rest of the
    # benchmark.
    try:
        for name, argv in nodes.items():
            procs[name] = children.start(argv, f"{name}_{label}", env=env,
                                         nice=nice_background if name in background else 0)
        for proc in procs.values():
            children.wait_up(proc)
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node("bench_realtime", context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        diagnostics = []
        node.create_subscription(DiagnosticArray, "/diagnostics",
                                 lambda m: diagnostics.append((time.perf_counter(), m)), qos)
        exe = rclpy.executors.SingleThreadedExecutor(context=context)
        exe.add_node(node)

        def spin_until(predicate, timeout):
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and not predicate():
                exe.spin_once(timeout_sec=0.01)
            return predicate()

        client = ActionClient(node, Regulate, "/regulate")
        if not spin_until(client.server_is_ready, 30):
            raise RuntimeError("/regulate not available")
        # The supervisor answers a goal sent before it has a state with an immediate
        # failure (it accepts every goal, to say why in the result): wait until it sees
        # the stack, send, and measure only once the controller runs the steering law
        # (else the idle law would be measured); ask again if it does not start.
        from uam_msgs.msg import ControllerStatus, SupervisorState
        seen = {"ready": False, "law": ""}

        def on_supervisor(msg):
            seen["ready"] = seen["ready"] or (msg.joint_states_ok and msg.controller_ok)

        def on_status(msg):
            seen["law"] = msg.law
        node.create_subscription(SupervisorState, "/supervisor/state", on_supervisor, qos)
        node.create_subscription(ControllerStatus, "/controller/status", on_status, qos)
        if not spin_until(lambda: seen["ready"], 30):
            raise RuntimeError("the supervisor never saw joint states and controller")
        why = ""
        for _ in range(3):
            goal = client.send_goal_async(Regulate.Goal(positions=[0.0, 0.7853981633974483]))
            spin_until(goal.done, 10)
            if spin_until(lambda: seen["law"] == "iterative_steering", 10):
                break
            handle = goal.result() if goal.done() else None
            if handle is not None:
                result = handle.get_result_async()
                if spin_until(result.done, 2) and result.result() is not None:
                    why = result.result().result.message
        else:
            raise RuntimeError("the steering law never started" +
                               (f": the supervisor said '{why}'" if why else ""))
        spin_until(lambda: False, 1.0)
        cpu0 = {name: cpu_seconds(p.pid) for name, p in procs.items()}
        start = time.perf_counter()
        spin_until(lambda: False, seconds)
        wall = time.perf_counter() - start
        cpu = {name: (cpu_seconds(p.pid) - cpu0[name]) / wall for name, p in procs.items()}
    finally:
        if exe is not None:
            exe.shutdown()
        if node is not None:
            node.destroy_node()
        if context is not None:
            context.try_shutdown()
        children.stop(*procs.values())

    sim = [(t, {kv.key: kv.value for kv in m.status[0].values}) for t, m in diagnostics
           if m.status and m.status[0].name == "uam_sim: sim_node" and start <= t <= start + wall]
    rate = on_time = None
    if len(sim) >= 2:
        (t0, first), (t1, last) = sim[0], sim[-1]
        rate = (int(last["published_states"]) - int(first["published_states"])) / (t1 - t0)
        periods = int(last["periods"]) - int(first["periods"])
        on = int(last["on_time_periods"]) - int(first["on_time_periods"])
        on_time = on / periods if periods else None
    # No fault is injected: every report is a false alarm (and its law switch then
    # changes what the rest of the run measures).
    supervisor_log = Path(procs["supervisor_node"].log_path).read_text(errors="replace")
    fault_reports = supervisor_log.count("FAULT: ")
    latencies = np.load(latency_file) if latency_file.exists() else np.zeros(0)
    latencies = latencies[len(latencies) // 10:]  # past the start-up
    return {
        "executor": executor, "nice_background": nice_background,
        "realtime_priority": realtime_priority, "supervisor_intake": supervisor_intake,
        "layout": layout,
        "wall_s": wall,
        "achieved_rate_hz": rate,
        "on_time_fraction": on_time,
        "late_fraction": None if on_time is None else 1.0 - on_time,
        "latency_us": percentiles(latencies, 1e6),
        "cpu_fraction_per_node": cpu,
        "fault_reports": fault_reports,
        "law_at_the_end": seen["law"],
    }
