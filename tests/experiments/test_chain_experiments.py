"""The CP-hinged chains' experiment files run offline to their goals (issue 15): the
supervisor's law choice, the goal's trial plan and the chain's DFL law, on MuJoCo."""

import math

import numpy as np
import pytest

from uam_experiments.experiment_config import load_experiment
from uam_experiments.offline_runner import run_offline

from conftest import CONFIG


@pytest.mark.timeout(600)
# (xyrrr_vertical_dfl runs through the nodes in test_experiments_end_to_end.py)
@pytest.mark.parametrize("name", ["xyr_dfl", "xyr_vertical_dfl", "xyrr_vertical_dfl"])
def test_a_chain_experiment_reaches_its_rest_goal_along_the_dfl_plan(name):
    experiment = load_experiment(CONFIG / "experiments" / f"{name}.yaml")
    result = run_offline(experiment)
    assert result.goal_success, result.goal_message
    laws = {law for _, law, _ in result.phases}
    assert laws == {"dfl_tracking"}
    goal = np.asarray(experiment["goal.positions"], dtype=float)
    error = result.position[-1] - goal
    error[2:] = [math.remainder(e, 2 * math.pi) for e in error[2:]]
    assert np.abs(error).max() < 1e-3
    assert np.abs(result.effort).max() <= 400.0


@pytest.mark.timeout(900)
def test_the_xyrrr_arm_losing_its_three_revolute_actuators_reaches_the_goal_by_the_chains_dfl():
    experiment = load_experiment(CONFIG / "experiments" / "xyrrr_fault.yaml")
    result = run_offline(experiment)
    assert result.goal_success, result.goal_message
    reports = {f.joint_name: f for f in result.faults}
    assert set(reports) == {"q3", "q4", "q5"}
    for report in reports.values():
        assert report.kind == "torque_loss"
        assert 0.0 <= report.detection_time - 1.0 <= 0.05
    assert [law for _, law, _ in result.phases][-2:] == ["dfl_tracking", "dfl_tracking"]
    goal = np.asarray(experiment["goal.positions"], dtype=float)
    error = result.position[-1] - goal
    error[2:] = [math.remainder(e, 2 * math.pi) for e in error[2:]]
    assert np.abs(error).max() < 1e-3
