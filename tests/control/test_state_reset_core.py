"""A reset of the robot's state is not a fault (no ROS): the jump detector tells a set
state from a motion, and the fault pipeline restarts on it instead of reporting."""

import math

import numpy as np
import pytest

from uam_control.controller.controller_core import ControllerCore
from uam_control.faults.fault_monitor import FaultMonitor
from uam_control.faults.fault_settings import FaultDetectionSettings, FaultSupervisionSettings
from uam_control.faults.fault_supervision import FaultSupervision
from uam_control.laws.registry import make_law
from uam_control.laws.settings import LawSettings
from uam_control.laws.law_request import LawRequest
from uam_control.faults.state_jump import ResetDetectionSettings, StateJumpDetector
from uam_sim.engine import SimEngine
from uam_common.robot_spec import load_robot

SETTINGS = LawSettings()


def lockstep_run(robot_name="pr_full", start=(1.0, -math.pi / 4), goal=(0.0, math.pi / 4),
                 reset_at=0.5, reset_to=(-0.5, 1.5), reset_velocity=(0.0, 0.0),
                 reset_time=False, new_goal=(1.0, -1.0), seconds_after=1.0, fault_at=None,
                 fault_joint="q2"):
    """Computed torque in MuJoCo as a lockstep simulator runs it, with a /sim/reset
    while the robot moves and a new goal right after.

    Returns the streams the supervisor sees, in the order it may see them: a list of
    ("state", (t, q, qdot)) and ("command", (stamp, effort)). As sim_node does, the
    state at the time of the reset is published twice (before and after), with the
    same stamp unless the time is reset; ``fault_at`` is a sim time after the reset.
    """
    robot = load_robot(robot_name)
    core = ControllerCore(robot, 1000.0, lambda r, e, req, t, q, v: make_law(
        r, e, req, t, q, v, SETTINGS, 1e-3))
    core.request_law(LawRequest("computed_torque", tuple(goal), duration=2.0))
    sim = SimEngine(robot)
    sim.reset(list(start))
    events = []
    steps_before = int(round(reset_at * 1000))
    for _ in range(steps_before):
        t, q, v = sim.time, sim.q, sim.qdot
        events.append(("state", (t, q, v)))
        effort = core.on_state(t, q, v).effort
        events.append(("command", (t, effort)))
        sim.set_command(effort)
        sim.step()
    # The state the simulator waits on is published, then the reset sets another.
    t, q, v = sim.time, sim.q, sim.qdot
    events.append(("state", (t, q, v)))
    events.append(("command", (t, core.on_state(t, q, v).effort)))
    sim.reset(list(reset_to), list(reset_velocity), time=0.0 if reset_time else t)
    core.request_law(LawRequest("computed_torque", tuple(new_goal), duration=2.0))
    if fault_at is not None:
        sim.inject_fault(fault_joint, "torque_loss", at_time=fault_at)
    for _ in range(int(round(seconds_after * 1000))):
        t, q, v = sim.time, sim.q, sim.qdot
        events.append(("state", (t, q, v)))
        effort = core.on_state(t, q, v).effort
        events.append(("command", (t, effort)))
        sim.set_command(effort)
        sim.step()
    return robot, events


def supervision(robot):
    monitor = FaultMonitor(robot, FaultDetectionSettings())
    return FaultSupervision(monitor, FaultSupervisionSettings(
        grouping_window=0.02, command_lag=0, pairing_margin=0.0, pairing_window=5,
        pair_by_arrival=False, stall_guard=math.inf))


def feed(robot, events, restart=True, settle=0.05):
    """What supervisor_node does with the streams: the jump detector first, then the
    fault pipeline. Returns (reports, supervision, jumps)."""
    sup = supervision(robot)
    jumps = StateJumpDetector()
    reports, why = [], []
    for kind, item in events:
        if kind == "command":
            sup.on_command(*item)
            continue
        reason = jumps.check(*item)
        if reason is not None and restart:
            why.append(reason)
            sup.restart(*item, settle=settle)
        reports += sup.on_state(*item)
    return reports, sup, why


# ------------------------------------------------------------------ jump detector
def test_a_fast_real_motion_is_never_taken_for_a_reset():
    # Computed torque with saturated commands (100 N, 50 N m) from a far start.
    robot, events = lockstep_run(start=(-5.0, 3.0), goal=(5.0, -3.0), reset_at=1.5,
                                 seconds_after=0.0)
    jumps = StateJumpDetector()
    states = [item for kind, item in events if kind == "state"][:-1]
    speeds = np.array([np.abs(v).max() for _, _, v in states])
    assert speeds.max() > 3.0       # the test has a fast motion to look at
    assert [jumps.check(*s) for s in states] == [None] * len(states)


