"""After the switch, a law for the robot as it is, end to end offline (MuJoCo plant, the
stack's cores): a partial loss keeps computed torque with the actuator derated, a lost
distal actuator of xyrr_full leaves DFL with the other idled, a stuck actuator gives the
goal up naming joint and effort."""

import math

import numpy as np
import pytest
import yaml

from uam_control.supervisor.phase_machine import position_error
from uam_experiments.experiment_config import experiment_from_document
from uam_experiments.offline_runner import run_offline

pytestmark = pytest.mark.timeout(300)

PR_START, PR_GOAL = [1.0, -math.pi / 4], [0.0, math.pi / 4]
XYRR_START, XYRR_GOAL = [1.0, 1.0, 0.0, math.pi / 8], [2.0, 2.0, 1.0, 0.5]


def experiment(name, robot, start, goal, fault, duration, supervisor):
    joint, kind, fraction = fault
    return experiment_from_document({
        "experiment": {
            "name": name, "description": name, "robot": robot, "mode": "lockstep",
            "figures": robot.removesuffix("_full"),
            "duration": duration, "start": {"position": start},
            "goal": {"action": "regulate", "positions": goal,
                     "position_tolerance": 1e-3, "velocity_tolerance": 1e-3},
            "faults": {"joints": [joint], "kinds": [kind], "at_times": [1.0],
                       "fractions": [fraction]},
        },
        "supervisor_node": {"ros__parameters": supervisor},
    })


def final_errors(exp, result):
    e = position_error(exp.robot, exp["goal.positions"], result.position[-1])
    return np.max(np.abs(e)), np.max(np.abs(result.velocity[-1]))


def laws_after(result, t):
    return [law for time, law, _ in result.phases if time >= t]


def test_pr_full_with_q2_at_half_gain_reaches_its_goal_under_computed_torque_derated():
    exp = experiment("pr_partial", "pr_full", PR_START, PR_GOAL, ("q2", "partial", 0.5), 60.0,
                     {"regulate_duration": 4.0})
    result = run_offline(exp)
    (fault,) = result.faults
    assert fault.joint_name == "q2" and fault.kind == "partial"
    assert fault.delivered_fraction == pytest.approx(0.5, abs=0.1)
    assert result.goal_success, result.goal_message
    assert set(laws_after(result, 0.0)) == {"computed_torque"}   # no switch of law
    e, v = final_errors(exp, result)
    assert e < 1e-3 and v < 1e-3
    # The plant's q2 effort stayed within the half it can still deliver.
    assert result.max_abs_effort[1] <= 0.5 * exp.robot.effort_limit[1] + 1e-9


def test_xyrr_full_losing_q3_reaches_its_goal_with_dfl_and_q4_idled():
    exp = experiment("xyrr_q3_lost", "xyrr_full", XYRR_START, XYRR_GOAL,
                     ("q3", "torque_loss", 0.0), 60.0,
                     {"regulate_duration": 3.0, "regulate_dfl_duration": 10.0})
    result = run_offline(exp)
    assert [(f.joint_name, f.kind) for f in result.faults] == [("q3", "torque_loss")]
    assert result.goal_success, result.goal_message
    assert laws_after(result, result.faults[0].isolation_time)[-1] == "dfl_tracking"
    e, v = final_errors(exp, result)
    assert e < 1e-3 and v < 1e-3
    # q4 idled: the plant applied no effort on it once DFL's first command arrived (the
    # effort recorded with a state is the one applied up to it).
    switched = next(t for t, law, _ in result.phases if law == "dfl_tracking")
    after = result.t > switched
    assert np.all(result.effort[after, 3] == 0.0) and np.all(result.effort[after, 2] == 0.0)


def test_pr_full_with_q2_stuck_gives_the_goal_up_naming_the_joint_and_its_effort():
    exp = experiment("pr_stuck", "pr_full", PR_START, PR_GOAL, ("q2", "stuck", 0.0), 10.0,
                     {"regulate_duration": 4.0})
    result = run_offline(exp)
    (fault,) = result.faults
    assert fault.joint_name == "q2" and fault.kind == "stuck"
    # The truth: the plant's q2 effort since the fault is the constant it stuck at.
    stuck = result.effort[result.t > 1.01, 1]
    assert np.ptp(stuck) == 0.0 and stuck[0] != 0.0
    assert fault.stuck_effort == pytest.approx(stuck[0], rel=0.1)
    assert not result.goal_success
    assert "q2 is stuck at" in result.goal_message and "no rest configuration" in \
        result.goal_message
    assert f"{fault.stuck_effort:+.3g} N m" in result.goal_message
    assert laws_after(result, fault.isolation_time)[-1] == "hold"


@pytest.mark.parametrize("cover,alarm", [(1, False), (0, True)])
def test_a_plant_that_applies_commands_one_period_late_is_not_taken_for_a_fault(cover, alarm):
    """A one-period transport delay in lockstep: the residual sees each command step one
    period late; ``fault_detection.lockstep_delay_cover`` (default 1) covers it."""
    with open("config/experiments/pr_setpoint.yaml", encoding="utf-8") as f:
        document = yaml.safe_load(f)
    document["experiment"]["duration"] = 3.0
    exp = experiment_from_document(document, path="pr_setpoint, 3 s")
    result = run_offline(exp, delay_steps=1, record_every=100, overrides={
        "supervisor_node": {"fault_detection.lockstep_delay_cover": cover}})
    assert bool(result.faults) == alarm, [(f.joint_name, f.detection_time)
                                          for f in result.faults]
