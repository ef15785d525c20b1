"""sim_node through ROS: open-loop dynamics, bad commands, lockstep, watchdog, services."""

from __future__ import annotations

import math
import signal

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from scipy.integrate import solve_ivp
from sensor_msgs.msg import JointState

from conftest import executable, wait_for
from realtime_machine import RealtimeWatch
from ros_helpers import RELIABLE, StateLog, diagnostic_values, effort_command, seconds

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

SIM = executable("uam_sim", "sim_node")


def start_sim(processes, *params):
    args = [SIM, "--ros-args"]
    for p in params:
        args += ["-p", p]
    proc = processes.start(args, name="sim_node")
    assert wait_for(lambda: "is up" in processes.output(proc) or proc.poll() is not None, 30), \
        processes.output(proc)
    assert proc.poll() is None, processes.output(proc)
    return proc


def pr_force(t):
    """A smooth open-loop force profile on q1, N."""
    return 3.0 * math.sin(2.0 * t) + 1.5 * math.cos(5.0 * t)


def pr_reference(q0, times, force, b=(0.0, 0.0)):
    """The closed-form P_aR_u model (ERRATA.md), ZOH force per 1 ms, solve_ivp at 1e-11."""
    m1 = m2 = 1.0
    inertia2, d2 = 1.0, 0.5
    j2 = inertia2 + m2 * d2 * d2

    def rhs(t, x, tau):
        q1, q2, v1, v2 = x
        s2, c2 = math.sin(q2), math.cos(q2)
        mass = np.array([[m1 + m2, -m2 * d2 * s2], [-m2 * d2 * s2, j2]])
        rhs_ = np.array([tau + m2 * d2 * c2 * v2 * v2 - b[0] * v1, -b[1] * v2])
        acc = np.linalg.solve(mass, rhs_)
        return [v1, v2, acc[0], acc[1]]

    x = np.array([q0[0], q0[1], 0.0, 0.0])
    out = [x[:2].copy()]
    for k in range(len(times) - 1):
        sol = solve_ivp(rhs, (times[k], times[k + 1]), x, args=(force(times[k]),),
                        method="DOP853", rtol=1e-11, atol=1e-12)
        x = sol.y[:, -1]
        out.append(x[:2].copy())
    return np.array(out)


def lockstep_drive(node, spin_until, steps, effort_of_time, names=("q1",)):
    """Act as a lockstep controller: answer every new state with effort_of_time(t)."""
    log = StateLog()
    pub = node.create_publisher(JointState, "/effort_command", RELIABLE)
    answered = set()

    def on_state(msg):
        log(msg)
        t = seconds(msg.header.stamp)
        if t in answered or len(answered) >= steps:
            return
        answered.add(t)
        pub.publish(effort_command(msg.header.stamp, names, [effort_of_time(t)]))

    node.create_subscription(JointState, "/joint_states", on_state, RELIABLE)
    assert spin_until(lambda: len(answered) >= steps and log.msgs and
                      seconds(log.msgs[-1].header.stamp) >= (steps - 1) * 1e-3 + 5e-4, 90)
    # One state per stamp (the sim re-publishes the current state while it waits).
    unique = {}
    for msg in log.msgs:
        unique.setdefault(seconds(msg.header.stamp), msg)
    ordered = [unique[t] for t in sorted(unique)]
    return ordered


def test_open_loop_force_profile_through_the_node_matches_the_closed_form_model(
        processes, ros_node):
    node, spin_until = ros_node
    start_sim(processes, "robot:=pr", "mode:=lockstep", "initial_position:=[0.2, 0.7]",
              "command_timeout:=5.0")  # a loaded test machine must not trip the watchdog
    states = lockstep_drive(node, spin_until, 1500, pr_force)
    times = np.array([seconds(m.header.stamp) for m in states])
    q = np.array([list(m.position) for m in states])
    np.testing.assert_allclose(np.diff(times), 1e-3, atol=1e-9)
    reference = pr_reference([0.2, 0.7], times, pr_force)
    err = np.max(np.abs(q - reference), axis=1)
    assert err.max() < 1e-6, (np.argmax(err > 1e-6), times[np.argmax(err > 1e-6)], err.max())
    # The robot really moved (the comparison is not trivially of two rests).
    assert np.ptp(q[:, 1]) > 0.05
    efforts = np.array([list(m.effort) for m in states])
    assert np.all(efforts[:, 1] == 0.0)  # passive joint reports no effort


