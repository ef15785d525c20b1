"""A user's workflow is a sequence of goals: a new goal while the robot moves replaces the
running one (the action's preemption) and is planned from the moving state, for both
robots; a refused one leaves the running goal alone; goals after goals (issue 14).

Offline (the plant the sim node steps, the supervisor's phase machine and checks, the
controller's core), ``run_offline(..., then=[(t, goal)])``."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from conftest import CONFIG
from uam_control.supervisor.phase_machine import position_error
from uam_experiments.experiment_config import experiment_from_document
from uam_experiments.offline_runner import run_offline

pytestmark = pytest.mark.timeout(600)


def experiment(name, duration=300.0):
    doc = yaml.safe_load((CONFIG / "experiments" / f"{name}.yaml").read_text())
    doc["experiment"]["duration"] = duration
    doc["experiment"].pop("criteria", None)
    return experiment_from_document(doc, path=name)


def state_at(result, t):
    i = int(np.searchsorted(result.t, t))
    return result.position[i], result.velocity[i]


def final_error(exp, result, goal):
    return float(np.max(np.abs(position_error(exp.robot, goal, result.position[-1]))))


def test_pr_a_new_goal_while_moving_preempts_and_is_reached_from_the_moving_state():
    exp = experiment("pr_setpoint")
    goal = [2.0, 2.0]
    result = run_offline(exp, record_every=10, stop_after_goal=0.0,
                         then=[(8.0, {"action": "regulate", "positions": goal})])
    (t1, ok1, why1), (t2, ok2, why2) = result.goal_ends
    assert (t1, ok1) == (8.0, False) and "preempted" in why1
    _, v = state_at(result, 8.0)
    assert np.max(np.abs(v)) > 0.05                 # it was moving when the goal came
    assert ok2 and result.goal_success, why2
    assert final_error(exp, result, goal) < 1e-3


def test_xyrr_a_track_goal_mid_motion_is_planned_from_the_moving_state_and_reached():
    exp = experiment("xyrr_dfl", duration=60.0)
    goal = [2.0, 1.0, 0.0, 0.3]
    result = run_offline(exp, record_every=10, stop_after_goal=0.0,
                         then=[(5.0, {"action": "track", "positions": goal,
                                      "duration": 10.0})])
    (t1, ok1, why1), (t2, ok2, why2) = result.goal_ends
    assert t1 == 5.0 and not ok1 and "preempted" in why1
    _, v = state_at(result, 5.0)
    assert np.max(np.abs(v[:2])) > 0.5              # the base was moving fast
    assert ok2, why2
    assert t2 >= 15.0 - 1e-6                        # a track goal keeps its time
    assert final_error(exp, result, goal) < 1e-3


def test_a_refused_goal_leaves_the_running_one_alone():
    exp = experiment("pr_setpoint")
    result = run_offline(exp, record_every=10, stop_after_goal=0.0,
                         then=[(5.0, {"action": "regulate", "positions": [50.0, 0.0]})])
    (t1, ok1, why1), (t2, ok2, why2) = result.goal_ends
    assert t1 == 5.0 and not ok1 and "refused" in why1 and "positions" in why1
    assert ok2 and result.goal_success, why2
    assert final_error(exp, result, exp["goal.positions"]) < 1e-3


def test_goals_after_goals_each_start_from_where_the_last_one_ended():
    exp = experiment("xyrr_dfl", duration=80.0)
    second = [1.0, 2.0, 0.0, 0.0]
    third = [0.0, 0.0, 0.0, 0.5]
    result = run_offline(exp, record_every=10, stop_after_goal=0.0,
                         then=[(20.0, {"action": "regulate", "positions": second}),
                               (45.0, {"action": "track", "positions": third,
                                       "duration": 0.0})])
    ends = result.goal_ends
    assert [ok for _, ok, _ in ends] == [True, True, True], ends
    assert ends[0][0] < 20.0 and 20.0 < ends[1][0] < 45.0
    assert final_error(exp, result, third) < 1e-3