def test_sensor_noise_and_a_republished_state_are_not_resets():
    rng = np.random.default_rng(1)
    jumps = StateJumpDetector()
    q, v = np.array([0.2, 0.1]), np.array([0.5, -0.3])
    for k in range(2000):
        t = k * 1e-3
        noisy = (q + v * t + rng.normal(0, 1e-4, 2), v + rng.normal(0, 1e-3, 2))
        assert jumps.check(t, *noisy) is None
        assert jumps.check(t, *noisy) is None    # lockstep re-publication
    assert jumps.jumps == 0


def test_a_set_position_a_set_velocity_and_time_going_back_are_resets():
    jumps = StateJumpDetector()
    assert jumps.check(1.000, [0.0, 0.0], [0.0, 0.0]) is None
    assert "position" in jumps.check(1.001, [0.5, 0.0], [0.0, 0.0])
    assert jumps.check(1.002, [0.5, 0.0], [0.0, 0.0]) is None
    assert "velocity" in jumps.check(1.003, [0.5, 0.0], [0.0, 2.0])
    assert "position" in jumps.check(1.003, [0.7, 0.0], [0.0, 2.0])   # same stamp, set
    assert "went back" in jumps.check(0.0, [0.7, 0.0], [0.0, 2.0])
    assert jumps.jumps == 4
    jumps.forget()
    assert jumps.check(5.0, [9.0, 9.0], [0.0, 0.0]) is None


def test_jump_detector_refuses_negative_or_nonfinite_bounds():
    for bad in (dict(max_acceleration=-1.0), dict(position_tolerance=math.nan),
                dict(velocity_tolerance=math.inf)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            StateJumpDetector(ResetDetectionSettings(**bad))


# ------------------------------------------------------------------ observer restart
@pytest.mark.timeout(120)
@pytest.mark.parametrize("reset_time", [False, True])
def test_a_reset_while_moving_then_a_new_goal_raises_no_fault(reset_time):
    robot, events = lockstep_run(reset_time=reset_time, reset_velocity=(0.3, -0.2))
    reports, sup, why = feed(robot, events)
    assert reports == [], [r.message() for r in reports]
    assert len(why) == 1, why
    assert sup.restarts == 1
    # Judged again after the settle time, with the observer still exact.
    assert sup.samples > 900
    assert np.max(np.abs(sup.monitor.residual)) < 0.05


@pytest.mark.timeout(120)
@pytest.mark.parametrize("reset_time", [False, True])
def test_without_the_restart_the_same_reset_is_reported_as_a_fault(reset_time):
    # What the supervisor did before: the reset is taken for an actuator fault (with the
    # time reset, once the new run's time passes the old one: here 0.5 s after it).
    robot, events = lockstep_run(reset_time=reset_time, reset_velocity=(0.3, -0.2))
    reports, _, _ = feed(robot, events, restart=False)
    assert reports, "the reset should have looked like a fault to an observer not told"


@pytest.mark.timeout(120)
def test_a_time_reset_drops_the_old_runs_commands_whichever_stream_goes_back_first():
    robot, events = lockstep_run(reset_time=True, reset_velocity=(0.3, -0.2))
    # The new run's first commands reach the supervisor before its first states.
    first_new = next(k for k, (kind, item) in enumerate(events)
                     if kind == "state" and k > 10 and item[0] == 0.0)
    commands = [k for k in range(first_new, first_new + 40) if events[k][0] == "command"][:10]
    moved = [events[k] for k in commands]
    rest = [e for k, e in enumerate(events) if k not in set(commands)]
    early = rest[:first_new] + moved + rest[first_new:]
    reports, sup, _ = feed(robot, early)
    assert reports == [], [r.message() for r in reports]
    assert sup.samples > 900 and sup.paused_samples < 100


@pytest.mark.timeout(120)
@pytest.mark.parametrize("reset_time", [False, True])
def test_a_torque_loss_after_a_reset_is_still_isolated_within_50_ms(reset_time):
    t_reset = 0.0 if reset_time else 0.5
    fault_at = t_reset + 0.3
    robot, events = lockstep_run(reset_time=reset_time, fault_at=fault_at)
    reports, _, _ = feed(robot, events)
    assert [r.joint_name for r in reports] == ["q2"], [r.message() for r in reports]
    assert reports[0].kind == "torque_loss"
    assert fault_at <= reports[0].isolation_time <= fault_at + 0.05


def test_a_restart_keeps_the_faults_reported_and_forget_reports_clears_them():
    robot, events = lockstep_run(reset_at=0.5, fault_at=0.7, seconds_after=0.5)
    reports, sup, _ = feed(robot, events)
    assert [r.joint_name for r in reports] == ["q2"]
    t, q, v = [item for kind, item in events if kind == "state"][-1]
    sup.restart(t + 1e-3, q, v)
    assert sup.monitor.detector.isolated == ["q2"]
    sup.restart(t + 2e-3, q, v, forget_reports=True)
    assert sup.monitor.detector.isolated == [] and sup.reports == []
