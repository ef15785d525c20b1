"""A realtime loop that cannot keep its period says so, gives up SCHED_FIFO, and still stops.

The loops are made to overrun whatever the machine: 1000 physics steps of 1 us per 1 ms
period cost several ms of MuJoCo on any machine of this kind. Two of them, one per core
at SCHED_FIFO 50, is what once starved a 2-core machine (signals included).
"""

from __future__ import annotations

import signal
import subprocess
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from conftest import executable, wait_for
from ros_helpers import RELIABLE
from test_realtime_priority import can_use_fifo

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

OVERRUNNING_SIM = ["-p", "robot:=pr", "-p", "mode:=realtime", "-p", "physics_dt:=0.000001",
                   "-p", "realtime_priority:=50", "-p", "diagnostics_period:=0.2"]


def start_overrunning_sims(processes, count):
    procs = [processes.start([executable("uam_sim", "sim_node"), "--ros-args",
                              *OVERRUNNING_SIM, "-r", f"__node:=sim_node_{k}"]
                             if k else
                             [executable("uam_sim", "sim_node"), "--ros-args", *OVERRUNNING_SIM],
                             name=f"sim_node_{k}") for k in range(count)]
    for proc in procs:
        assert wait_for(lambda: "is up" in processes.output(proc) or proc.poll() is not None,
                        60), processes.output(proc)
        assert proc.poll() is None, processes.output(proc)
    return procs


def stop_within(procs, seconds):
    """One SIGINT to each (a second one would end a node at once); exit codes within
    ``seconds`` (None for a process still running), and the time taken."""
    sent = time.monotonic()
    for proc in procs:
        proc.send_signal(signal.SIGINT)
    codes = []
    for proc in procs:
        try:
            codes.append(proc.wait(timeout=max(0.01, sent + seconds - time.monotonic())))
        except subprocess.TimeoutExpired:
            codes.append(None)
    return codes, time.monotonic() - sent


@pytest.mark.skipif(not can_use_fifo(), reason="this machine refuses SCHED_FIFO")
def test_two_overrunning_fifo_loops_exit_0_within_2_s_of_sigint_at_once(processes):
    procs = start_overrunning_sims(processes, 2)
    codes, took = stop_within(procs, 2.0)
    assert codes == [0, 0], (codes, took, [processes.output(p)[-2000:] for p in procs])


@pytest.mark.skipif(not can_use_fifo(), reason="this machine refuses SCHED_FIFO")
def test_an_overrunning_fifo_loop_leaves_fifo_reports_overrun_and_exits_0_on_sigint(
        processes, ros_node):
    node, spin_until = ros_node
    (proc,) = start_overrunning_sims(processes, 1)
    seen = []

    def on_diagnostics(msg):
        for status in msg.status:
            if status.name == "uam_sim: sim_node":
                seen.append((status.level, status.message,
                             {kv.key: kv.value for kv in status.values}))
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, RELIABLE)
    assert spin_until(lambda: sum(v["realtime_state"] == "overrun" for _, _, v in seen) >= 3,
                      30), seen[-3:]
    level, message, values = [s for s in seen if s[2]["realtime_state"] == "overrun"][-1]
    assert level == b"\x02"
    assert message.startswith("realtime overrun: ") and "of 1000 Hz" in message
    assert float(values["realtime_rate_hz"]) < 800.0
    log = processes.output(proc)
    assert "cannot keep its period" in log
    # Under FIFO it either gave FIFO up, or something else (the kernel's RT throttling, a
    # CPU quota) held it within its budget: either way it cannot starve the machine.
    if values["realtime_scheduler"] == "demoted":
        assert "back to the normal scheduler" in log
    else:
        assert values["realtime_scheduler"] == "fifo", values
        assert float(values["realtime_cpu_share"]) <= 0.8, values
    codes, took = stop_within([proc], 2.0)
    assert codes == [0], (took, processes.output(proc)[-2000:])
