"""The supervisor's phase machine, alone: laws chosen, phases sequenced, faults survived."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from uam_control.supervisor.law_selection import choose_law
from uam_control.supervisor.phase_machine import Goal, Phase, PhaseMachine
from uam_control.supervisor.goal_settings import GoalSettings
from uam_common.robot_spec import load_robot

GOAL_PR = (0.0, math.pi / 4)


def goal(kind="regulate", position=GOAL_PR, duration=0.0, timeout=100.0):
    return Goal(kind, tuple(position), 1e-3, 1e-3, timeout, duration)


def lost(*names, kind="torque_loss"):
    """Fault reports as the detector makes them (duck-typed: the fields on_fault reads)."""
    return [SimpleNamespace(joint_name=n, kind=kind, delivered_fraction=math.nan,
                            stuck_effort=math.nan) for n in names]


def commands(actions):
    return [a.request for a in actions if a.kind == "command"]


def finishes(actions):
    return [a for a in actions if a.kind == "finish"]


@pytest.mark.parametrize("robot,kind,expected", [
    ("pr", "regulate", "iterative_steering"), ("pr", "track", None),
    ("pr_full", "regulate", "computed_torque"), ("xyrr", "track", "dfl_tracking"),
    ("xyrr", "regulate", "dfl_tracking"), ("xyrr_full", "track", "computed_torque"),
    ("pendubot", "regulate", "swingup"), ("acrobot", "regulate", "swingup"),
    ("pendubot", "track", None), ("rr_full", "regulate", "computed_torque"),
])
def test_each_robot_gets_the_law_designed_for_it(robot, kind, expected):
    assert choose_law(kind, load_robot(robot)).law == expected


@pytest.mark.parametrize("lost_joint", ["q1", "q2"])
def test_the_vertical_arm_left_with_one_motor_gets_the_swing_up_and_balance(lost_joint):
    # without q2: the Pendubot; without q1: the Acrobot
    assert choose_law("regulate", load_robot("rr_full").with_passive([lost_joint])).law \
        == "swingup"


def test_a_swing_up_goal_mirrors_swingup_catch_and_balance():
    m = PhaseMachine(load_robot("pendubot"))
    (request,) = commands(m.start_goal(goal(position=(math.pi, 0.0)), 0.0))
    assert request.law == "swingup" and request.goal == (math.pi, 0.0)
    assert m.phase == Phase.SWINGUP
    for phase in (Phase.CATCH, Phase.BALANCE, Phase.CATCH, Phase.SWINGUP):
        m.on_controller_status("swingup", phase.value, 0, False, 1.0, request.sequence)
        assert m.phase == phase


def test_after_its_goal_a_balancing_arm_still_reports_a_swing_up_after_a_push():
    m = PhaseMachine(load_robot("acrobot"))
    (request,) = commands(m.start_goal(goal(position=(math.pi, 0.0)), 0.0))
    m.on_controller_status("swingup", "balance", 0, True, 1.0, request.sequence)
    for k in range(200):                    # within tolerance for the settle time
        m.on_state(1.0 + 0.002 * k, np.array([math.pi, 0.0]), np.zeros(2))
    assert m.goal is None
    m.after_done()
    assert m.phase == Phase.BALANCE
    m.on_controller_status("swingup", "swingup", 0, False, 2.0, request.sequence)
    assert m.phase == Phase.SWINGUP
    m.on_controller_status("swingup", "catch", 0, False, 3.0, request.sequence)
    assert m.phase == Phase.CATCH


def test_losing_the_elbow_motor_of_rr_full_switches_to_the_pendubots_law_to_the_goal():
    m = PhaseMachine(load_robot("rr_full"))
    m.start_goal(goal(position=(math.pi, 0.0)), 0.0)
    assert m.active_law == "computed_torque"
    (request,) = commands(m.on_fault(lost("q2"), 2.0))
    assert request.law == "swingup" and request.goal == (math.pi, 0.0)
    assert request.passive_joints == ("q2",)


def test_pr_full_left_with_only_its_revolute_actuator_has_no_designed_law():
    assert choose_law("regulate", load_robot("pr_full").with_passive(["q1"])).law is None


def test_regulation_of_pr_starts_in_alignment_and_mirrors_the_steering_phases():
    m = PhaseMachine(load_robot("pr"))
    actions = m.start_goal(goal(), 0.0)
    (request,) = commands(actions)
    assert request.law == "iterative_steering" and request.goal == GOAL_PR
    assert m.phase == Phase.ALIGNMENT
    for phase in (Phase.TRANSITION, Phase.CONTRACTION, "realignment", Phase.CONTRACTION):
        m.on_controller_status("iterative_steering", phase, 3, False, 1.0)
        assert m.phase == phase
    # A status of another law (the previous one) does not move the phase.
    m.on_controller_status("computed_torque", "regulation", 0, False, 1.1)
    assert m.phase == Phase.CONTRACTION


def test_goal_succeeds_only_when_within_tolerance_long_enough_and_the_law_is_done():
    m = PhaseMachine(load_robot("pr"), GoalSettings(settle_time=0.2, long_settle_time=5.0))
    m.start_goal(goal(), 0.0)
    at_goal = np.array(GOAL_PR)
    m.on_controller_status("iterative_steering", Phase.CONTRACTION, 5, False, 10.0)
    # Inside the tolerance band in mid-iteration, the law not done: no success yet...
    for t in np.arange(10.0, 10.5, 0.01):
        assert finishes(m.on_state(t, at_goal + 5e-4, np.zeros(2))) == []
    # ... and leaving the band restarts the count.
    assert finishes(m.on_state(10.5, at_goal + 5e-3, np.zeros(2))) == []
    m.on_controller_status("iterative_steering", "hold", 5, True, 10.6)
    assert finishes(m.on_state(10.6, at_goal, np.zeros(2))) == []
    assert finishes(m.on_state(10.7, at_goal, np.zeros(2))) == []
    done = finishes(m.on_state(10.81, at_goal, np.zeros(2)))
    assert len(done) == 1 and done[0].success
    assert m.phase == Phase.DONE
    m.after_done()
    assert m.phase == Phase.HOLD


def test_a_law_that_never_calls_itself_done_succeeds_after_the_long_settle_time():
    m = PhaseMachine(load_robot("pr"), GoalSettings(settle_time=0.2, long_settle_time=5.0))
    m.start_goal(goal(), 0.0)
    m.on_controller_status("iterative_steering", Phase.CONTRACTION, 30, False, 20.0)
    noisy = np.array(GOAL_PR) + 3e-4
    for t in np.arange(20.0, 24.9, 0.1):
        assert finishes(m.on_state(t, noisy, np.zeros(2))) == []
    done = finishes(m.on_state(25.01, noisy, np.zeros(2)))
    assert len(done) == 1 and done[0].success


def test_hinge_errors_count_modulo_two_pi():
    m = PhaseMachine(load_robot("pr"), GoalSettings(settle_time=0.0))
    m.start_goal(goal(), 0.0)
    m.on_controller_status("iterative_steering", "hold", 1, True, 1.0)
    done = finishes(m.on_state(1.0, np.array([0.0, math.pi / 4 + 2 * math.pi]), np.zeros(2)))
    assert done and done[0].success


def test_timeout_cancels_the_goal_and_holds():
    m = PhaseMachine(load_robot("pr"))
    m.start_goal(goal(timeout=5.0), 0.0)
    actions = m.on_state(5.5, np.array([1.0, 0.0]), np.zeros(2))
    assert [r.law for r in commands(actions)] == ["hold"]
    (finish,) = finishes(actions)
    assert not finish.success and "timeout" in finish.message
    assert m.phase == Phase.HOLD and m.goal is None


def test_cancel_holds_the_actuated_joints():
    m = PhaseMachine(load_robot("pr"))
    m.start_goal(goal(), 0.0)
    actions = m.cancel(2.0)
    assert [r.law for r in commands(actions)] == ["hold"]
    assert not finishes(actions)[0].success
    assert m.phase == Phase.HOLD


def test_torque_loss_on_pr_full_switches_to_steering_for_the_pr_robot_that_remains():
    m = PhaseMachine(load_robot("pr_full"))
    (ct,) = commands(m.start_goal(goal(), 0.0))
    assert ct.law == "computed_torque" and ct.duration > 0 and m.phase == Phase.TRACKING
    actions = m.on_fault(lost("q2"), 1.05)
    (request,) = commands(actions)
    assert request.law == "iterative_steering"
    assert request.passive_joints == ("q2",)
    assert request.goal == GOAL_PR
    assert m.phase == Phase.FAULT and m.failed == ["q2"]
    # The same fault again changes nothing.
    assert m.on_fault(lost("q2"), 1.06) == []
    # Once the controller reports the new law, its phases are mirrored again.
    m.on_controller_status("iterative_steering", Phase.ALIGNMENT, 0, False, 1.1)
    assert m.phase == Phase.ALIGNMENT


def test_losing_both_distal_actuators_of_xyrr_full_switches_to_dfl_with_the_time_left():
    m = PhaseMachine(load_robot("xyrr_full"))
    m.start_goal(goal("track", (1.0, 2.0, 0.0, math.pi / 4), duration=10.0), 0.0)
    (request,) = commands(m.on_fault(lost("q3", "q4"), 1.0))
    assert request.law == "dfl_tracking"
    assert set(request.passive_joints) == {"q3", "q4"}
    assert request.duration == pytest.approx(9.0)
    assert request.plan_start == ()  # planned from where the robot is


def test_a_fault_that_leaves_no_designed_law_aborts_the_goal_and_holds():
    m = PhaseMachine(load_robot("pr_full"))
    m.start_goal(goal(), 0.0)
    actions = m.on_fault(lost("q1"), 1.0)
    (hold,) = commands(actions)
    assert hold.law == "hold" and hold.passive_joints == ("q1",)
    (finish,) = finishes(actions)
    assert not finish.success
    assert "no regulate controller is designed for the P_u R_a robot" in finish.message
    assert m.phase == Phase.FAULT and "holding" in m.message


def test_lost_joint_states_abort_the_goal_and_brake_through_the_live_controller():
    m = PhaseMachine(load_robot("pr"))
    m.start_goal(goal(), 0.0)
    actions = m.on_health(states_ok=False, controller_ok=True, t=3.0)
    assert [r.law for r in commands(actions)] == ["brake"]
    assert not finishes(actions)[0].success
    assert m.phase == Phase.FAULT and "joint states" in m.message


def test_a_dead_controller_is_not_sent_commands():
    m = PhaseMachine(load_robot("pr"))
    m.start_goal(goal(), 0.0)
    actions = m.on_health(states_ok=True, controller_ok=False, t=3.0)
    assert commands(actions) == []
    assert "controller" in m.message


def test_a_goal_no_law_is_designed_for_fails_at_once():
    m = PhaseMachine(load_robot("pr"))
    actions = m.start_goal(goal("track", duration=5.0), 0.0)
    assert commands(actions) == []
    assert not finishes(actions)[0].success


def test_clearing_faults_while_the_stack_is_lost_keeps_it_lost_and_sends_nothing():
    m = PhaseMachine(load_robot("pr_full"))
    m.start_goal(goal(), 0.0)
    m.on_fault(lost("q2"), 1.0)
    m.on_health(states_ok=False, controller_ok=True, t=2.0)
    actions = m.clear_faults(2.5)
    assert m.failed == [] and m.phase == Phase.FAULT and m.message.startswith("lost")
    assert commands(actions) == []
    # still lost: no second brake, as before the clear
    assert m.on_health(states_ok=False, controller_ok=True, t=3.0) == []


def test_clearing_faults_recaptures_a_hold_with_every_actuator_from_a_fault_tolerant_law():
    m = PhaseMachine(load_robot("pr_full"))
    m.start_goal(goal(), 0.0)
    m.on_fault(lost("q2"), 1.0)            # iterative steering for the P_a R_u that remains
    m.cancel(2.0)
    actions = m.clear_faults(2.5)
    (hold,) = commands(actions)
    assert hold.law == "hold" and hold.passive_joints == ()
    assert m.phase == Phase.HOLD and m.failed == []


@pytest.mark.parametrize("phase", ["tracking_lost", "singular_hold"])
def test_a_law_that_gave_up_ends_the_goal_at_once_with_its_reason_and_holds(phase):
    m = PhaseMachine(load_robot("xyrr"))
    m.start_goal(goal("track", (1.0, 2.0, 0.0, math.pi / 4), duration=10.0), 0.0)
    assert not m.on_controller_status("dfl_tracking", "tracking", 0, False, 1.0)
    actions = m.on_controller_status("dfl_tracking", phase, 0, False, 2.5,
                                     note="tracking lost at plan time 2.5 s: ...")
    (finish,) = finishes(actions)
    assert not finish.success
    assert f"dfl_tracking gave up ({phase})" in finish.message
    assert "tracking lost at plan time 2.5 s" in finish.message
    assert [r.law for r in commands(actions)] == ["hold"]
    assert m.goal is None and m.phase == Phase.HOLD
    # a stale status of the law that gave up changes nothing more
    assert not m.on_controller_status("dfl_tracking", phase, 0, False, 2.6)


def test_a_dfl_regulation_that_ends_off_its_goal_is_corrected_from_where_the_robot_is():
    from uam_control.supervisor.goal_settings import RegulateSettings
    m = PhaseMachine(load_robot("xyrr"), GoalSettings(settle_time=0.2),
                     RegulateSettings(regulate_dfl_corrections=2,
                                      regulate_dfl_correction_wait=0.5))
    target = (2.0, 2.0, 1.0, 0.5)
    (first,) = commands(m.start_goal(goal("regulate", target), 0.0))
    off = np.array(target) + np.array([0.0, 0.0, 3e-3, -2e-3])   # the links drifted off
    drift = np.array([0.0, 0.0, 4e-4, -6e-4])
    sent = []
    for k in range(3):
        # the motion ends (the law holds the base, done) with the links off the goal
        m.on_controller_status("dfl_tracking", "hold", 0, True, 10.0 + 20 * k, m.sequence)
        for t in np.arange(10.0 + 20 * k, 11.0 + 20 * k, 0.01):
            sent += commands(m.on_state(t, off, drift))
            # statuses of the motion that ended do not count for the correction
            m.on_controller_status("dfl_tracking", "hold", 0, True, t, first.sequence)
    assert [r.law for r in sent] == ["dfl_tracking"] * 2       # two corrections, no more
    assert [r.sequence for r in sent] == [first.sequence + 1, first.sequence + 2]
    assert all(r.goal == target and r.plan_start == () for r in sent)
    assert "correction 2 of 2" in m.message
    assert m.goal is not None                                  # the goal still runs


def test_a_dfl_regulation_within_its_tolerance_is_not_corrected():
    m = PhaseMachine(load_robot("xyrr"), GoalSettings(settle_time=5.0))
    target = (2.0, 2.0, 1.0, 0.5)
    m.start_goal(goal("regulate", target), 0.0)
    m.on_controller_status("dfl_tracking", "hold", 0, True, 10.0, m.sequence)
    for t in np.arange(10.0, 12.0, 0.01):
        assert commands(m.on_state(t, np.array(target) + 5e-4, np.zeros(4))) == []


def test_the_correction_of_xyrr_full_without_q4_idles_q3_like_the_switch():
    m = PhaseMachine(load_robot("xyrr_full"))
    target = (2.0, 2.0, 1.0, 0.5)
    m.start_goal(goal("regulate", target), 0.0)
    (switch,) = commands(m.on_fault(lost("q4"), 1.0))
    assert switch.law == "dfl_tracking" and set(switch.passive_joints) == {"q3", "q4"}
    m.on_controller_status("dfl_tracking", "hold", 0, True, 12.0, m.sequence)
    sent = []
    for t in np.arange(12.0, 13.0, 0.01):
        sent += commands(m.on_state(t, np.array(target) + 3e-3, np.zeros(4)))
    (correction,) = sent
    assert correction.law == "dfl_tracking" and set(correction.passive_joints) == {"q3", "q4"}
