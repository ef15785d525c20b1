"""The paper's examples, run offline (MuJoCo plant, the stack's cores, no ROS), measured.

These are the issue's acceptance numbers checked against the experiments' own criteria and
the paper: phase order, final errors, fault detection delay and isolation. The same
experiments run through the ROS nodes in test_experiments_end_to_end.py.
"""

import math

import numpy as np
import pytest

from uam_experiments.experiment_config import load_experiment
from uam_experiments.offline_runner import run_offline
from uam_control.supervisor.phase_machine import position_error

from conftest import CONFIG

pytestmark = pytest.mark.timeout(300)


def experiment(name):
    return load_experiment(str(CONFIG / "experiments" / f"{name}.yaml"))


def law_phases(result, law):
    phases = []
    for _, name, phase in result.phases:
        if name == law and (not phases or phases[-1] != phase):
            phases.append(phase)
    return phases


def final_errors(exp, result):
    e = position_error(exp.robot, exp["goal.positions"], result.position[-1])
    return np.max(np.abs(e)), np.max(np.abs(result.velocity[-1]))


def test_pr_example_aligns_then_coasts_then_contracts_to_the_goal():
    exp = experiment("pr_setpoint")
    result = run_offline(exp)
    assert result.goal_success, result.goal_message
    phases = law_phases(result, "iterative_steering")
    assert phases[:3] == ["alignment", "transition", "contraction"]
    e, v = final_errors(exp, result)
    assert e < 1e-3 and v < 1e-3
    # Effort within the actuator's bound and zero on the passive joint.
    assert result.max_abs_effort[0] <= exp.robot.effort_limit[0] + 1e-9
    assert result.max_abs_effort[1] == 0.0
    # During the transition the passive joint coasts: a = 0 means q1 at rest and q2' const.
    start, end = [t for t, law, p in result.phases if p == "transition"][0], \
        [t for t, law, p in result.phases if p == "contraction"][0]
    inside = (result.t > start + 0.05) & (result.t < end - 0.05)
    coast = result.velocity[inside, 1]
    assert np.ptp(coast) < 1e-4 * abs(coast.mean())
    assert np.max(np.abs(result.velocity[inside, 0])) < 1e-4


def test_pr_example_with_unmodelled_friction_still_converges_with_realignment():
    exp = experiment("pr_setpoint_friction")
    result = run_offline(exp)
    assert result.goal_success, result.goal_message
    e, v = final_errors(exp, result)
    assert e < 1e-3 and v < 1e-3
    assert "realignment" in law_phases(result, "iterative_steering")


def test_xyrr_example_tracks_the_plan_to_the_goal_and_the_last_links_turn_a_full_circle():
    exp = experiment("xyrr_dfl")
    result = run_offline(exp)
    assert result.goal_success, result.goal_message
    e, v = final_errors(exp, result)
    assert e < 1e-4 and v < 1e-3
    link3 = np.unwrap(result.position[:, 2])
    assert link3[-1] - link3[0] == pytest.approx(2 * math.pi, abs=1e-3)  # paper: +360 deg


def test_pr_full_losing_q2_is_detected_within_50_ms_isolated_and_regulated_by_steering():
    exp = experiment("pr_fault")
    result = run_offline(exp)
    assert [f.joint_name for f in result.faults] == ["q2"]
    fault = result.faults[0]
    assert fault.kind == "torque_loss"
    assert 0.0 <= fault.detection_time - 1.0 <= 0.05
    assert [law for _, law, _ in result.phases][-1] == "iterative_steering"
    assert result.goal_success, result.goal_message
    e, v = final_errors(exp, result)
    assert e < 1e-3 and v < 1e-3


@pytest.mark.parametrize("name", ["pr_setpoint", "xyrr_dfl"])
def test_no_nominal_experiment_raises_a_fault_even_with_position_noise(name):
    # (pr_setpoint with noise settles for ~200 s of sim time: the longest offline test)
    exp = experiment(name)
    result = run_offline(exp, overrides={
        "sim_node": {"position_noise": 1e-4},
        "supervisor_node": {"fault_detection.enabled": True}})
    assert result.faults == [], name


def with_values(exp, **changes):
    import dataclasses
    values = dict(exp.values)
    for key, value in changes.items():
        values[f"experiment.{key}"] = value
    return dataclasses.replace(exp, values=values)


def test_xyrr_plan_applied_open_loop_to_mujoco_at_1khz_ends_near_the_goal():
    exp = with_values(experiment("xyrr_dfl"), **{"goal.open_loop": True})
    result = run_offline(exp)
    assert [law for _, law, _ in result.phases][-1] == "dfl_open_loop"
    e, v = final_errors(exp, result)
    assert e < 1e-3 and v < 1e-3


def test_xyrr_off_trajectory_start_converges_onto_the_plan_before_t():
    from uam_control.models.xyrr_kinematics import cp4
    exp = experiment("xyrr_tracking")
    result = run_offline(exp)
    assert result.goal_success, result.goal_message
    # The output error starts at the 5 cm offset and is below 1e-3 m at T.
    z = cp4(exp.robot, result.position)
    z_goal = cp4(exp.robot, np.array([exp["goal.positions"]]))[0]
    at_t = np.searchsorted(result.t, exp["goal.duration"])
    assert np.hypot(*(z[at_t] - z_goal)) < 1e-3
    e, v = final_errors(exp, result)
    assert e < 1e-3 and v < 1e-3


def pr_goal(start, goal, duration=200.0):
    import yaml
    from uam_experiments.experiment_config import experiment_from_document
    doc = yaml.safe_load((CONFIG / "experiments" / "pr_setpoint.yaml").read_text())
    e = doc["experiment"]
    e["start"]["position"], e["goal"]["positions"], e["duration"] = start, goal, duration
    return experiment_from_document(doc, path="pr_goal")


def test_a_goal_that_only_moves_q1_with_q2_across_the_prism_is_reached():
    # Issue 14: from (0, pi/2) to (0.5, pi/2) used to end 0.02 rad off after 120 s.
    exp = pr_goal([0.0, math.pi / 2], [0.5, math.pi / 2])
    result = run_offline(exp, record_every=10, stop_after_goal=0.0)
    assert result.goal_success, result.goal_message
    assert "approach" in law_phases(result, "iterative_steering")
    e, v = final_errors(exp, result)
    assert e < 1e-3 and v < 1e-3


def test_a_goal_on_the_prism_line_is_refused_at_once_naming_why():
    exp = pr_goal([1.0, -math.pi / 4], [-5.0, 0.0])
    result = run_offline(exp, record_every=10, stop_after_goal=0.0)
    assert not result.goal_success
    assert "link along the prism" in result.goal_message
    assert result.sim_time < 0.1
