"""Goals with bad input are refused with a message naming the field."""

import math

import numpy as np
import pytest

from uam_control.supervisor.goal_validation import validate_goal
from uam_control.laws.law_request import LawError
from uam_common.robot_spec import load_robot

DEFAULTS = {"position_tolerance": 1e-3, "velocity_tolerance": 1e-3, "timeout": 100.0,
            "timeout_margin": 10.0, "regulate_duration": 10.0,
            "compensator_start": [0.4, 0.0, 0.0, 0.0], "compensator_end": [0.2, 0.0, 0.0, 0.0]}
XYRR_START = np.array([1.0, 1.0, 0.0, math.pi / 8])


def check(robot_name, kind, field, **fields):
    robot = load_robot(robot_name)
    base = dict(joint_names=[], positions=[0.0] * robot.n, position_tolerance=0.0,
                velocity_tolerance=0.0, timeout=0.0)
    base.update(fields)
    with pytest.raises(LawError) as error:
        validate_goal(robot, robot, kind, defaults=DEFAULTS, now=0.0,
                      q_now=XYRR_START if robot.structure == "xyrr" else None, **base)
    assert error.value.field.startswith(field), error.value
    return str(error.value)


@pytest.mark.parametrize("fields,field", [
    (dict(positions=[math.nan, 0.0]), "positions"),
    (dict(positions=[math.inf, 0.0]), "positions"),
    (dict(positions=[0.0]), "positions"),
    (dict(joint_names=["q1", "elbow"], positions=[0.0, 0.0]), "joint_names[1]"),
    (dict(joint_names=["q1", "q1"], positions=[0.0, 0.0]), "joint_names"),
    (dict(joint_names=["q1"], positions=[0.0]), "joint_names"),
    (dict(positions=[50.0, 0.0]), "positions"),
    (dict(position_tolerance=-1.0), "position_tolerance"),
    (dict(velocity_tolerance=math.nan), "velocity_tolerance"),
    (dict(timeout=math.inf), "timeout"),
])
def test_bad_regulate_goal_is_refused_naming_the_field(fields, field):
    check("pr", "regulate", field, **fields)


def test_unreachable_goal_says_so():
    assert "unreachable" in check("pr", "regulate", "positions", positions=[50.0, 0.0])


@pytest.mark.parametrize("fields,field", [
    (dict(duration=-3.0), "duration"),
    (dict(duration=math.nan), "duration"),
    (dict(duration=10.0, compensator_start=[0.4]), "compensator_start"),
    (dict(duration=10.0, compensator_end=[0.2, 0.0, math.nan, 0.0]), "compensator_end"),
    (dict(duration=10.0, plan_start=[1.0, 2.0]), "plan_start"),
])
def test_bad_track_goal_is_refused_naming_the_field(fields, field):
    check("xyrr", "track", field, positions=[1.0, 2.0, 0.0, math.pi / 4], **fields)


def test_a_duration_of_0_is_refused_for_laws_other_than_dfl():
    message = check("pr_full", "track", "duration", positions=[0.0, 0.5], duration=0.0)
    assert "DFL" in message


def test_track_goal_on_the_pr_robot_is_refused_pointing_to_regulate():
    message = check("pr", "track", "goal", duration=5.0)
    assert "/regulate" in message


def test_a_motion_the_planner_refuses_is_refused_before_it_starts():
    # A pure translation with everything on one line: z'' cannot turn (no regular plan).
    message = check("xyrr", "track", "", positions=[3.0, 1.0, 0.0, 0.0], duration=10.0,
                    plan_start=[1.0, 1.0, 0.0, 0.0])
    assert "planner refuses" in message


