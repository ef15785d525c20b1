"""Benchmark of sim_node alone: realtime rate at 1 kHz and lockstep steps per second.

Usage: source env.sh && python bench/bench_sim.py [--seconds 10] [--out bench/sim.json]

Realtime: sim_node publishes /joint_states paced to the wall clock at
1 kHz; a subscriber in this process counts them and their stamps for
``--seconds``. Lockstep: a responder process answers every state with a zero
effort command stamped like the state; the figure is sim steps per wall second.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import Children, cpu_seconds, executable, isolate, percentiles, write_json  # noqa

RESPONDER = textwrap.dedent("""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('lockstep_responder')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, '/effort_command', qos)
    reply = JointState(name=['q1'], effort=[0.0])
    def on_state(msg):
        reply.header.stamp = msg.header.stamp
        pub.publish(reply)
    node.create_subscription(JointState, '/joint_states', on_state, qos)
    print('responder is up', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    rclpy.try_shutdown()
""")


def count_states(seconds: float, warmup: float = 1.0):
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_counter", context=context)
    arrivals, stamps = [], []

    def on_state(msg):
        arrivals.append(time.perf_counter())
        stamps.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)

    node.create_subscription(JointState, "/joint_states", on_state,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        end_warmup = time.perf_counter() + warmup
        while time.perf_counter() < end_warmup:
            executor.spin_once(timeout_sec=0.01)
        arrivals.clear()
        stamps.clear()
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            executor.spin_once(timeout_sec=0.01)
        wall = time.perf_counter() - start
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    return np.array(arrivals), np.array(stamps), wall


def realtime(children: Children, seconds: float) -> dict:
    sim = children.start([executable("uam_sim", "sim_node"), "--ros-args", "-p", "robot:=pr",
                          "-p", "publish_rate:=1000.0", "-p", "mode:=realtime"], "sim_realtime")
    try:
        children.wait_up(sim)
        cpu0 = cpu_seconds(sim.pid)
        arrivals, stamps, wall = count_states(seconds)
        cpu = (cpu_seconds(sim.pid) - cpu0) / wall
    finally:
        children.stop(sim)
    gaps = np.diff(arrivals)
    sim_span = stamps[-1] - stamps[0] if stamps.size > 1 else 0.0
    return {"messages": int(arrivals.size), "wall_s": wall,
            "achieved_rate_hz": arrivals.size / wall,
            "sim_time_per_wall_time": sim_span / (arrivals[-1] - arrivals[0]),
            "inter_arrival_ms": percentiles(gaps, 1e3),
            "gaps_over_2ms": int(np.sum(gaps > 2e-3)),
            "sim_node_cpu_fraction": cpu}


def lockstep(children: Children, seconds: float) -> dict:
    sim = children.start([executable("uam_sim", "sim_node"), "--ros-args", "-p", "robot:=pr",
                          "-p", "mode:=lockstep", "-p", "command_timeout:=5.0"], "sim_lockstep")
    responder = children.start([sys.executable, "-c", RESPONDER], "responder")
    try:
        children.wait_up(sim)
        children.wait_up(responder)
        arrivals, stamps, wall = count_states(seconds)
    finally:
        children.stop(sim, responder)
    unique = np.unique(stamps)
    return {"states": int(unique.size), "wall_s": wall,
            "steps_per_second": unique.size / wall,
            "sim_seconds_per_wall_second": (unique[-1] - unique[0]) / wall,
            "step_period_us": percentiles(np.diff(arrivals), 1e6)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "sim.json"))
    args = parser.parse_args(argv)
    domain = isolate()
    with Children(Path("log") / "bench_sim") as children:  # also on SIGINT / SIGTERM
        rt = realtime(children, args.seconds)
        ls = lockstep(children, args.seconds)
    result = {"ros_domain_id": domain, "realtime_1khz": rt, "lockstep": ls,
              "machine": {"cpus": __import__("os").cpu_count()}}
    write_json(Path(args.out), result)
    print(f"realtime 1 kHz : {rt['achieved_rate_hz']:.1f} states/s received over "
          f"{rt['wall_s']:.1f} s, inter-arrival p50 {rt['inter_arrival_ms']['p50']:.3f} ms, "
          f"p99 {rt['inter_arrival_ms']['p99']:.3f} ms, max {rt['inter_arrival_ms']['max']:.2f} ms,"
          f" sim/wall {rt['sim_time_per_wall_time']:.4f}, sim_node CPU "
          f"{100 * rt['sim_node_cpu_fraction']:.0f}%")
    print(f"lockstep       : {ls['steps_per_second']:.0f} steps/s "
          f"({ls['sim_seconds_per_wall_second']:.2f} sim s per wall s), step period p50 "
          f"{ls['step_period_us']['p50']:.0f} us, p99 {ls['step_period_us']['p99']:.0f} us")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