def test_lockstep_runs_with_the_same_inputs_publish_bit_identical_joint_states(
        processes, ros_node):
    node, spin_until = ros_node
    runs = []
    for run in range(2):
        proc = start_sim(processes, "robot:=xyrr", "mode:=lockstep", "command_timeout:=5.0",
                         "initial_position:=[1.0, 1.0, 0.0, 0.3926990816987241]")
        names = ("x",)
        states = lockstep_drive(node, spin_until, 400, lambda t: 5.0 * math.sin(7.0 * t), names)
        runs.append([(m.header.stamp.sec, m.header.stamp.nanosec, tuple(m.position),
                      tuple(m.velocity), tuple(m.effort)) for m in states[:400]])
        assert processes.stop(proc) == 0
        node.destroy_subscription(list(node.subscriptions)[-1])
    assert len(runs[0]) == len(runs[1]) == 400
    assert runs[0] == runs[1]


@pytest.mark.parametrize("case,names,efforts,stamp_offset,reason", [
    ("nan", ["q1"], [float("nan")], 0.0, "not_finite"),
    ("inf", ["q1"], [float("inf")], 0.0, "not_finite"),
    ("unknown joint", ["elbow"], [1.0], 0.0, "unknown_joint"),
    ("passive joint", ["q2"], [1.0], 0.0, "passive_joint"),
    ("length mismatch", ["q1"], [1.0, 2.0], 0.0, "length_mismatch"),
    ("stale", ["q1"], [5.0], -1.0, "stale"),
])
def test_invalid_command_is_rejected_counted_and_does_not_move_the_robot(
        processes, ros_node, case, names, efforts, stamp_offset, reason):
    node, spin_until = ros_node
    proc = start_sim(processes, "robot:=pr", "diagnostics_period:=0.1")
    states, diags = StateLog(), []
    node.create_subscription(JointState, "/joint_states", states, RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, RELIABLE)
    pub = node.create_publisher(JointState, "/effort_command", RELIABLE)
    assert spin_until(lambda: len(states.msgs) > 1200, 30)  # sim time past the stale window
    sent = 0
    while sent < 20:
        last = states.msgs[-1]
        t = seconds(last.header.stamp) + stamp_offset
        stamp = last.header.stamp.__class__(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
        msg = JointState(name=names)
        msg.header.stamp = stamp
        msg.effort = efforts
        pub.publish(msg)
        sent += 1
        spin_until(lambda: False, 0.02)

    def counted():
        return diags and int(diagnostic_values(diags[-1]).get(f"rejected_{reason}", 0)) >= 20

    assert spin_until(counted, 10), [diagnostic_values(d) for d in diags[-1:]]
    q = states.positions
    assert np.all(q == q[0]), f"{case}: the robot moved"
    assert "rejected /effort_command" in processes.output(proc)
    assert int(diagnostic_values(diags[-1])["commands_accepted"]) == 0


def test_watchdog_brakes_within_twice_the_timeout_when_commands_stop_and_says_so(
        processes, ros_node):
    node, spin_until = ros_node
    start_sim(processes, "robot:=pr", "command_timeout:=0.05", "diagnostics_period:=0.5")
    # Timed in wall clock: where the realtime loop did not hold its rate meanwhile, a
    # failure says nothing about the watchdog.
    with RealtimeWatch(node):
        states, diags = StateLog(), []
        node.create_subscription(JointState, "/joint_states", states, RELIABLE)
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, RELIABLE)
        pub = node.create_publisher(JointState, "/effort_command", RELIABLE)
        assert spin_until(lambda: len(states.msgs) > 10, 30)

        def push():
            pub.publish(effort_command(states.msgs[-1].header.stamp, ["q1"], [20.0]))

        deadline = len(states.msgs) + 300
        while len(states.msgs) < deadline:
            push()
            spin_until(lambda: False, 0.005)
        moving = states.msgs[-1]
        assert moving.velocity[0] > 1.0
        stopped_at = seconds(moving.header.stamp)

        def braking_reported():
            return any(diagnostic_values(d).get("watchdog_braking") == "True" for d in diags)

        assert spin_until(braking_reported, 5)
        braking_msg = next(d for d in diags if diagnostic_values(d).get("watchdog_braking") == "True")
        assert "watchdog" in braking_msg.status[0].message
        assert braking_msg.status[0].level == DiagnosticStatusLevel.ERROR
        # The brake acts within 2 x command_timeout: the applied effort opposes the motion.
        def braked():
            return [m for m in states.msgs
                    if seconds(m.header.stamp) > stopped_at and m.effort[0] < 0]

        # (braking may have been reported before the states after stopped_at came in)
        assert spin_until(lambda: bool(braked()), 5), "no braking effort seen"
        assert seconds(braked()[0].header.stamp) - stopped_at < 2 * 0.05 + 0.02
        assert spin_until(lambda: abs(states.msgs[-1].velocity[0]) < 1e-3, 10)