def test_good_goals_are_completed_with_defaults():
    robot = load_robot("pr")
    g = validate_goal(robot, robot, "regulate", [], [0.0, 0.5], position_tolerance=0.0,
                      velocity_tolerance=0.0, timeout=0.0, defaults=DEFAULTS, now=2.0)
    assert g.position == (0.0, 0.5) and g.position_tolerance == 1e-3 and g.timeout == 100.0
    assert g.accepted_at == 2.0
    xyrr = load_robot("xyrr")
    t = validate_goal(xyrr, xyrr, "track", ["q4", "q3", "y", "x"], [math.pi / 4, 0.0, 2.0, 1.0],
                      position_tolerance=0.0, velocity_tolerance=0.0, timeout=0.0,
                      defaults=DEFAULTS, now=0.0, duration=10.0, q_now=XYRR_START)
    assert t.position == (1.0, 2.0, 0.0, math.pi / 4)  # reordered to robot order
    assert t.timeout == 20.0


@pytest.mark.parametrize("q2", [0.0, math.pi, -math.pi])
def test_a_pr_goal_that_moves_q2_from_rest_on_its_invariant_set_is_refused_naming_why(q2):
    robot = load_robot("pr")
    with pytest.raises(LawError, match="positions.*sin\\(q2\\) = 0") as error:
        validate_goal(robot, robot, "regulate", [], [0.0, 0.785], position_tolerance=0.0,
                      velocity_tolerance=0.0, timeout=0.0, defaults=DEFAULTS, now=0.0,
                      q_now=np.array([0.0, q2]), qdot_now=np.zeros(2))
    assert error.value.field == "positions"
    assert "initial_position" in str(error.value)


def test_from_the_invariant_set_a_goal_for_q1_only_or_a_moving_start_is_accepted():
    robot = load_robot("pr")
    common = dict(position_tolerance=0.0, velocity_tolerance=0.0, timeout=0.0,
                  defaults=DEFAULTS, now=0.0)
    # q2 stays where it is: only q1 moves (sin q2 = 0 keeps q2 still, which is the goal)
    validate_goal(robot, robot, "regulate", [], [0.5, 0.0], q_now=np.zeros(2),
                  qdot_now=np.zeros(2), **common)
    # q2 moving: it leaves the invariant set by itself
    validate_goal(robot, robot, "regulate", [], [0.0, 0.785], q_now=np.zeros(2),
                  qdot_now=np.array([0.0, 0.1]), **common)
    # q2 just off 0 (a noisy measurement): accepted, the law can move it
    validate_goal(robot, robot, "regulate", [], [0.0, 0.785], q_now=np.array([0.0, 1e-4]),
                  qdot_now=np.zeros(2), **common)


def test_a_goal_preempting_a_moving_xyrr_is_checked_as_the_controller_plans_it_from_that_state():
    from uam_control.laws.law_request import LawRequest
    from uam_control.laws.registry import REST_SPEED, make_law
    from uam_control.laws.settings import LawSettings
    robot = load_robot("xyrr")
    goal = [1.0, 2.0, 0.0, math.pi / 4]
    common = dict(position_tolerance=0.0, velocity_tolerance=0.0, timeout=0.0,
                  defaults=DEFAULTS, now=0.0, q_now=XYRR_START)

    def law_for(g, qdot):
        request = LawRequest("dfl_tracking", tuple(goal), g.duration)
        return make_law(robot, robot, request, 0.0, XYRR_START, qdot, LawSettings(), 1e-3)

    moving = np.array([0.3, -0.2, 0.5, -0.4])
    g = validate_goal(robot, robot, "track", [], goal, duration=10.0, qdot_now=moving,
                      **common)
    law = law_for(g, moving)
    assert law.plan.duration == g.duration
    assert law.plan.qdot_start == pytest.approx(moving)       # planned from the moving state
    # nearly at rest (a held robot): the rest-to-rest planner, the paper's values
    still = np.full(4, 0.5 * REST_SPEED)
    g = validate_goal(robot, robot, "track", [], goal, duration=10.0, qdot_now=still,
                      **common)
    law = law_for(g, still)
    assert g.duration == law.plan.duration == 10.0
    assert tuple(law.plan.xi_start) == tuple(DEFAULTS["compensator_start"])


def test_a_velocity_that_is_not_a_number_counts_as_moving():
    from uam_control.laws.registry import REST_SPEED, is_moving
    assert is_moving([0.0, math.nan, 0.0, 0.0])
    assert not is_moving([REST_SPEED, -REST_SPEED, 0.0, 0.0])
    assert is_moving([0.0, 0.0, 0.0, 1.01 * REST_SPEED])


