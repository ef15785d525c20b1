"""The supervisor through ROS: goals refused by field, cancel to hold, lost nodes reported."""

from __future__ import annotations

import math
import signal
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.action import ActionClient
from sensor_msgs.msg import JointState

from conftest import executable, wait_for
from realtime_machine import RealtimeWatch, require_realtime_machine
from ros_helpers import RELIABLE, StateLog, diagnostic_values, wait_progressing

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]


def start_stack(processes, robot="pr", mode="realtime", initial="[1.0, -0.7853981633974483]",
                command_timeout="0.05", fault_detection=True, composed=False,
                supervisor_params=(), overrun_policy="warn"):
    """Sim, controller and supervisor. ``fault_detection=False`` for tests of something
    else: in realtime with the nodes apart the detector can still raise a false alarm
    when the simulator is starved (README "Known limits"), which would end their goals for
    the wrong reason. ``composed``: the simulator and the controller in one process
    (control_loop, SCHED_FIFO), so that the supervisor pairs states and commands exactly.
    ``overrun_policy`` (the supervisor's ``realtime_overrun_policy``): ``warn`` by default
    for the same reason: on a loaded machine the realtime nodes may report an overrun,
    which would refuse or end the goals of a test of something else
    (``test_supervisor_reset.py`` tests the policy that aborts)."""
    sim = [f"robot:={robot}", f"mode:={mode}", f"initial_position:={initial}",
           f"command_timeout:={command_timeout}"]
    controller = [f"robot:={robot}"]
    supervisor = [f"robot:={robot}", "state_publish_rate:=20.0",
                  f"fault_detection.enabled:={'true' if fault_detection else 'false'}",
                  f"realtime_overrun_policy:={overrun_policy}", *supervisor_params]
    if composed:
        loop = ([f"sim_node:{p}" for p in sim] + [f"controller_node:{p}" for p in controller]
                + ["realtime_priority:=50"])
        supervisor += ["fault_detection.command_lag:=0", "fault_detection.pairing_margin:=0.0"]
        layout = [("uam_experiments", "control_loop", loop)]
    else:
        layout = [("uam_sim", "sim_node", sim), ("uam_control", "controller_node", controller)]
    procs = {}
    for package, name, params in layout + [("uam_control", "supervisor_node", supervisor)]:
        args = [executable(package, name), "--ros-args"]
        for p in params:
            args += ["-p", p]
        procs[name] = processes.start(args, name=name)
    for name, proc in procs.items():
        up = "sim_node is up" if name == "control_loop" else "is up"
        assert wait_for(lambda: up in processes.output(proc) or proc.poll() is not None,
                        40), processes.output(proc)
        assert proc.poll() is None, processes.output(proc)
    return procs


def wait_until_the_supervisor_sees_the_stack(node, spin_until, timeout=30.0):
    """Discovery can take seconds on a loaded machine: a goal sent before the supervisor
    has matched /joint_states, /effort_command and /controller/status is refused (no
    state) or aborted (controller not commanding), which is right but not what a test of
    something else wants."""
    from uam_msgs.msg import SupervisorState
    seen = []
    sub = node.create_subscription(SupervisorState, "/supervisor/state", seen.append,
                                   RELIABLE)
    ok = spin_until(lambda: any(m.joint_states_ok and m.controller_ok for m in seen),
                    timeout)
    node.destroy_subscription(sub)
    assert ok, "the supervisor never reported joint states and controller both ok"


def send_goal(node, spin_until, action_type, name, goal, timeout=30.0):
    client = ActionClient(node, action_type, name)
    assert spin_until(client.server_is_ready, 30)
    sent = client.send_goal_async(goal)
    assert spin_until(sent.done, 20)
    handle = sent.result()
    assert handle.accepted
    return client, handle


def result_of(spin_until, handle, timeout=30.0, progress=None, stall=30.0):
    """The goal's result, waited for ``timeout`` s; with ``progress`` (a callable that
    grows while the run advances: the sim time seen so far, s, or a
    :class:`ros_helpers.SimProgress`), as long as it keeps growing: a lockstep run goes
    at the machine's pace, and only a run that stopped advancing for ``stall`` s of wall
    time has failed (``timeout`` is then only a guard against a run that never ends)."""
    future = handle.get_result_async()
    if progress is None:
        assert spin_until(future.done, timeout)
        return future.result().result
    wait_progressing(spin_until, future.done, progress, "the goal's result", stall=stall,
                     timeout=timeout)
    return future.result().result


