"""Closed loop at 1 kHz in realtime mode with sim, controller, supervisor and recorder running.

The supervisor regulates the PR robot by iterative steering (the paper's example) for
``seconds``; this process listens to ``/joint_states`` and ``/effort_command`` and measures
the achieved state rate and the state-to-command latency (arrival of the command stamped t
minus arrival of the state stamped t, both here); the simulator counts the periods whose
command answered the state they started from (``on_time_periods`` on /diagnostics); CPU
per node comes from /proc.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import Children, cpu_seconds, executable, percentiles  # noqa: E402


def run(children: Children, seconds: float = 30.0, executor: str = "single",
        bag_dir: Path | None = None) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.action import ActionClient
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from uam_msgs.action import Regulate

    env = {"UAM_EXECUTOR": executor}
    nodes = {
        "sim_node": [executable("uam_sim", "sim_node"), "--ros-args", "-p", "robot:=pr",
                     "-p", "initial_position:=[1.0, -0.7853981633974483]"],
        "controller_node": [executable("uam_control", "controller_node"), "--ros-args",
                            "-p", "robot:=pr"],
        "supervisor_node": [executable("uam_control", "supervisor_node"), "--ros-args",
                            "-p", "robot:=pr"],
        "recorder_node": [executable("uam_control", "recorder_node"), "--ros-args",
                          "-p", f"output_dir:={bag_dir or Path('log') / 'bench_bag'}"],
    }
    procs = {name: children.start(argv, f"{name}_{executor}", env=env)
             for name, argv in nodes.items()}
    for proc in procs.values():
        children.wait_up(proc)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_realtime", context=context)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    state_arrival, command_arrival = {}, {}
    diagnostics = []

    def key(msg):
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    node.create_subscription(JointState, "/joint_states",
                             lambda m: state_arrival.setdefault(key(m), time.perf_counter()),
                             qos)
    node.create_subscription(JointState, "/effort_command",
                             lambda m: command_arrival.setdefault(key(m), time.perf_counter()),
                             qos)
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, qos)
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
    spin_until(lambda: len(state_arrival) > 500, 10)
    goal = client.send_goal_async(Regulate.Goal(positions=[0.0, 0.7853981633974483]))
    spin_until(goal.done, 10)
    state_arrival.clear()
    command_arrival.clear()
    cpu0 = {name: cpu_seconds(p.pid) for name, p in procs.items()}
    start = time.perf_counter()
    spin_until(lambda: False, seconds)
    wall = time.perf_counter() - start
    cpu = {name: (cpu_seconds(p.pid) - cpu0[name]) / wall for name, p in procs.items()}
    spin_until(lambda: False, 1.5)  # the last diagnostics
    exe.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)
    children.stop_all()
    children.procs.clear()

    stamps = sorted(s for s in state_arrival if state_arrival[s] - start <= wall)
    latencies = [command_arrival[s] - state_arrival[s] for s in stamps if s in command_arrival]
    answered = len(latencies)
    sim = [d for d in diagnostics if d.status and d.status[0].name == "uam_sim: sim_node"]
    first, last = (None, None)
    if len(sim) >= 2:
        first = {kv.key: kv.value for kv in sim[0].status[0].values}
        last = {kv.key: kv.value for kv in sim[-1].status[0].values}
    on_time = None
    if first and last:
        periods = int(last["periods"]) - int(first["periods"])
        on = int(last["on_time_periods"]) - int(first["on_time_periods"])
        on_time = on / periods if periods else None
    return {
        "executor": executor, "wall_s": wall, "states": len(stamps),
        "achieved_rate_hz": len(stamps) / wall,
        "states_answered_fraction": answered / len(stamps) if stamps else 0.0,
        "on_time_fraction": on_time,
        "late_fraction": None if on_time is None else 1.0 - on_time,
        "latency_us": percentiles(latencies, 1e6),
        "cpu_fraction_per_node": cpu,
    }
