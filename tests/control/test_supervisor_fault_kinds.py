"""The supervisor through ROS after a partial loss and a stuck actuator (lockstep, so that
the supervisor pairs states and commands exactly): the controller is told the derating,
/faults carries the stuck effort, and a stuck actuator's refusal reaches the goal's result,
/supervisor/state and /diagnostics."""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ros_helpers import RELIABLE
from test_supervisor_node import result_of, send_goal, start_stack, \
    wait_until_the_supervisor_sees_the_stack

# (lockstep: a 10 s motion takes ~50 s here and several times that on a slow machine;
# the results are waited for while the sim time advances)
pytestmark = [pytest.mark.ros, pytest.mark.timeout(1800)]

SUPERVISOR = "uam_control: supervisor_node"
#: /controller/command is transient local; every command, not only the last, is wanted.
COMMANDS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
GOAL = [0.0, math.pi / 4]


def start_goal_and_fault(node, spin_until, seen, kind, fraction=0.0):
    """A regulate goal under computed torque (a 10 s motion), the fault 3 s of sim time
    after the goal started, while the robot moves (in lockstep the simulator runs,
    holding, before the goal, so the fault is armed from the goal's first command on;
    the 3 s leave room for a slow service reply on a loaded machine)."""
    from uam_msgs.action import Regulate
    from uam_msgs.srv import InjectFault
    client = node.create_client(InjectFault, "/sim/inject_fault")
    assert spin_until(client.service_is_ready, 20)
    _, handle = send_goal(node, spin_until, Regulate, "/regulate", Regulate.Goal(positions=GOAL))
    assert spin_until(lambda: any(s.law == "computed_torque" for s in seen["status"]), 20)
    started = next(s for s in seen["status"] if s.law == "computed_torque").header.stamp
    at_time = started.sec + 1e-9 * started.nanosec + 3.0
    reply = client.call_async(InjectFault.Request(joint_name="q2", kind=kind,
                                                  fraction=fraction, at_time=at_time))
    assert spin_until(reply.done, 10) and reply.result().success, reply.result().message
    assert reply.result().onset_time == pytest.approx(at_time)
    assert seen["faults"] == []
    return handle, at_time


def sim_time(seen) -> float:
    """The newest controller status's sim time, s (0 before any)."""
    if not seen["status"]:
        return 0.0
    stamp = seen["status"][-1].header.stamp
    return stamp.sec + 1e-9 * stamp.nanosec


def subscribe(node, spin_until):
    """Every topic the test reads, matched before the fault: /faults is volatile, a report
    published before discovery completes would be lost."""
    from uam_msgs.msg import ActuatorFault, ControllerCommand, ControllerStatus, \
        SupervisorState
    seen = {"faults": [], "commands": [], "status": [], "supervisor": [], "diagnostics": []}
    subs = [
        node.create_subscription(ActuatorFault, "/faults", seen["faults"].append, RELIABLE),
        node.create_subscription(ControllerCommand, "/controller/command",
                                 seen["commands"].append, COMMANDS),
        node.create_subscription(ControllerStatus, "/controller/status",
                                 seen["status"].append, RELIABLE),
        node.create_subscription(SupervisorState, "/supervisor/state",
                                 seen["supervisor"].append, RELIABLE),
        node.create_subscription(DiagnosticArray, "/diagnostics", seen["diagnostics"].append,
                                 RELIABLE)]
    assert spin_until(lambda: all(s.get_publisher_count() > 0 for s in subs), 30), \
        [(s.topic_name, s.get_publisher_count()) for s in subs]
    return seen


def test_a_partial_loss_is_sent_to_the_controller_as_a_derating_and_the_goal_is_reached(
        processes, ros_node):
    from uam_msgs.action import Regulate
    from uam_msgs.msg import ActuatorFault
    from uam_msgs.srv import InjectFault
    node, spin_until = ros_node
    start_stack(processes, robot="pr_full", mode="lockstep",
                supervisor_params=("regulate_duration:=10.0",))
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    seen = subscribe(node, spin_until)
    handle, onset = start_goal_and_fault(node, spin_until, seen, InjectFault.Request.PARTIAL,
                                         0.5)
    result = result_of(spin_until, handle, timeout=1500, progress=lambda: sim_time(seen))
    faults = seen["faults"]
    # (/faults and the action's result are two topics: either may arrive first)
    spin_until(lambda: bool(faults), 10)
    assert [(f.joint_name, f.kind) for f in faults] == [("q2", ActuatorFault.KIND_PARTIAL)], \
        ([f.message for f in faults], result.message)
    assert math.isnan(faults[0].stuck_effort) and faults[0].detection_time >= onset
    assert result.success, result.message
    derated = [c for c in seen["commands"] if c.derated_joints]
    assert derated, [(c.law, c.derated_joints) for c in seen["commands"]]
    assert derated[0].law == "computed_torque" and list(derated[0].derated_joints) == ["q2"]
    assert derated[0].delivered_fractions[0] == pytest.approx(faults[0].delivered_fraction)
    assert list(derated[0].passive_joints) == []


def test_a_stuck_actuator_gives_the_goal_up_and_says_why_everywhere(processes, ros_node):
    from uam_msgs.action import Regulate
    from uam_msgs.msg import ActuatorFault
    from uam_msgs.srv import InjectFault
    node, spin_until = ros_node
    start_stack(processes, robot="pr_full", mode="lockstep",
                supervisor_params=("regulate_duration:=10.0",))
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    seen = subscribe(node, spin_until)
    handle, onset = start_goal_and_fault(node, spin_until, seen, InjectFault.Request.STUCK)
    result = result_of(spin_until, handle, timeout=1500, progress=lambda: sim_time(seen))
    faults = seen["faults"]
    # (/faults and the action's result are two topics: either may arrive first)
    spin_until(lambda: bool(faults), 10)
    # (the first estimate is from a short window: the monitor checks the joint against
    # it and may report it again with a refined effort)
    assert faults and {(f.joint_name, f.kind) for f in faults} == \
        {("q2", ActuatorFault.KIND_STUCK)}, ([f.message for f in faults], result.message)
    first = faults[0].stuck_effort
    assert faults[0].detection_time >= onset
    assert math.isfinite(first) and first != 0.0
    assert not result.success and f"q2 is stuck at {first:+.3g} N m" in result.message, \
        result.message
    assert "no rest configuration" in result.message
    assert all(f.new_law == "hold" for f in faults)
    assert spin_until(lambda: seen["status"] and seen["status"][-1].law == "hold", 10)
    spin_until(lambda: False, 1.0)       # any refined report is in by now
    said = f"q2 is stuck at {seen['faults'][-1].stuck_effort:+.3g} N m"
    assert spin_until(lambda: any(said in m.message and m.phase == "fault"
                                  for m in seen["supervisor"]), 10)

    def diagnosed():
        return any(s.name == SUPERVISOR and said in s.message
                   for d in seen["diagnostics"] for s in d.status)
    assert spin_until(diagnosed, 10)
    # A new goal is refused for the same reason.
    from rclpy.action import ActionClient
    client = ActionClient(node, Regulate, "/regulate")
    sent = client.send_goal_async(Regulate.Goal(positions=GOAL))
    assert spin_until(sent.done, 20)
    refused = result_of(spin_until, sent.result())
    assert not refused.success and said in refused.message, refused.message