def test_bad_goals_end_at_once_with_success_false_and_a_message_naming_the_field(
        processes, ros_node):
    from uam_msgs.action import Regulate, TrackTrajectory
    node, spin_until = ros_node
    start_stack(processes)
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    states = StateLog()
    node.create_subscription(JointState, "/joint_states", states, RELIABLE)
    assert spin_until(lambda: len(states.msgs) > 20, 20)
    cases = [
        (Regulate, "/regulate", Regulate.Goal(positions=[math.nan, 0.0]), "positions"),
        (Regulate, "/regulate", Regulate.Goal(positions=[math.inf, 0.0]), "positions"),
        (Regulate, "/regulate", Regulate.Goal(positions=[0.0]), "positions"),
        (Regulate, "/regulate", Regulate.Goal(joint_names=["q1", "wrist"],
                                              positions=[0.0, 0.0]), "joint_names[1]"),
        (Regulate, "/regulate", Regulate.Goal(positions=[99.0, 0.0]), "unreachable"),
        (Regulate, "/regulate", Regulate.Goal(positions=[0.0, 0.0], timeout=-1.0), "timeout"),
        (TrackTrajectory, "/track", TrackTrajectory.Goal(positions=[0.0, 0.0], duration=-1.0),
         "duration"),
        (TrackTrajectory, "/track", TrackTrajectory.Goal(positions=[0.0, 0.0], duration=5.0),
         "/regulate"),
    ]
    before = states.positions[-1].copy()
    for action_type, name, goal, needle in cases:
        _, handle = send_goal(node, spin_until, action_type, name, goal)
        result = result_of(spin_until, handle)
        assert not result.success, needle
        assert needle in result.message, (needle, result.message)
    # Nothing moved: the controller was never told to run anything.
    assert spin_until(lambda: False, 0.3) is False
    assert max(abs(a - b) for a, b in zip(states.positions[-1], before)) < 1e-9


def test_cancel_brings_the_robot_to_a_hold_of_the_actuated_joint(processes, ros_node):
    from uam_msgs.action import Regulate
    from uam_msgs.msg import ControllerStatus, SupervisorState
    node, spin_until = ros_node
    start_stack(processes, fault_detection=False)
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    status, supervisor = [], []
    node.create_subscription(ControllerStatus, "/controller/status", status.append, RELIABLE)
    node.create_subscription(SupervisorState, "/supervisor/state", supervisor.append, RELIABLE)
    _, handle = send_goal(node, spin_until, Regulate, "/regulate",
                          Regulate.Goal(positions=[0.0, math.pi / 4]))
    assert spin_until(lambda: status and status[-1].law == "iterative_steering", 20), \
        "\n".join(processes.output(p) for p in processes.children.children)
    assert spin_until(lambda: False, 1.0) is False
    cancel = handle.cancel_goal_async()
    assert spin_until(cancel.done, 10)
    result = result_of(spin_until, handle)
    assert not result.success and "cancel" in result.message
    assert spin_until(lambda: status and status[-1].law == "hold", 10)
    assert spin_until(lambda: supervisor and supervisor[-1].phase == "hold", 10)
    assert spin_until(lambda: abs(status[-1].feedback_velocity[0]) < 1e-2, 10)


def test_a_killed_controller_engages_the_sim_watchdog_and_the_supervisor_reports_it(
        processes, ros_node):
    # One retry with a fresh stack: after a SIGKILL Fast DDS now and then stalls the
    # surviving processes for tens of ms to seconds (README "Known limits"), which can
    # delay the brake past the bound measured here. Every check holds on each attempt.
    try:
        killed_controller_run(processes, ros_node)
    except AssertionError as first:
        print(f"first attempt failed, retrying with a fresh stack: {first}")
        processes.close()
        processes.children.children.clear()
        killed_controller_run(processes, ros_node)


