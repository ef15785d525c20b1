"""The supervisor's fault pipeline: states and commands paired by stamp, never guessed."""

import math
import random

import numpy as np
import pytest

from uam_control.controller.controller_core import ControllerCore
from uam_control.faults.fault_monitor import FaultMonitor
from uam_control.faults.fault_settings import FaultDetectionSettings, FaultSupervisionSettings
from uam_control.faults.fault_supervision import FaultSupervision
from uam_control.laws.registry import make_law
from uam_control.laws.settings import LawSettings
from uam_control.laws.law_request import LawRequest
from uam_sim.engine import SimEngine
from uam_common.robot_spec import load_robot

SETTINGS = LawSettings()


def run_pr_full(fault_time=None, seconds=2.0):
    """pr_full under computed torque along a 4 s quintic, sampled at 1 kHz in MuJoCo.

    Returns the message streams the supervisor would see: states (t, q, qdot) and
    commands (stamp, effort) where the command stamped t answers the state at t.
    """
    robot = load_robot("pr_full")
    core = ControllerCore(robot, 1000.0, lambda r, e, req, t, q, v: make_law(
        r, e, req, t, q, v, SETTINGS, 1e-3))
    core.request_law(LawRequest("computed_torque", (0.0, math.pi / 4), duration=4.0))
    sim = SimEngine(robot)
    sim.reset([1.0, -math.pi / 4])
    if fault_time is not None:
        sim.inject_fault("q2", "torque_loss", at_time=fault_time)
    states, commands = [], []
    for _ in range(int(seconds * 1000)):
        t, q, v = sim.time, sim.q, sim.qdot
        states.append((t, q, v))
        effort = core.on_state(t, q, v).effort
        commands.append((t, effort))
        sim.set_command(effort)
        sim.step()
    return robot, states, commands


def supervision(robot, lag=0):
    monitor = FaultMonitor(robot, FaultDetectionSettings())
    return FaultSupervision(monitor, FaultSupervisionSettings(
        grouping_window=0.02, command_lag=lag, pairing_margin=0.0, pairing_window=5,
        pair_by_arrival=False, stall_guard=math.inf))


@pytest.mark.timeout(120)
def test_torque_loss_is_isolated_whatever_the_order_in_which_the_streams_arrive():
    robot, states, commands = run_pr_full(fault_time=1.0)
    rng = random.Random(4)
    sup = supervision(robot)
    # Interleave the two streams with random delays of up to 20 samples either way; each
    # stream stays in order (DDS delivers one topic in order), their interleaving does not.
    def arrivals(n):
        return sorted(k + rng.uniform(0, 20) for k in range(n))
    events = [(a, "state", s) for a, s in zip(arrivals(len(states)), states)]
    events += [(a, "command", c) for a, c in zip(arrivals(len(commands)), commands)]
    reports = []
    for _, kind, item in sorted(events, key=lambda e: e[0]):
        if kind == "state":
            reports += sup.on_state(*item)
        else:
            sup.on_command(*item)
    assert [r.joint_name for r in reports] == ["q2"]
    assert reports[0].kind == "torque_loss"
    assert 1.0 <= reports[0].detection_time <= 1.05
    assert sup.paused_samples == 0 and sup.gaps == 0
    group = sup.ready_group(reports[0].isolation_time + 0.03)
    assert [r.joint_name for r in group] == ["q2"]
    assert sup.ready_group(3.0) == []


def feed_in_lockstep_order(sup, states, commands, first=0, round_trip=None):
    """Each state, then the command that answers it (a lockstep round trip of
    ``round_trip`` s of steady time, given as the commands' receive times)."""
    reports = []
    for k, (state, command) in enumerate(zip(states[first:], commands[first:]), first):
        reports += sup.on_state(*state)
        sup.on_command(*command, received=None if round_trip is None else k * round_trip)
    return reports