class DiagnosticStatusLevel:
    ERROR = b"\x02"


def call(node, spin_until, srv_type, name, request):
    client = node.create_client(srv_type, name)
    assert spin_until(client.service_is_ready, 20)
    future = client.call_async(request)
    assert spin_until(future.done, 20)
    return future.result()


def test_fault_and_reset_services_reject_bad_requests_naming_the_field_and_change_nothing(
        processes, ros_node):
    from uam_msgs.srv import InjectFault, ResetSim
    node, spin_until = ros_node
    # (commands stamped with the newest state this node has read: on a loaded machine it
    # reads the 1 kHz stream late, and the default 20 ms would call them stale)
    start_sim(processes, "robot:=pr_full", "initial_position:=[0.5, 0.25]",
              "max_command_age:=2.0", "command_timeout:=2.0")
    states = StateLog()
    node.create_subscription(JointState, "/joint_states", states, RELIABLE)
    bad_faults = [
        (dict(joint_name="q9", kind=1, at_once=True), "joint_name"),
        (dict(joint_name="q2", kind=7, at_once=True), "kind"),
        (dict(joint_name="q2", kind=2, fraction=1.5, at_once=True), "fraction"),
        (dict(joint_name="q2", kind=1, at_once=False, at_time=float("nan")), "at_time"),
    ]
    for fields, needle in bad_faults:
        response = call(node, spin_until, InjectFault, "/sim/inject_fault",
                        InjectFault.Request(**fields))
        assert not response.success and needle in response.message, (fields, response.message)
    bad_resets = [
        (dict(positions=[1.0]), "positions"),
        (dict(joint_names=["q1", "nope"], positions=[0.0, 0.0]), "joint_names[1]"),
        (dict(positions=[float("nan"), 0.0]), "positions[0]"),
        (dict(positions=[100.0, 0.0]), "q[0]"),
        (dict(positions=[0.0, 0.0], velocities=[1.0]), "velocities"),
    ]
    for fields, needle in bad_resets:
        response = call(node, spin_until, ResetSim, "/sim/reset", ResetSim.Request(**fields))
        assert not response.success and needle in response.message, (fields, response.message)
    assert spin_until(lambda: len(states.msgs) > 5, 10)
    np.testing.assert_allclose(states.msgs[-1].position, [0.5, 0.25], atol=1e-12)

    ok = call(node, spin_until, ResetSim, "/sim/reset",
              ResetSim.Request(positions=[-1.0, 2.0], velocities=[0.0, 0.5]))
    assert ok.success, ok.message
    # (This node may still be taking states published before the reset: wait for a new one.)
    assert spin_until(lambda: abs(states.msgs[-1].position[0] - (-1.0)) < 1e-3, 10)
    assert states.msgs[-1].velocity[1] != 0.0

    fault = call(node, spin_until, InjectFault, "/sim/inject_fault",
                 InjectFault.Request(joint_name="q2", kind=InjectFault.Request.TORQUE_LOSS,
                                     at_once=True))
    assert fault.success, fault.message
    pub = node.create_publisher(JointState, "/effort_command", RELIABLE)

    def applied():
        pub.publish(effort_command(states.msgs[-1].header.stamp, ["q1", "q2"], [1.0, 2.0]))
        return states.msgs[-1].effort[0] == pytest.approx(1.0)

    assert spin_until(applied, 20), states.msgs[-1].effort
    assert states.msgs[-1].effort[1] == 0.0  # torque loss: nothing applied on q2


def test_sim_node_exits_0_on_sigint(processes):
    proc = start_sim(processes, "robot:=xyrr")
    assert processes.stop(proc, signal.SIGINT, timeout=2.0) == 0