def killed_controller_run(processes, ros_node):
    from uam_msgs.action import Regulate
    from uam_msgs.msg import SupervisorState
    node, spin_until = ros_node
    procs = start_stack(processes, command_timeout="0.05", fault_detection=False)
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    states, commands, diagnostics, supervisor = StateLog(), StateLog(), [], []
    node.create_subscription(JointState, "/joint_states", states, RELIABLE)
    node.create_subscription(JointState, "/effort_command", commands, RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, RELIABLE)
    node.create_subscription(SupervisorState, "/supervisor/state", supervisor.append, RELIABLE)
    _, handle = send_goal(node, spin_until, Regulate, "/regulate",
                          Regulate.Goal(positions=[0.0, math.pi / 4]))
    # Kill during the alignment (q1 moving fast for ~2 s after the goal starts).
    assert spin_until(lambda: len(commands.msgs) > 300 and
                      any(abs(m.velocity[0]) > 0.05 for m in states.msgs[-100:]), 30), (
        f"{len(commands.msgs)} commands, last states {states.msgs[-1:]}, supervisor "
        f"{supervisor[-1:]}\n"
        + "\n".join(processes.output(p) for p in processes.children.children))
    killed_at = time.monotonic()
    procs["controller_node"].send_signal(signal.SIGKILL)

    def sim_braking():
        return any(d.status[0].name == "uam_sim: sim_node" and
                   diagnostic_values(d).get("watchdog_braking") == "True" for d in diagnostics)

    assert spin_until(sim_braking, 10)
    # This node may lag the 1 kHz streams: drain them to well after the last command, whose
    # stamp (sim time) is when the controller stopped.
    assert spin_until(lambda: states.times[-1] > commands.times[-1] + 0.5, 20)
    last_command = commands.times[-1]
    damping = 20.0  # sim_node's brake_damping default
    braked = [t for t, e, v in zip(states.times, states.efforts[:, 0], states.velocities[:, 0])
              if t > last_command and abs(v) > 1e-3 and abs(e + damping * v) < 1e-6]
    silence = states.longest_silence(killed_at)
    assert braked, ("no braking effort after the controller died", silence)
    assert braked[0] - last_command <= 2 * 0.05 + 0.002, (braked[0] - last_command, silence)
    result = result_of(spin_until, handle, timeout=20)
    assert not result.success
    # Fast DDS sometimes stalls the surviving processes for a second or more while it
    # handles a participant that died (seen here: the simulator published nothing for
    # 0.5-3 s after the kill). When the supervisor saw no state for its state_timeout, it
    # says so, rightly; this node must then have seen that silence too.
    assert "lost controller" in result.message or (
        "lost joint states" in result.message and silence > 0.4), (
        result.message, silence,
        "\n".join(processes.output(p) for p in processes.children.children))
    assert spin_until(lambda: supervisor and not supervisor[-1].controller_ok and
                      supervisor[-1].phase == "fault", 10)


def test_lost_joint_states_are_reported_by_the_supervisor(processes, ros_node):
    from uam_msgs.msg import SupervisorState
    node, spin_until = ros_node
    procs = start_stack(processes)
    supervisor, diagnostics = [], []
    node.create_subscription(SupervisorState, "/supervisor/state", supervisor.append, RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, RELIABLE)
    assert spin_until(lambda: supervisor and supervisor[-1].joint_states_ok, 20)
    procs["sim_node"].send_signal(signal.SIGKILL)
    assert spin_until(lambda: not supervisor[-1].joint_states_ok, 10)

    def reported():
        return any(d.status[0].name == "uam_control: supervisor_node" and
                   d.status[0].level == b"\x02" for d in diagnostics)

    assert spin_until(reported, 10)


def test_a_supervisor_stopped_for_a_while_judges_the_queued_streams_not_a_lost_robot(
        processes, ros_node):
    # A loaded machine starves the supervisor's executor (the CI failure of 2026-12-23:
    # 0.34 s). The states kept coming meanwhile and are queued: on resuming, the
    # supervisor must not call the robot or the controller lost, and it says it stalled.
    from uam_msgs.msg import SupervisorState
    node, spin_until = ros_node
    procs = start_stack(processes, composed=True)
    supervisor, diagnostics = [], []
    node.create_subscription(SupervisorState, "/supervisor/state", supervisor.append, RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, RELIABLE)
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    spin_until(lambda: False, 1.0)
    proc = procs["supervisor_node"]
    proc.send_signal(signal.SIGSTOP)
    try:
        time.sleep(0.8)
    finally:
        proc.send_signal(signal.SIGCONT)
    seen = len(supervisor)
    spin_until(lambda: False, 3.0)
    after = supervisor[seen:]
    assert len(after) > 20
    assert all(m.joint_states_ok and m.controller_ok and m.phase == "idle" for m in after), \
        [(m.phase, m.joint_states_ok, m.controller_ok, m.message) for m in after
         if not (m.joint_states_ok and m.controller_ok)][:3]
    stalls = [float(diagnostic_values(d).get("stalled_s", "0")) for d in diagnostics
              if d.status[0].name == "uam_control: supervisor_node"]
    assert max(stalls, default=0.0) >= 0.3, stalls
    assert "did not run for" in processes.output(proc)


