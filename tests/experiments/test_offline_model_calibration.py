"""After a fault, DFL with a model 10 % off, and a DFL motion that ends off its goal, end to
end offline (MuJoCo plant, the stack's cores).

* The controller identifies its masses and inertias from the generalized momentum
  (``calibration.*``) and re-plans the DFL motion with them: xyrr_full losing q3 and q4,
  with every mass and inertia of the controller's and the observer's model 10 % low,
  reaches its goal; with the calibration off the same run loses its plan.
* A DFL motion that leaves the passive links drifting is followed by a correction motion
  from where the robot is (``regulate_dfl_corrections``).
"""

import numpy as np
import pytest
import yaml

from uam_control.supervisor.phase_machine import position_error
from uam_experiments.experiment_config import experiment_from_document, load_experiment
from uam_experiments.offline_runner import run_offline

pytestmark = pytest.mark.timeout(300)

LOW = {"model.mass_scale": 0.9, "model.inertia_scale": 0.9}


def xyrr_fault(calibrate=True, corrections=3):
    exp = load_experiment("config/experiments/xyrr_fault.yaml")
    overrides = {"controller_node": {**LOW, "calibration.enabled": calibrate},
                 "supervisor_node": {**LOW, "regulate_dfl_corrections": corrections}}
    return exp, overrides


def dfl_starts(result):
    return [t for t, law, phase in result.phases if law == "dfl_tracking" and phase == "tracking"]


def test_xyrr_full_losing_its_links_with_a_model_10_percent_low_reaches_the_goal():
    exp, overrides = xyrr_fault()
    result = run_offline(exp, overrides=overrides, record_every=50, stop_after_goal=0.5)
    assert result.goal_success, result.goal_message
    assert sorted({f.joint_name for f in result.faults}) == ["q3", "q4"]
    e = position_error(exp.robot, exp["goal.positions"], result.position[-1])
    assert np.max(np.abs(e)) < 1e-3


def test_without_the_calibration_the_same_run_loses_its_plan():
    exp, overrides = xyrr_fault(calibrate=False)
    result = run_offline(exp, overrides=overrides, record_every=50, stop_after_goal=0.5)
    assert not result.goal_success
    assert "tracking_lost" in result.goal_message


def test_a_dfl_motion_that_ends_off_the_goal_is_followed_by_a_correction():
    """q4 lost at 2.7 s, when the computed-torque motion is nearly done: the DFL motion
    from there ends with the links 1e-3 off and drifting 5e-4 rad/s (true model)."""
    with open("config/experiments/xyrr_fault.yaml", encoding="utf-8") as f:
        document = yaml.safe_load(f)
    document["experiment"]["faults"] = {"joints": ["q4"], "kinds": ["torque_loss"],
                                        "at_times": [2.7], "fractions": [0.0]}
    document["experiment"]["duration"] = 40.0
    exp = experiment_from_document(document, path="xyrr_fault q4 at 2.7 s")
    with_corrections = run_offline(exp, record_every=50, stop_after_goal=0.5)
    assert with_corrections.goal_success, with_corrections.goal_message
    assert len(dfl_starts(with_corrections)) >= 2
    without = run_offline(exp, overrides={"supervisor_node": {"regulate_dfl_corrections": 0}},
                          record_every=50, stop_after_goal=0.5)
    assert not without.goal_success
    assert len(dfl_starts(without)) == 1


def test_steering_after_a_fault_runs_with_its_efforts_scaled_by_the_calibrated_factor():
    """pr_full loses q2 at 0.4 s with the model 10 % heavy and 1e-4 of sensor noise: too
    early for an estimate when steering is built, so the steering law runs with the
    model as believed and the controller scales its efforts once the calibration has one
    (without it this run was still re-aligning q1 after 120 s: fault sweep, 2026-12-23)."""
    with open("config/experiments/pr_fault.yaml", encoding="utf-8") as f:
        document = yaml.safe_load(f)
    document["experiment"]["duration"] = 60.0
    document["experiment"]["faults"] = {"joints": ["q2"], "kinds": ["torque_loss"],
                                        "at_times": [0.4], "fractions": [0.0]}
    document["supervisor_node"]["ros__parameters"] = {"regulate_duration": 4.0}
    heavy = {"model.mass_scale": 1.1, "model.inertia_scale": 1.1}
    result = run_offline(experiment_from_document(document, path="pr_fault, q2 at 0.4 s"),
                         overrides={"controller_node": heavy, "supervisor_node": heavy,
                                    "sim_node": {"position_noise": 1e-4, "velocity_noise": 1e-4,
                                                 "noise_seed": 5880883}},
                         record_every=100, stop_after_goal=0.5)
    assert result.goal_success, result.goal_message
    assert [f.joint_name for f in result.faults][:1] == ["q2"]