@pytest.mark.timeout(120)
def test_a_simulator_reporting_lockstep_is_paired_exactly_whatever_the_realtime_settings_say():
    # The defaults are for realtime (command_lag 1, a pairing margin): told that the
    # simulator runs in lockstep, the supervision judges as one configured for lockstep.
    robot, states, commands = run_pr_full(fault_time=1.0)
    configured = supervision(robot, lag=0)
    told = FaultSupervision(FaultMonitor(robot, FaultDetectionSettings()),
                            FaultSupervisionSettings(grouping_window=0.02))
    assert told.command_lag == 1 and told.pairing_margin > 0 and not told.exact
    # (told halfway through the motion, as /diagnostics may come after the first states)
    early = feed_in_lockstep_order(told, states[:300], commands[:300])
    assert told.pair_exactly(True) and told.exact
    # (exact, with a margin of the spread of the last two commands: a plant that applies
    # a command one period late, lockstep_delay_cover = 1, is not taken for a fault)
    assert (told.command_lag, told.pairing_margin, told.pair_by_arrival) == (0, 1.0, False)
    assert told._recent.maxlen == 2
    assert not told.pair_exactly(True)       # told again: nothing changes
    late = feed_in_lockstep_order(told, states, commands, first=300)
    expected = feed_in_lockstep_order(configured, states, commands)
    assert early == [] and [r.joint_name for r in late] == ["q2"]
    assert late[0].kind == expected[0].kind == "torque_loss"
    assert late[0].detection_time == pytest.approx(expected[0].detection_time, abs=2e-3)
    assert told.pair_exactly(False) and told.command_lag == 1   # realtime again
    off = FaultSupervision(FaultMonitor(robot, FaultDetectionSettings()),
                           FaultSupervisionSettings(exact_in_lockstep=False))
    assert not off.pair_exactly(True) and off.command_lag == 1


@pytest.mark.timeout(120)
def test_in_lockstep_a_slow_round_trip_is_the_pace_not_a_controller_stall():
    # On a slow machine a lockstep round trip can take 60 ms of steady time: the
    # simulator waits for each command, so nothing braked and every interval is judged.
    robot, states, commands = run_pr_full(fault_time=1.0)
    told = FaultSupervision(FaultMonitor(robot, FaultDetectionSettings()),
                            FaultSupervisionSettings(grouping_window=0.02))
    told.pair_exactly(True)
    reports = feed_in_lockstep_order(told, states, commands, round_trip=0.06)
    assert [r.joint_name for r in reports] == ["q2"]
    assert 1.0 <= reports[0].detection_time <= 1.05
    assert told.paused_samples == 0
    # (the realtime guard reads the same pace as a stall at every command)
    realtime = FaultSupervision(FaultMonitor(robot, FaultDetectionSettings()),
                                FaultSupervisionSettings(command_lag=0, pairing_margin=0.0))
    assert feed_in_lockstep_order(realtime, states, commands, round_trip=0.06) == []


@pytest.mark.timeout(120)
def test_no_fault_no_report_and_missing_commands_pause_instead_of_guessing():
    robot, states, commands = run_pr_full(fault_time=None)
    sup = supervision(robot)
    dropped = {int(len(commands) * f) for f in (0.3, 0.31, 0.6)}
    reports = []
    for k, (state, command) in enumerate(zip(states, commands)):
        reports += sup.on_state(*state)
        if k not in dropped:
            sup.on_command(*command)
    # Drain the queue: a few more states after the end.
    t_end = states[-1][0]
    for j in range(1, 60):
        reports += sup.on_state(t_end + j * 1e-3, states[-1][1], states[-1][2])
    assert reports == []
    assert 3 <= sup.paused_samples <= 3 + 60
    assert np.max(np.abs(sup.monitor.residual)) < 0.1


def test_lost_states_restart_the_observer_instead_of_integrating_over_the_gap():
    robot, states, commands = run_pr_full(fault_time=None, seconds=1.0)
    sup = supervision(robot)
    for k, (state, command) in enumerate(zip(states, commands)):
        if 400 <= k < 420:
            continue  # 20 states lost (their commands still arrive)
        sup.on_state(*state)
        sup.on_command(*command)
    assert sup.gaps == 1
    assert np.max(np.abs(sup.monitor.residual)) < 1e-3


def test_a_repeated_state_is_ignored():
    robot, states, commands = run_pr_full(seconds=0.05)
    sup = supervision(robot)
    for state, command in zip(states, commands):
        sup.on_state(*state)
        sup.on_state(*state)  # lockstep re-publication
        sup.on_command(*command)
    assert sup.samples == len(states) - 1  # the first state only starts the observer
    assert sup.paused_samples == 0


