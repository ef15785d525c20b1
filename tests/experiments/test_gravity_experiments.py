"""The gravity arms' experiments offline: the MuJoCo plant, the controller's core and the
supervisor's phase machine and fault detection, as the nodes run them (issue 16).

Truth: the leaderboard's criteria and scores (uam_experiments.leaderboard_score, checked
against published scores) against the best published scores; the leaderboard's own
simulation (RK4 at 2 ms on the closed-form model, uam_control.models.rr_rollout) as a
second integrator of the same closed loop; the injected fault's onset.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from conftest import CONFIG
from uam_control.laws.gravity.settings import SwingUpSettings
from uam_control.laws.gravity.swingup_law import build_swingup
from uam_control.models.closed_form import closed_form_model
from uam_control.models.rr_rollout import rollout
from uam_experiments.experiment_config import experiment_from_document, load_experiment
from uam_experiments.leaderboard_score import (PUBLISHED_BEST, criteria, run_samples,
                                               score)
from uam_experiments.offline_runner import run_offline

pytestmark = pytest.mark.timeout(900)


def scored(exp, result):
    T, X, U = run_samples(result.t, result.position, result.velocity, result.effort)
    l1, l2 = (float(v) for v in exp.robot.link_length[:2])
    return criteria(T, X, U, l1, l2), (T, X, U)


@pytest.mark.parametrize("name", ["pendubot", "acrobot"])
def test_the_swing_up_on_the_mujoco_plant_beats_the_best_published_score(name):
    exp = load_experiment(str(CONFIG / "experiments" / f"{name}_swingup.yaml"))
    # (the laws see the measured positions themselves: the encoder filter, a choice of
    # the controller, would be a difference of the two runs that is not the plant's)
    result = run_offline(exp, overrides={"controller_node": {"position_filter_bandwidth": 0.0}})
    assert result.goal_success, result.goal_message
    values, (T, X, U) = scored(exp, result)
    assert len(T) == 5001 and T[-1] == pytest.approx(10.0)
    assert values["success"] and values["max_tau"] <= 6.0
    assert score(values, "v2") > PUBLISHED_BEST[name]["v2"][0]
    assert np.all(U[:, 1 - int(np.flatnonzero(exp.robot.actuated)[0])] == 0.0)
    # The same closed loop on the leaderboard's simulator (RK4, closed form): MuJoCo's RK4
    # at 2 ms is the same integrator, and the feedback keeps round-off from growing.
    model = closed_form_model(exp.robot)
    law = build_swingup(model, exp.robot, (math.pi, 0.0), 0.0, np.zeros(2), np.zeros(2),
                        SwingUpSettings())
    board = rollout(model, law, np.zeros(4), 10.0, effort_limit=exp.robot.effort_limit)
    np.testing.assert_allclose(X, board.X, atol=1e-6)
    np.testing.assert_allclose(U, board.U, atol=1e-5)


def test_rr_full_losing_its_elbow_far_from_the_upright_swings_up_again_and_is_caught():
    doc = yaml.safe_load((CONFIG / "experiments" / "rr_fault_balance.yaml").read_text())
    doc["experiment"]["faults"]["at_times"] = [1.0]     # mid-motion: outside the region
    doc["experiment"]["duration"] = 30.0
    exp = experiment_from_document(doc, path="rr_fault_early")
    result = run_offline(exp)
    assert result.goal_success, result.goal_message
    (fault,) = {f.joint_name: f for f in result.faults}.values()
    assert fault.joint_name == "q2" and 0.0 <= fault.detection_time - 1.0 <= 0.05
    phases = [(law, phase) for _, law, phase in result.phases]
    assert phases.index(("swingup", "swingup")) < phases.index(("swingup", "catch")) \
        < phases.index(("swingup", "balance"))
    assert np.max(np.abs(result.effort[:, 1][result.t > fault.isolation_time + 0.01])) == 0.0
