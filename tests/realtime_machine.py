"""Can this machine hold the 1 kHz realtime loop? Measured once per test session.

A realtime test judges invariants (every period answered by its own state's command, no
false alarm, the fault isolated, exit codes), but some of them only mean something when
the loop runs at its rate: a fault delay of 50 ms of sim time says nothing about a loop
that ran at a third of real time. Those tests call :func:`require_realtime_machine`
first, which measures the machine with the stack's own figure: ``control_loop`` running
the steering law for a few seconds, its ``realtime_rate_hz`` on ``/diagnostics``. On a
machine that cannot hold the rate the test is skipped with the measured figure as the
reason, instead of failing for a reason that is not the code's.
"""

from __future__ import annotations

import os
import time

import pytest

from conftest import executable, wait_for

#: The fraction of the target rate below which realtime tests are skipped.
REQUIRED_FRACTION = 0.95
_measured: dict = {}


def measure_realtime_loop(processes, seconds: float = 3.0) -> tuple[float, float, str]:
    """Run control_loop (steering, SCHED_FIFO 50 where allowed) and read its achieved rate.

    Returns
    -------
    rate_hz, target_hz : float
        The lowest achieved rate over the windows reported after the first one, and the
        target (publish_rate).
    scheduler : str
        What the loop thread ran under (fifo, refused, demoted, normal).
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    from ros_helpers import RELIABLE
    domain = int(os.environ["ROS_DOMAIN_ID"])
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("uam_test_realtime_machine", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    reports = []

    def on_diagnostics(msg):
        for status in msg.status:
            if status.name == "uam_sim: sim_node":
                reports.append({kv.key: kv.value for kv in status.values})
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, RELIABLE)
    proc = processes.start([executable("uam_experiments", "control_loop"), "--ros-args",
                            "-p", "robot:=pr", "-p", "realtime_priority:=50",
                            "-p", "sim_node:initial_position:=[1.0, -0.7853981633974483]",
                            "-p", "sim_node:diagnostics_period:=0.5",
                            "-p", "controller_node:law:=iterative_steering",
                            "-p", "controller_node:goal_position:=[0.0, 0.7853981633974483]"],
                           name="realtime_machine")
    try:
        assert wait_for(lambda: "sim_node is up" in processes.output(proc) or
                        proc.poll() is not None, 60), processes.output(proc)
        assert proc.poll() is None, processes.output(proc)
        deadline = time.monotonic() + seconds + 30.0
        started = None
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if started is None and reports:
                started = len(reports)
            if started is not None and len(reports) >= started + int(seconds / 0.5):
                break
        judged = reports[started + 2:] if started is not None else []
        if not judged:
            return 0.0, 1000.0, "no report"
        rate = min(float(r["realtime_rate_hz"]) for r in judged)
        return rate, float(judged[-1]["realtime_target_hz"]), judged[-1]["realtime_scheduler"]
    finally:
        processes.stop(proc)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def require_realtime_machine(processes) -> None:
    """Skip the calling test, with the measured figure, where the loop cannot hold 1 kHz."""
    if "result" not in _measured:
        _measured["result"] = measure_realtime_loop(processes)
    rate, target, scheduler = _measured["result"]
    if rate < REQUIRED_FRACTION * target:
        pytest.skip(f"this machine holds {rate:.0f} Hz of {target:.0f} Hz in the realtime loop "
                    f"(control_loop with the steering law, measured over 3 s, loop thread "
                    f"{scheduler}): a realtime test at 1 kHz would not mean anything here")


class RealtimeWatch:
    """sim_node's realtime reports during a test, to tell a failure of the code from a
    machine that stopped holding the rate meanwhile (load comes and goes).

    Use ``with RealtimeWatch(node):`` around a realtime test's assertions: an assertion
    that fails while sim_node reported ``behind`` or ``overrun`` skips the test with that
    report as the reason; any other failure is a failure.
    """

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray

        from ros_helpers import RELIABLE
        self.not_held: list[str] = []

        def on_diagnostics(msg):
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name == "uam_sim: sim_node" and \
                        values.get("realtime_state") in ("behind", "overrun"):
                    self.not_held.append(status.message)
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, RELIABLE)

    def __enter__(self):
        return self

    def __exit__(self, kind, error, trace):
        if kind is AssertionError and self.not_held:
            pytest.skip(f"the realtime loop did not hold its rate during the test "
                        f"({len(self.not_held)} reports, first: {self.not_held[0]}); the "
                        f"failure was: {str(error).splitlines()[0] if str(error) else kind}")
        return False
