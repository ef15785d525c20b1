"""After a fault, a law for the robot as it is: idled spare actuators, derated ones kept,
stuck ones refused, combinations without a designed law held, later faults re-selected."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.supervisor.law_selection import choose_law
from uam_control.supervisor.phase_machine import Goal, Phase, PhaseMachine

from conftest import CONFIG

GOAL_PR = (0.0, math.pi / 4)
GOAL_XYRR = (2.0, 2.0, 1.0, 0.5)


def report(name, kind="torque_loss", fraction=math.nan, stuck=math.nan):
    """A fault report with the fields the supervisor reads (as FaultReport has them)."""
    return SimpleNamespace(joint_name=name, kind=kind, delivered_fraction=fraction,
                           stuck_effort=stuck)


def goal(kind, position, duration=0.0):
    return Goal(kind, tuple(position), 1e-3, 1e-3, 100.0, duration)


def commands(actions):
    return [a.request for a in actions if a.kind == "command"]


def finishes(actions):
    return [a for a in actions if a.kind == "finish"]


def logs(actions):
    return [a.message for a in actions if a.kind == "log"]


# ------------------------------------------------------------------ law selection
@pytest.mark.parametrize("lost_joint,idled", [("q3", ("q4",)), ("q4", ("q3",))])
def test_xyrr_full_losing_one_distal_actuator_runs_dfl_with_the_other_idled(lost_joint, idled):
    effective = load_robot("xyrr_full").with_passive([lost_joint])
    for kind in ("regulate", "track"):
        choice = choose_law(kind, effective)
        assert choice.law == "dfl_tracking" and choice.idled == idled
        assert choice.reason.startswith(f"{idled[0]} idled: its actuator works but no law "
                                        f"is designed for")


def test_the_idle_message_names_the_robot_no_law_is_designed_for():
    choice = choose_law("regulate", load_robot("xyrr_full").with_passive(["q3"]))
    assert choice.reason == ("q4 idled: its actuator works but no law is designed for "
                             "P_a P_a R_u R_a")


@pytest.mark.parametrize("robot,passive", [("pr_full", ["q1"]), ("xyrr_full", ["x"]),
                                           ("xyrr_full", ["y", "q4"]), ("pr", ["q1"])])
def test_robots_missing_an_actuator_every_designed_pattern_needs_have_no_law(robot, passive):
    effective = load_robot(robot).with_passive(passive)
    for kind in ("regulate", "track"):
        choice = choose_law(kind, effective)
        assert choice.law is None and choice.idled == ()
        assert f"no {kind} controller is designed for the" in choice.reason


def test_a_track_goal_on_pr_is_refused_even_with_a_spare_actuator_to_idle():
    # P_a R_u has no track law; idling cannot invent one.
    assert choose_law("track", load_robot("pr")).law is None


def test_a_stuck_joint_on_a_robot_without_gravity_leaves_no_law_naming_joint_and_effort():
    effective = load_robot("pr_full").with_passive(["q2"])
    choice = choose_law("regulate", effective, stuck={"q2": 3.2})
    assert choice.law is None
    assert "q2" in choice.reason and "+3.2 N m" in choice.reason
    assert "no rest configuration" in choice.reason


def test_a_stuck_joint_is_never_idled_into_a_pattern():
    # xyrr_full with q3 stuck: idling q4 would give the DFL pattern, but q3 pushes on.
    effective = load_robot("xyrr_full").with_passive(["q3"])
    assert choose_law("regulate", effective).law == "dfl_tracking"
    choice = choose_law("regulate", effective, stuck={"q3": -4.0})
    assert choice.law is None and "q3" in choice.reason and "-4 N m" in choice.reason


def test_a_stuck_prism_is_named_in_newtons():
    effective = load_robot("xyrr_full").with_passive(["x"])
    assert "+12 N:" in choose_law("track", effective, stuck={"x": 12.0}).reason


def test_a_derated_actuator_counts_as_actuated():
    spec = load_robot("pr_full")
    derated = spec.with_changes(effort_limit=spec.effort_limit * np.array([1.0, 0.5]))
    assert choose_law("regulate", derated).law == "computed_torque"


# ------------------------------------------------------------------ the phase machine
def test_partial_loss_on_pr_full_keeps_computed_torque_with_q2_derated():
    m = PhaseMachine(load_robot("pr_full"))
    m.start_goal(goal("regulate", GOAL_PR), 0.0)
    (request,) = commands(m.on_fault([report("q2", "partial", fraction=0.5)], 1.0))
    assert request.law == "computed_torque" and request.passive_joints == ()
    assert request.derated_joints == ("q2",) and request.delivered_fractions == (0.5,)
    assert m.effective.effort_limit.tolist() == [100.0, 25.0]
    assert m.failed == ["q2"] and "q2 derated to 50 %" in m.message


def test_xyrr_full_losing_q3_switches_to_dfl_with_q4_idled_and_says_so():
    m = PhaseMachine(load_robot("xyrr_full"))
    m.start_goal(goal("regulate", GOAL_XYRR), 0.0)
    actions = m.on_fault([report("q3")], 1.0)
    (request,) = commands(actions)
    assert request.law == "dfl_tracking" and set(request.passive_joints) == {"q3", "q4"}
    assert finishes(actions) == []
    said = "q4 idled: its actuator works but no law is designed for P_a P_a R_u R_a"
    assert said in m.message and any(said in text for text in logs(actions))
    assert m.passive_joints == ["q3", "q4"]         # what /supervisor/state reports
    assert m.effective.actuated.tolist() == [True, True, False, True]  # q4 still works


def test_then_losing_the_idled_q4_keeps_the_dfl_motion_without_a_replan_or_abort():
    m = PhaseMachine(load_robot("xyrr_full"))
    m.start_goal(goal("regulate", GOAL_XYRR), 0.0)
    (first,) = commands(m.on_fault([report("q3")], 1.0))
    actions = m.on_fault([report("q4")], 2.0)
    assert commands(actions) == [] and finishes(actions) == []
    assert m.goal is not None and m.active_law == "dfl_tracking"
    assert "dfl_tracking continues" in m.message and m.failed == ["q3", "q4"]


def test_then_losing_q1_holds_and_says_no_law_is_designed():
    m = PhaseMachine(load_robot("xyrr_full"))
    m.start_goal(goal("regulate", GOAL_XYRR), 0.0)
    m.on_fault([report("q3")], 1.0)
    actions = m.on_fault([report("x")], 2.0)
    (hold,) = commands(actions)
    assert hold.law == "hold" and set(hold.passive_joints) == {"x", "q3"}  # q4 holds too
    (finish,) = finishes(actions)
    assert not finish.success
    assert "no regulate controller is designed for the P_u P_a R_u R_a robot" in finish.message
    assert m.phase == Phase.FAULT and m.goal is None


def test_a_stuck_actuator_gives_up_the_goal_and_holds_with_the_working_actuators():
    m = PhaseMachine(load_robot("pr_full"))
    m.start_goal(goal("regulate", GOAL_PR), 0.0)
    actions = m.on_fault([report("q2", "stuck", stuck=2.5)], 1.0)
    (hold,) = commands(actions)
    assert hold.law == "hold" and hold.passive_joints == ("q2",)
    (finish,) = finishes(actions)
    assert not finish.success
    for text in (finish.message, m.message):
        assert "q2 is stuck at +2.5 N m" in text and "no rest configuration" in text
    assert m.phase == Phase.FAULT and m.stuck == {"q2": 2.5}


def test_after_a_stuck_fault_a_new_goal_is_refused_with_the_same_reason():
    m = PhaseMachine(load_robot("pr_full"))
    m.on_fault([report("q2", "stuck", stuck=-1.0)], 1.0)
    (finish,) = finishes(m.start_goal(goal("regulate", GOAL_PR), 2.0))
    assert not finish.success and "q2 is stuck at -1 N m" in finish.message


def test_an_unknown_fault_is_treated_as_a_loss():
    m = PhaseMachine(load_robot("pr_full"))
    m.start_goal(goal("regulate", GOAL_PR), 0.0)
    (request,) = commands(m.on_fault([report("q2", "unknown")], 1.0))
    assert request.law == "iterative_steering" and request.passive_joints == ("q2",)


def test_the_same_partial_fault_reported_again_changes_nothing_but_a_loss_after_it_does():
    m = PhaseMachine(load_robot("pr_full"))
    m.start_goal(goal("regulate", GOAL_PR), 0.0)
    m.on_fault([report("q2", "partial", fraction=0.5)], 1.0)
    assert m.on_fault([report("q2", "partial", fraction=0.52)], 1.5) == []
    (request,) = commands(m.on_fault([report("q2")], 2.0))
    assert request.law == "iterative_steering" and request.derated_joints == ()


def test_a_derated_joint_idled_into_a_pattern_is_not_sent_as_derated():
    m = PhaseMachine(load_robot("xyrr_full"))
    m.start_goal(goal("regulate", GOAL_XYRR), 0.0)
    (request,) = commands(m.on_fault([report("q3"), report("q4", "partial", fraction=0.3)],
                                     1.0))
    assert request.law == "dfl_tracking" and set(request.passive_joints) == {"q3", "q4"}
    assert request.derated_joints == ()


def test_a_hold_after_a_fault_keeps_the_derated_limit():
    m = PhaseMachine(load_robot("pr_full"))
    (hold,) = commands(m.on_fault([report("q2", "partial", fraction=0.25)], 1.0))
    assert hold.law == "hold" and hold.derated_joints == ("q2",)
    assert hold.delivered_fractions == (0.25,)


def test_clearing_the_faults_forgets_the_health():
    m = PhaseMachine(load_robot("pr_full"))
    m.on_fault([report("q2", "stuck", stuck=1.0)], 1.0)
    (hold,) = commands(m.clear_faults(2.0))
    assert hold.passive_joints == () and m.health == {} and m.stuck == {}
    assert m.effective.effort_limit.tolist() == [100.0, 50.0]


def test_a_refined_stuck_effort_is_kept_and_said_without_a_new_command():
    m = PhaseMachine(load_robot("pr_full"))
    m.start_goal(goal("regulate", GOAL_PR), 0.0)
    m.on_fault([report("q2", "stuck", stuck=2.5)], 1.0)
    actions = m.on_fault([report("q2", "stuck", stuck=2.6)], 1.2)
    assert commands(actions) == [] and finishes(actions) == []
    assert m.stuck == {"q2": 2.6} and "q2 is stuck at +2.6 N m" in m.message
    (finish,) = finishes(m.start_goal(goal("regulate", GOAL_PR), 2.0))
    assert "q2 is stuck at +2.6 N m" in finish.message


def test_a_stuck_fault_without_a_goal_says_why_no_goal_can_be_reached():
    m = PhaseMachine(load_robot("pr_full"))
    (hold,) = commands(m.on_fault([report("q2", "stuck", stuck=-3.0)], 1.0))
    assert hold.law == "hold" and "q2 is stuck at -3 N m" in m.message


# -- the Table I analysis behind the choice --------------------------------------------
def test_the_xyrrr_arm_losing_its_three_revolute_actuators_gets_the_chains_dfl():
    effective = load_robot("xyrrr_full").with_passive(["q3", "q4", "q5"])
    for kind in ("regulate", "track"):
        assert choose_law(kind, effective).law == "dfl_tracking"


def test_a_vertical_chain_gets_the_dfl_of_its_family():
    for name in ("xyr_vertical", "xyrr_vertical", "xyrrr_vertical", "xyr"):
        assert choose_law("track", load_robot(name)).law == "dfl_tracking", name


def test_a_robot_with_an_integrable_constraint_is_refused_with_the_reason():
    choice = choose_law("regulate", load_robot(_table_one("ru_ra")))
    assert choice.law is None
    assert "R_u R_a" in choice.reason and "integrable" in choice.reason


def test_an_arm_whose_gravity_is_not_the_swingups_convention_is_refused_naming_it():
    choice = choose_law("regulate", load_robot(_table_one("ru_ra_gravity")))
    assert choice.law is None and "gravity along +x" in choice.reason


def test_the_gravity_arms_keep_their_swingup():
    assert choose_law("regulate", load_robot("pendubot")).law == "swingup"
    assert choose_law("regulate", load_robot("rr_full").with_passive(["q1"])).law == "swingup"


def test_a_chain_not_hinged_at_the_centre_of_percussion_has_no_law_and_says_why():
    robot = load_robot("xyrr").with_changes(link_length=np.array([0.0, 0.0, 0.8, 1.0]))
    choice = choose_law("track", robot)
    assert choice.law is None and "centre of percussion" in choice.reason


def _table_one(name):
    return str(CONFIG / "robots" / "table_one" / f"{name}.yaml")
