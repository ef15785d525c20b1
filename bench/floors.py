"""The floors every figure is compared to: what the machine is, measured in the same run.

* ``mujoco_step_rate``: ``mj_step`` of the robot's model in a tight loop (steps/s).
* ``ping_pong``: two processes, the same message (``sensor_msgs/JointState`` of the robot),
  executor and QoS (reliable, depth 1) as the lockstep loop; one publishes, the other answers,
  one message in flight: the round trip is the floor of a lockstep period through DDS.
* ``python_floor``: a fixed loop of pure-Python float arithmetic and small-array numpy calls,
  shaped like a control tick (the per-tick compute figures are Python-bound): us per
  iteration, the unit the compute-per-tick figures are quoted in.

``bench/run_all.py`` measures all of them at the start and again at the end of a run
(``bench/report.py`` says how far they moved and quotes every figure as a ratio to them).
"""

from __future__ import annotations

import math
import os
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import Children, percentiles  # noqa: E402

RESPONDER = textwrap.dedent("""
    import os, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('pong')
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, '/bench/pong', qos)
    def on_ping(msg):
        msg.effort = [0.0]
        pub.publish(msg)
    node.create_subscription(JointState, '/bench/ping', on_ping, qos)
    if os.environ.get('UAM_EXECUTOR') == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    else:
        executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    print('pong is up', flush=True)
    try:
        while rclpy.ok():  # EventsExecutor.spin() delivers nothing here; spin_once() works
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    rclpy.try_shutdown()
""")


def mujoco_step_rate(robot_name: str, seconds: float = 2.0) -> float:
    import mujoco

    from uam_sim.mjcf import build_mjcf
    from uam_common.robot_spec import load_robot

    model = mujoco.MjModel.from_xml_string(build_mjcf(load_robot(robot_name)))
    data = mujoco.MjData(model)
    data.qvel[:] = 0.3
    count = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(1000):
            mujoco.mj_step(model, data)
        count += 1000
    return count / (time.perf_counter() - start)


def _python_work(n: int, x: np.ndarray, y: np.ndarray) -> float:
    """``n`` iterations of a fixed workload: Horner polynomials, math calls and branches on
    Python floats (as the steering law's shape polynomials), then a few small-array numpy
    calls with ``out=`` (as the controller core's saturation and checks)."""
    acc = 0.0
    for k in range(n):
        c = _pure_python_part(1e-3 * (k & 1023))
        np.multiply(x, c, out=y)
        np.minimum(np.maximum(y, -1.0, out=y), 1.0, out=y)
        acc += c if math.isfinite(float(y.sum())) else 0.0
    return acc


def _pure_python_part(t: float) -> float:
    c = 0.0
    for j in range(6):
        u = t + 0.1 * j
        s = u * (0.5 + u * (-0.25 + u * (0.125 + u * (-0.0625 + u * 0.03125))))
        c += math.sin(s) * math.cos(u) + math.sqrt(1.0 + u * u)
    return 1.5 if c > 1.5 else c


def python_floor(seconds: float = 1.0, batch: int = 2000) -> dict:
    """Median time of one iteration of ``_python_work`` over batches (us), with its
    pure-Python and numpy parts apart (us per iteration, each also a batch median)."""
    x = np.array([0.1, -0.2, 0.3, -0.4])
    y = np.empty(4)
    _python_work(batch, x, y)  # warm-up
    per_iteration = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        start = time.perf_counter()
        _python_work(batch, x, y)
        per_iteration.append((time.perf_counter() - start) / batch)

    def pure(n):
        acc = 0.0
        for k in range(n):
            acc += _pure_python_part(1e-3 * (k & 1023))
        return acc

    def small_numpy(n):
        for _ in range(n):
            np.multiply(x, 0.5, out=y)
            np.minimum(np.maximum(y, -1.0, out=y), 1.0, out=y)
            float(y.sum())

    parts = {}
    for name, fn in (("pure_python_us", pure), ("numpy_us", small_numpy)):
        times = []
        for _ in range(5):
            start = time.perf_counter()
            fn(batch)
            times.append((time.perf_counter() - start) / batch)
        parts[name] = 1e6 * float(np.median(times))
    stats = percentiles(per_iteration, 1e6)
    return {"tick_us": stats["p50"], "tick_min_us": float(1e6 * min(per_iteration)),
            "batches": stats["n"], "iterations_per_batch": batch} | parts


def ping_pong(children: Children, executor: str = "single", count: int = 3000) -> dict:
    """Round trip of one JointState through another process, one in flight at a time."""
    env = {"UAM_EXECUTOR": executor}
    proc = children.start([sys.executable, "-c", RESPONDER], f"pong_{executor}", env=env)
    try:  # the responder goes with this measurement, whatever happens in it
        return _ping_pong(children, proc, executor, count)
    finally:
        children.stop(proc)


def _ping_pong(children: Children, proc, executor: str, count: int) -> dict:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    children.wait_up(proc)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("ping", context=context)
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, "/bench/ping", qos)
    got = []
    node.create_subscription(JointState, "/bench/pong", lambda m: got.append(m), qos)
    if executor == "events":
        from rclpy.experimental import EventsExecutor
        exe = EventsExecutor(context=context)
    else:
        exe = rclpy.executors.SingleThreadedExecutor(context=context)
    exe.add_node(node)
    msg = JointState(name=["q1", "q2"], position=[0.0, 0.0], velocity=[0.0, 0.0],
                     effort=[0.0, 0.0])
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() == 0 or node.count_publishers("/bench/pong") == 0:
        exe.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise RuntimeError("ping-pong peers did not match")
    rtts = []
    for k in range(count + 100):
        msg.header.stamp.nanosec = k
        got.clear()
        start = time.perf_counter()
        pub.publish(msg)
        while not got:
            exe.spin_once(timeout_sec=0.5)
            if time.perf_counter() - start > 2.0:
                break
        if got and k >= 100:  # warm-up excluded
            rtts.append(time.perf_counter() - start)
    exe.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)
    stats = percentiles(rtts, 1e6)
    stats["floor_steps_per_second"] = 1e6 / stats["p50"]
    stats["lost"] = count - len(rtts)
    return stats


if __name__ == "__main__":
    from common import isolate
    isolate()
    with Children(Path("log") / "bench_floors") as kids:
        print({"pr": mujoco_step_rate("pr"), "xyrr": mujoco_step_rate("xyrr")})
        print(python_floor())
        print(ping_pong(kids, os.environ.get("UAM_EXECUTOR", "single")))