def run_realtime_like(fault_time=None, seconds=2.0, seed=3, robot_name="pr_full",
                      request=LawRequest("computed_torque", (0.0, math.pi / 4), duration=4.0),
                      first_command_at=0.0, first_command_early=0.0):
    """pr_full under computed torque in a realtime-like loop with the latencies measured
    on this machine (realtime benchmark bag: a command lands 1-5 periods after its state,
    sometimes 20): the simulator holds at each step the latest command that reached it,
    rejects those more than 20 ms old and brakes after 50 ms without one, as sim_loop does.

    Returns the supervisor's view: events ``(arrival, kind, item)`` in arrival order, where
    a command reaches the supervisor within +-0.2 ms of when it reached the simulator and a
    state 0.1-0.3 ms after it was published. The controller is silent before
    ``first_command_at`` (it waits for the supervisor's command), and its first command
    reaches the supervisor ``first_command_early`` s before it reaches the simulator.
    """
    rng = random.Random(seed)
    robot = load_robot(robot_name)
    core = ControllerCore(robot, 1000.0, lambda r, e, req, t, q, v: make_law(
        r, e, req, t, q, v, SETTINGS, 1e-3))
    core.request_law(request)
    sim = SimEngine(robot)
    sim.reset([1.0, -math.pi / 4])
    if fault_time is not None:
        sim.inject_fault("q2", "torque_loss", at_time=fault_time)
    events, inflight, last_good = [], [], 0.0
    lags = [1] * 10 + [2] * 30 + [3] * 27 + [4] * 15 + [5] * 8 + [6] * 4 + [8] * 3 + [12, 20, 25]
    for _ in range(int(seconds * 1000)):
        t, q, v = sim.time, sim.q, sim.qdot
        events.append((t + rng.uniform(1e-4, 3e-4), "state", (t, q, v)))
        if t >= first_command_at and rng.random() < 0.6:   # it answers the newest state
            effort = core.on_state(t, q, v).effort
            at_sim = t + rng.choice(lags) * 1e-3 - rng.uniform(0.0, 5e-4)
            early = first_command_early if not inflight and last_good == 0.0 else 0.0
            inflight.append((at_sim, t, effort))
            events.append((at_sim + rng.uniform(-2e-4, 2e-4) - early, "command", (t, effort)))
        for item in sorted([c for c in inflight if c[0] <= t]):
            inflight.remove(item)
            if t - item[1] <= 0.02:
                sim.set_command(item[2])
                sim.brake(None)
                last_good = t
        if t - last_good > 0.05:
            sim.brake(20.0)
        sim.step()
    return robot, sorted(events, key=lambda e: e[0])


def replay_realtime(robot, events, by_arrival):
    monitor = FaultMonitor(robot, FaultDetectionSettings())
    sup = FaultSupervision(monitor, FaultSupervisionSettings(
        grouping_window=0.02, command_lag=1, pairing_margin=1.5, pairing_window=5,
        pair_by_arrival=by_arrival, stall_guard=0.04))
    reports = []
    for arrival, kind, item in events:
        if kind == "state":
            reports += sup.on_state(*item, arrival=arrival)
        else:
            sup.on_command(*item, received=arrival, arrival=arrival)
    return sup, reports


@pytest.mark.timeout(120)
@pytest.mark.parametrize("by_arrival", [True, False], ids=["by_arrival", "by_stamp"])
def test_realtime_pairing_raises_no_false_alarm_on_the_papers_steering(by_arrival):
    # Iterative steering from the paper's start: the alignment's 57 N step and fast
    # force changes are what fooled the realtime supervisor in the node tests. (Before
    # the first command was left unjudged for stall_resume, the rule by stamp raised a
    # false alarm on the prism with seed 1, at that first 57 N step.)
    steering = LawRequest("iterative_steering", (0.0, math.pi / 4))
    for seed in (1, 2, 3, 4):
        robot, events = run_realtime_like(seconds=3.0, seed=seed, robot_name="pr",
                                          request=steering)
        sup, reports = replay_realtime(robot, events, by_arrival=by_arrival)
        assert reports == [], seed
        assert sup.samples > 2800, seed      # judged but the 0.1 s after the first command


@pytest.mark.timeout(120)
def test_realtime_first_command_seen_before_the_simulator_takes_it_raises_no_false_alarm():
    # Measured in a realtime bag: the first steering command (a 57 N step from nothing)
    # reached the supervisor two periods before the simulator applied it.
    steering = LawRequest("iterative_steering", (0.0, math.pi / 4))
    for seed in (1, 2):
        robot, events = run_realtime_like(seconds=1.5, seed=seed, robot_name="pr",
                                          request=steering, first_command_at=0.3,
                                          first_command_early=2.5e-3)
        sup, reports = replay_realtime(robot, events, by_arrival=True)
        assert reports == [], seed
        assert sup.samples > 1000, seed      # judged from 0.1 s after the first command


@pytest.mark.timeout(120)
def test_realtime_pairing_by_arrival_still_isolates_a_torque_loss_within_60_ms():
    robot, events = run_realtime_like(fault_time=1.0)
    _, reports = replay_realtime(robot, events, by_arrival=True)
    assert [r.joint_name for r in reports] == ["q2"]
    assert reports[0].kind == "torque_loss"
    assert 1.0 <= reports[0].detection_time <= 1.06