def test_a_goal_on_a_quadrant_boundary_runs_its_approach_law_in_the_controller_node(
        processes, ros_node):
    # (the offline runner builds laws without the node: the node once took the approach's
    # plan for a DFL trajectory to publish, and refused every such goal)
    from uam_msgs.action import Regulate
    from uam_msgs.msg import ControllerStatus
    node, spin_until = ros_node
    start_stack(processes, initial="[0.0, 1.5707963267948966]", fault_detection=False)
    statuses = []
    node.create_subscription(ControllerStatus, "/controller/status", statuses.append,
                             RELIABLE)
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    _, handle = send_goal(node, spin_until, Regulate, "/regulate",
                          Regulate.Goal(positions=[0.5, math.pi / 2]))
    assert spin_until(lambda: any(m.law == "iterative_steering" for m in statuses), 20)
    spin_until(lambda: False, 2.0)
    running = [m for m in statuses if m.law == "iterative_steering"]
    assert running and all("refused" not in m.note for m in running), running[-1].note
    assert any("quadrant boundary" in m.note or "aligning" in m.note for m in running)
    assert not handle.get_result_async().done()      # it runs: not refused, not held


def test_in_realtime_a_torque_loss_is_isolated_and_no_false_alarm_comes_before(
        processes, ros_node):
    # pr_fault in realtime through control_loop: pr_full under computed torque loses q2's
    # actuator mid-motion; the supervisor pairs exactly (command_lag 0).
    from uam_msgs.action import Regulate
    from uam_msgs.msg import ActuatorFault, ControllerStatus
    from uam_msgs.srv import InjectFault
    node, spin_until = ros_node
    require_realtime_machine(processes)
    start_stack(processes, robot="pr_full", composed=True, supervisor_params=(
        "regulate_duration:=6.0",))
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    with RealtimeWatch(node):
        status, faults = [], []
        node.create_subscription(ControllerStatus, "/controller/status", status.append, RELIABLE)
        node.create_subscription(ActuatorFault, "/faults", faults.append, RELIABLE)
        # Discovered before the goal: found seconds later under load, the fault would land
        # after the motion, on a joint at rest that carries no torque.
        client = node.create_client(InjectFault, "/sim/inject_fault")
        assert spin_until(client.service_is_ready, 20)
        send_goal(node, spin_until, Regulate, "/regulate",
                  Regulate.Goal(positions=[0.0, math.pi / 4]))
        assert spin_until(lambda: status and status[-1].law == "computed_torque", 20)
        spin_until(lambda: False, 1.0)   # through the start of the motion
        assert faults == [], [f.message for f in faults]
        assert status[-1].law == "computed_torque"   # still moving (a 6 s motion)
        reply = client.call_async(InjectFault.Request(joint_name="q2",
                                                      kind=InjectFault.Request.TORQUE_LOSS,
                                                      at_once=True))
        assert spin_until(reply.done, 10) and reply.result().success, reply.result().message
        onset = reply.result().onset_time
        assert spin_until(lambda: bool(faults), 10), "the torque loss was not reported"
        # Where in the motion the fault lands depends on wall-clock timing; mid-quintic q2
        # is asked for almost nothing and the loss shows only once its effort is demanded
        # (fault sweep: p99 0.36 s from the onset, 38 ms from when it was detectable; the
        # 50 ms target is judged there, from the demand). Here: detected, not long after.
        assert onset <= faults[0].detection_time <= onset + 0.5, (onset, faults[0].message)
        # (any status: the newest may already be a later law's; before the fault only
        # computed torque ran)
        assert spin_until(lambda: any(s.law == "iterative_steering" for s in status), 10), \
            ([(s.law, s.phase, s.note) for s in status[-3:]], [f.message for f in faults])
        # (a kind misjudged from the first window is reported again, refined)
        assert {f.joint_name for f in faults} == {"q2"}, [f.message for f in faults]
        assert faults[-1].kind == ActuatorFault.KIND_TORQUE_LOSS, faults[-1].message
