"""The supervisor through ROS across /sim/reset: a reset is not a fault, a fault can be
cleared, and a node that cannot keep its realtime period stops goals.

The reset tests run the stack in lockstep (the supervisor pairs states and commands
exactly, so a false alarm there is a bug, not load). A lockstep run goes at the machine's
pace (on a slowed or loaded machine a 1 s motion takes from seconds to a minute of wall
time), so what needs the simulation to advance is waited for while the sim time advances
(``wait_progressing``), never for a fixed wall time. The overrun test feeds the
supervisor alone from this test node, with a fake /diagnostics publisher.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from conftest import executable, wait_for
from ros_helpers import LATCHED, RELIABLE, SimProgress, diagnostic_values, seconds, \
    wait_progressing
from test_supervisor_node import result_of, send_goal, start_stack, \
    wait_until_the_supervisor_sees_the_stack

pytestmark = [pytest.mark.ros, pytest.mark.timeout(300)]
#: The lockstep tests: a guard against a hang only (each wait fails on its own once the
#: run stops advancing), as long as the slowest machine needs.
LOCKSTEP_HANG_GUARD = pytest.mark.timeout(1200)
#: s of wall time in which a lockstep run must advance, or a wait for it fails.
STALL = 30.0

SUPERVISOR = "uam_control: supervisor_node"


def call(node, spin_until, srv_type, name, request, timeout=20.0):
    client = node.create_client(srv_type, name)
    assert spin_until(client.service_is_ready, 20), f"{name} never came up"
    future = client.call_async(request)
    assert spin_until(future.done, timeout), f"{name} did not answer"
    return future.result()


def reset(node, spin_until, positions, **fields):
    from uam_msgs.srv import ResetSim
    reply = call(node, spin_until, ResetSim, "/sim/reset",
                 ResetSim.Request(positions=list(positions), **fields))
    assert reply.success, reply.message
    return reply


def clear_faults(node, spin_until):
    from std_srvs.srv import Trigger
    return call(node, spin_until, Trigger, "/supervisor/clear_faults", Trigger.Request())


def logs(processes):
    """The logs of the processes this test started."""
    return "\n".join(f"--- {log.name}\n{log.read_text(errors='replace')}"
                     for log in sorted(Path(processes.log_dir).glob("*.log")))


@LOCKSTEP_HANG_GUARD
def test_goals_resets_and_new_goals_in_lockstep_raise_no_fault(processes, ros_node):
    from uam_msgs.action import Regulate, TrackTrajectory
    from uam_msgs.msg import ActuatorFault, SupervisorState
    node, spin_until = ros_node
    start_stack(processes, robot="pr_full", mode="lockstep",
                supervisor_params=("regulate_duration:=1.0",))
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    progress = SimProgress(node)
    faults, supervisor, events, diagnostics = [], [], [], []
    node.create_subscription(ActuatorFault, "/faults", faults.append, RELIABLE)
    node.create_subscription(SupervisorState, "/supervisor/state", supervisor.append, RELIABLE)
    node.create_subscription(Header, "/sim/reset_event", events.append, LATCHED)
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, RELIABLE)
    resets = 0

    def reset_and_check(positions, **fields):
        nonlocal resets
        since = len(supervisor)
        reply = reset(node, spin_until, positions, **fields)
        resets += 1
        assert f"reset #{resets}" in reply.message, reply.message
        assert spin_until(lambda: events and events[-1].frame_id == str(resets), 10), \
            [e.frame_id for e in events]
        # A goal sent before the supervisor has the new start would start from the old
        # state and end as soon as the reset shows (README, known limits): a user, like
        # this test, waits until /supervisor/state says the state was reset.
        wait_progressing(spin_until, lambda: any("reset" in m.message
                                                 for m in supervisor[since:]),
                         progress, "the supervisor saying the state was reset", STALL,
                         past=progress.after(5.0))

    def goal_succeeds(action_type, name, goal):
        _, handle = send_goal(node, spin_until, action_type, name, goal)
        result = result_of(spin_until, handle, timeout=1500, progress=progress, stall=STALL)
        assert result.success, (result.message, [f.message for f in faults], logs(processes))

    # The user's report: a time reset, then a goal whose motion passes the sim time of
    # before the reset (there the old supervisor took the new motion for the old one).
    reset_and_check((0.5, 1.0), reset_time=True)
    goal_succeeds(TrackTrajectory, "/track",
                  TrackTrajectory.Goal(positions=[0.0, math.pi / 4], duration=1.0))
    reset_and_check((-0.8, -2.0), reset_time=True)
    goal_succeeds(TrackTrajectory, "/track",
                  TrackTrajectory.Goal(positions=[1.0, -1.0], duration=3.0))
    reset_and_check((1.5, 0.3))
    goal_succeeds(Regulate, "/regulate", Regulate.Goal(positions=[-0.5, 2.0]))
    assert faults == [], [f.message for f in faults]
    # A goal running when the state is reset ends, saying so; the next one runs.
    _, handle = send_goal(node, spin_until, TrackTrajectory, "/track",
                          TrackTrajectory.Goal(positions=[0.0, 0.0], duration=3.0))
    # At once: the goal is then surely running (a lockstep stack may be seconds of sim
    # time ahead of what this node has read, so a wait for its phase, then for a wall
    # time, could find its 3 s motion over).
    reset_and_check((1.0, 1.0), velocities=[0.2, -0.3])
    result = result_of(spin_until, handle, timeout=1500, progress=progress, stall=STALL)
    assert not result.success and "reset" in result.message, result.message
    goal_succeeds(Regulate, "/regulate", Regulate.Goal(positions=[0.2, 0.2]))
    assert faults == [], [f.message for f in faults]
    assert spin_until(lambda: supervisor[-1].failed_joints == [] and
                      supervisor[-1].phase in ("hold", "done"), 10), supervisor[-1]

    def sim_count():
        counts = [diagnostic_values(d).get("reset_count") for d in diagnostics
                  if d.status[0].name == "uam_sim: sim_node"]
        return counts[-1] if counts else None

    assert spin_until(lambda: sim_count() == str(resets), 10), sim_count()


@LOCKSTEP_HANG_GUARD
def test_a_torque_loss_after_a_reset_is_still_isolated_within_50_ms(processes, ros_node):
    from uam_msgs.action import Regulate
    from uam_msgs.msg import ActuatorFault, ControllerStatus
    from uam_msgs.srv import InjectFault
    node, spin_until = ros_node
    start_stack(processes, robot="pr_full", mode="lockstep",
                supervisor_params=("regulate_duration:=2.0",))
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    progress = SimProgress(node)
    status, faults = [], []
    node.create_subscription(ControllerStatus, "/controller/status", status.append, RELIABLE)
    node.create_subscription(ActuatorFault, "/faults", faults.append, RELIABLE)
    _, first = send_goal(node, spin_until, Regulate, "/regulate",
                         Regulate.Goal(positions=[0.0, math.pi / 4]))
    # At once: the goal is then surely running (a lockstep stack may be seconds of sim
    # time ahead of what this node has read of /clock and /controller/status, so a wait
    # for its law, or for a time, may find its 2 s motion over).
    reset(node, spin_until, (0.5, 0.5), velocities=[0.3, 0.0], reset_time=True)
    assert not result_of(spin_until, first, timeout=1500, progress=progress,
                         stall=STALL).success

    def at_rest_under_hold():
        last = status[-1] if status else None
        return last is not None and last.law == "hold" and \
            max(map(abs, last.feedback_velocity)) < 1e-3 and \
            max(map(abs, last.output_effort)) < 1e-3

    # The actuator fails at rest, where it carries no effort, so the loss cannot show yet;
    # the next goal asks for its effort and must find it lost within 50 ms of sim time. A
    # fault sent into a running motion would race a lockstep stack, which may be seconds
    # of sim time ahead of what this node has read.
    wait_progressing(spin_until, at_rest_under_hold, progress,
                     "the robot at rest under hold after the reset", STALL,
                     past=progress.after(20.0))
    old_sequence = status[-1].command_sequence
    reply = call(node, spin_until, InjectFault, "/sim/inject_fault", InjectFault.Request(
        joint_name="q2", kind=InjectFault.Request.TORQUE_LOSS, at_once=True))
    assert reply.success, reply.message
    onset = reply.onset_time
    send_goal(node, spin_until, Regulate, "/regulate", Regulate.Goal(positions=[-1.5, 3.0]))
    after_goal = progress.after(5.0)

    def new_motion():
        # (by its command sequence: the hold's last ticks may still come in)
        return [seconds(m.header.stamp) for m in status
                if m.law == "computed_torque" and m.command_sequence > old_sequence]

    wait_progressing(spin_until, lambda: bool(new_motion()), progress,
                     "computed torque for the second goal", STALL,
                     past=lambda: bool(faults) or after_goal())
    started = new_motion()[0]
    assert onset < started, (onset, started)
    # Reported within 50 ms of sim time (below), so it is due once the controller is a
    # good way past that; how long that takes in wall time is the machine's business.
    wait_progressing(spin_until, lambda: bool(faults), progress,
                     "the torque loss report", STALL,
                     past=lambda: seconds(status[-1].header.stamp) > started + 1.0)
    assert [f.joint_name for f in faults] == ["q2"], [f.message for f in faults]
    assert faults[0].kind == ActuatorFault.KIND_TORQUE_LOSS, faults[0].message
    isolated = seconds(faults[0].header.stamp)
    assert onset <= faults[0].detection_time and started <= isolated <= started + 0.05, \
        (onset, started, faults[0].message)
    wait_progressing(spin_until, lambda: status[-1].law == "iterative_steering", progress,
                     "iterative steering after the loss", STALL, past=progress.after(5.0))


@LOCKSTEP_HANG_GUARD
def test_clear_faults_restores_goal_acceptance_after_an_isolated_fault(processes, ros_node):
    from uam_msgs.action import Regulate
    from uam_msgs.msg import ActuatorFault, ControllerStatus, SupervisorState
    from uam_msgs.srv import InjectFault
    node, spin_until = ros_node
    start_stack(processes, robot="pr_full", mode="lockstep",
                supervisor_params=("regulate_duration:=3.0",))
    wait_until_the_supervisor_sees_the_stack(node, spin_until)
    progress = SimProgress(node)
    status, faults, supervisor = [], [], []
    node.create_subscription(ControllerStatus, "/controller/status", status.append, RELIABLE)
    node.create_subscription(ActuatorFault, "/faults", faults.append, RELIABLE)
    node.create_subscription(SupervisorState, "/supervisor/state", supervisor.append, RELIABLE)
    _, running = send_goal(node, spin_until, Regulate, "/regulate",
                           Regulate.Goal(positions=[0.0, math.pi / 4]))
    refused = clear_faults(node, spin_until)      # (at once: the 3 s goal surely runs)
    assert not refused.success and "goal is running" in refused.message, refused.message
    done = result_of(spin_until, running, timeout=1500, progress=progress, stall=STALL)
    assert done.success, done.message
    # The actuator fails at rest, where it carries no effort; the next goal asks for its
    # effort and finds it lost. In sim time, whatever the pace of the machine (a fault
    # sent a wall-time wait into a motion could land after it, on a fast machine).
    reply = call(node, spin_until, InjectFault, "/sim/inject_fault", InjectFault.Request(
        joint_name="q1", kind=InjectFault.Request.TORQUE_LOSS, at_once=True))
    assert reply.success, reply.message
    _, moving = send_goal(node, spin_until, Regulate, "/regulate",
                          Regulate.Goal(positions=[1.0, -math.pi / 4]))
    result = result_of(spin_until, moving, timeout=1500, progress=progress, stall=STALL)
    assert not result.success and "no regulate controller" in result.message, result.message
    assert any(s.law == "computed_torque" for s in status)
    # (/faults and the action's result are two topics: either may arrive first)
    assert spin_until(lambda: [f.joint_name for f in faults] == ["q1"], 10), \
        [f.message for f in faults]

    def refused_goal(needle):
        _, handle = send_goal(node, spin_until, Regulate, "/regulate",
                              Regulate.Goal(positions=[0.5, 0.0]))
        result = result_of(spin_until, handle)
        assert not result.success and needle in result.message, result.message

    refused_goal("no regulate controller is designed for the P_u R_a robot")
    # Repairing the simulated actuator is not something the supervisor may see (it
    # learns of faults from measurements only): it still refuses, until told.
    reset(node, spin_until, (1.0, 0.0), clear_faults=True)
    refused_goal("no regulate controller")
    cleared = clear_faults(node, spin_until)
    assert cleared.success and "q1" in cleared.message, cleared.message
    assert spin_until(lambda: supervisor and supervisor[-1].failed_joints == [], 10)
    _, handle = send_goal(node, spin_until, Regulate, "/regulate",
                          Regulate.Goal(positions=[0.5, 0.0]))
    wait_progressing(spin_until, lambda: status[-1].law == "computed_torque", progress,
                     "computed torque after the faults were cleared", STALL,
                     past=progress.after(5.0))
    result = result_of(spin_until, handle, timeout=1500, progress=progress, stall=STALL)
    assert result.success, (result.message, logs(processes))
    # (injected at a wall-clock moment, the loss may strike where q1 carries little
    # effort: a first report may be refined once it carries more, never another joint)
    assert {f.joint_name for f in faults} == {"q1"}, [f.message for f in faults]
    assert faults[-1].kind == ActuatorFault.KIND_TORQUE_LOSS, faults[-1].message
    again = clear_faults(node, spin_until)
    assert again.success and "no actuator fault" in again.message, again.message


def test_a_reported_realtime_overrun_aborts_the_goal_and_refuses_new_ones_until_it_clears(
        processes, ros_node):
    from uam_msgs.action import Regulate
    from uam_msgs.msg import ControllerStatus
    node, spin_until = ros_node
    args = [executable("uam_control", "supervisor_node"), "--ros-args",
            "-p", "robot:=pr", "-p", "fault_detection.enabled:=false",
            "-p", "state_publish_rate:=20.0"]
    proc = processes.start(args, name="supervisor_node")
    assert wait_for(lambda: "is up" in processes.output(proc) or proc.poll() is not None, 40)
    # This node is the simulator and the controller: a robot at rest, answered.
    states = node.create_publisher(JointState, "/joint_states", RELIABLE)
    commands = node.create_publisher(JointState, "/effort_command", RELIABLE)
    statuses = node.create_publisher(ControllerStatus, "/controller/status", RELIABLE)
    fake = node.create_publisher(DiagnosticArray, "/diagnostics", RELIABLE)
    clock = {"t": 0.0}
    reports = {}   # status name -> (level, message, values) repeated by the feed

    def feed():
        clock["t"] += 0.005
        nanoseconds = int(round(clock["t"] * 1e9))
        stamp = Header().stamp
        stamp.sec, stamp.nanosec = nanoseconds // 10**9, nanoseconds % 10**9
        state = JointState(name=["q1", "q2"], position=[1.0, -0.7], velocity=[0.0, 0.0],
                           effort=[0.0, 0.0])
        state.header.stamp = stamp
        states.publish(state)
        command = JointState(name=["q1"], effort=[0.0])
        command.header.stamp = stamp
        commands.publish(command)
        status = ControllerStatus(law="idle", phase="idle")
        status.header.stamp = stamp
        statuses.publish(status)

    def diagnose():
        for name, (level, message, values) in reports.items():
            fake.publish(DiagnosticArray(status=[DiagnosticStatus(
                level=bytes([level]), name=name, message=message, hardware_id="pr",
                values=[KeyValue(key=k, value=v) for k, v in values.items()])]))

    node.create_timer(0.005, feed)
    node.create_timer(0.2, diagnose)
    heard = []
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: heard.extend(s for s in m.status if s.name == SUPERVISOR),
                             RELIABLE)
    wait_until_the_supervisor_sees_the_stack(node, spin_until)

    def report(node_name, state, rate="312", level=0, mode="realtime"):
        """What the node would say (the controller does not say its mode: None)."""
        name = {"sim_node": "uam_sim: sim_node",
                "controller_node": "uam_control: controller_node"}[node_name]
        values = {"realtime_state": state, "realtime_rate_hz": rate,
                  "realtime_target_hz": "1000", "realtime_window_s": "1.0"}
        if mode is not None:
            values["mode"] = mode
        reports[name] = (level, f"realtime {state}: {rate} Hz of 1000 Hz over the last 1 s",
                         values)

    def running_goal():
        _, handle = send_goal(node, spin_until, Regulate, "/regulate",
                              Regulate.Goal(positions=[0.0, math.pi / 4]))
        future = handle.get_result_async()
        assert not spin_until(future.done, 1.0), future.result().result.message
        return handle, future

    def refused(needle):
        _, handle = send_goal(node, spin_until, Regulate, "/regulate",
                              Regulate.Goal(positions=[0.0, math.pi / 4]))
        result = result_of(spin_until, handle)
        assert not result.success and needle in result.message, result.message

    def supervisor_says(level, needle):
        heard.clear()
        return spin_until(lambda: any(s.level == bytes([level]) and needle in s.message
                                      for s in heard), 10)

    # With the simulator in lockstep no rate counts, whatever a node says.
    report("sim_node", "n/a", mode="lockstep")
    report("controller_node", "overrun", rate="150", level=2, mode=None)
    spin_until(lambda: False, 0.5)
    handle, future = running_goal()
    report("controller_node", "ok", mode=None)
    # Behind only warns.
    report("sim_node", "behind", rate="900", level=1)
    assert supervisor_says(1, "sim_node"), [s.message for s in heard]
    assert not spin_until(future.done, 0.5)
    # Overrun: the goal is aborted, naming the node and the rate.
    report("sim_node", "overrun", level=2)
    assert spin_until(future.done, 10)
    result = future.result().result
    assert not result.success
    assert "sim_node cannot keep its period: 312 Hz of 1000 Hz" in result.message, \
        result.message
    assert "goal aborted" in result.message
    assert supervisor_says(2, "sim_node cannot keep its period"), [s.message for s in heard]
    refused("sim_node cannot keep its period")
    report("sim_node", "ok")
    report("controller_node", "overrun", rate="150", level=2, mode=None)
    assert spin_until(lambda: any("controller_node" in s.message for s in heard), 10)
    refused("controller_node cannot keep its period: 150 Hz of 1000 Hz")
    # Both keep their period again: goals are accepted.
    report("controller_node", "behind", rate="950", level=1, mode=None)
    assert supervisor_says(1, "controller_node"), [s.message for s in heard]
    handle, future = running_goal()
    cancel = handle.cancel_goal_async()
    assert spin_until(cancel.done, 10)
