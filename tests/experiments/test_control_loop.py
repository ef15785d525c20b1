"""control_loop: the simulator and the controller in one process answer every state in time."""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from conftest import executable, wait_for
from ros_helpers import RELIABLE

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

STEERING = ["-p", "robot:=pr", "-p", "sim_node:initial_position:=[1.0, -0.7853981633974483]",
            "-p", "sim_node:diagnostics_period:=0.2",
            "-p", "controller_node:law:=iterative_steering",
            "-p", "controller_node:goal_position:=[0.0, 0.7853981633974483]"]


def sim_diagnostics_until(node, spin_until, enough, timeout=60.0):
    """sim_node's /diagnostics values until ``enough(first, last)`` holds."""
    seen = []

    def on_diagnostics(msg):
        for status in msg.status:
            if status.name == "uam_sim: sim_node":
                seen.append({kv.key: kv.value for kv in status.values})
    sub = node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, RELIABLE)
    assert spin_until(lambda: len(seen) >= 2 and enough(seen[0], seen[-1]), timeout), seen[-1:]
    node.destroy_subscription(sub)
    return seen


def periods_between(first, last) -> int:
    return int(last["periods"]) - int(first["periods"])


def test_every_period_steps_with_the_command_of_the_state_it_starts_from(processes, ros_node):
    # Through DDS a command lands 1-5 periods late here; in one process it is asked for
    # on the loop thread before the next step, whatever the machine load or speed: not
    # a timing figure (those are in bench/) but the layout's invariant, so the test
    # waits for 500 periods however long they take.
    node, spin_until = ros_node
    proc = processes.start([executable("uam_experiments", "control_loop"), "--ros-args",
                            *STEERING], name="control_loop")
    assert wait_for(lambda: processes.output(proc).count("is up") == 2 or
                    proc.poll() is not None, 40), processes.output(proc)
    first, *_, last = sim_diagnostics_until(
        node, spin_until, lambda first, last: periods_between(first, last) >= 500)
    periods = periods_between(first, last)
    on_time = int(last["on_time_periods"]) - int(first["on_time_periods"])
    assert on_time == periods
    assert int(last["watchdog_trips"]) == 0
    assert proc.poll() is None


def test_lockstep_is_refused_by_name(processes):
    proc = processes.start([executable("uam_experiments", "control_loop"), "--ros-args",
                            *STEERING, "-p", "sim_node:mode:=lockstep"], name="control_loop")
    assert wait_for(lambda: proc.poll() is not None, 40), processes.output(proc)
    assert proc.returncode == 1
    assert "parameter 'mode'" in processes.output(proc)