@pytest.mark.parametrize("robot_name", ["pendubot", "acrobot"])
def test_a_gravity_arm_takes_the_upright_and_refuses_any_other_goal(robot_name):
    robot = load_robot(robot_name)
    kwargs = dict(joint_names=[], position_tolerance=0.0, velocity_tolerance=0.0,
                  timeout=0.0, defaults=DEFAULTS, now=0.0, q_now=np.zeros(2),
                  qdot_now=np.zeros(2))
    for upright in ([math.pi, 0.0], [-math.pi, 2.0 * math.pi]):     # modulo 2 pi
        assert validate_goal(robot, robot, "regulate", positions=upright, **kwargs)
    message = check(robot_name, "regulate", "positions", positions=[1.0, 0.0])
    assert "upright" in message
    assert "no track controller" in check(robot_name, "track", "goal",
                                          positions=[math.pi, 0.0], duration=2.0)


# -- the CP-hinged chains (issue 15) ---------------------------------------------------
HANGING = (0.0, 0.0, -math.pi / 2, 0.0, 0.0)


def chain_goal(robot, effective, kind="track", q_now=HANGING, **fields):
    base = dict(joint_names=[], positions=[1.0, 0.5, -math.pi / 2, 0.0, 0.0],
                position_tolerance=0.0, velocity_tolerance=0.0, timeout=0.0, duration=5.0,
                q_now=np.array(q_now, dtype=float), qdot_now=np.zeros(robot.n))
    base.update(fields)
    return validate_goal(robot, effective, kind, defaults=DEFAULTS, now=0.0, **base)


def test_a_chain_goal_at_hanging_rest_is_accepted_with_its_motion_time():
    robot = load_robot("xyrrr_vertical")
    assert chain_goal(robot, robot).duration == 5.0
    assert chain_goal(robot, robot, kind="regulate").duration == DEFAULTS["regulate_duration"]


@pytest.mark.parametrize("fields,field,needle", [
    (dict(positions=[1.0, 0.5, -1.0, 0.0, 0.0]), "positions", "not a rest configuration"),
    (dict(duration=0.0), "duration", "paper's XYRR robot only"),
    (dict(open_loop=True), "open_loop", "dfl_tracking"),
    (dict(compensator_end=[0.2, 0.0, 0.0, 0.0]), "compensator_end", "XYRR"),
    (dict(duration=0.05), "duration", "no regular DFL plan of 0.05 s"),
])
def test_a_chain_goal_it_cannot_run_is_refused_naming_the_field(fields, field, needle):
    robot = load_robot("xyrrr_vertical")
    with pytest.raises(LawError) as error:
        chain_goal(robot, robot, **fields)
    assert error.value.field == field and needle in str(error.value), error.value


def test_a_chain_goal_with_idled_spare_actuators_is_planned_on_the_chain_the_law_runs():
    robot = load_robot("xyrrr_full")
    effective = robot.with_passive(["q5"])      # q3, q4 idled into (XY)_a (RRR)_u
    goal = chain_goal(robot, effective, q_now=(1.0, 1.0, 0.0, 0.3, 0.2),
                      positions=[2.0, 2.0, 1.0, 0.5, -0.3], duration=10.0)
    assert goal.duration == 10.0


def test_a_believed_model_that_is_no_cp_hinged_chain_is_refused_naming_the_model():
    from uam_control.models.model_settings import ModelSettings
    robot = load_robot("xyrrr_vertical")
    defaults = dict(DEFAULTS, model=ModelSettings(mass_scale=1.02))
    with pytest.raises(LawError) as error:
        validate_goal(robot, robot, "track", defaults=defaults, now=0.0, joint_names=[],
                      positions=[1.0, 0.5, -math.pi / 2, 0.0, 0.0], position_tolerance=0.0,
                      velocity_tolerance=0.0, timeout=0.0, duration=5.0,
                      q_now=np.array(HANGING), qdot_now=np.zeros(5))
    assert error.value.field == "model" and "centre of percussion" in str(error.value)
