"""The RealAI Gym leaderboard's criteria and score (uam_experiments/leaderboard_score.py).

Truth: a four-sample trajectory whose every criterion is worked out by hand here, and the
scores the leaderboard publishes for its own entries' criteria (v2 tables: acrobot TVLQR
0.5042327646623914 and History SAC 0.6552699844147534, pendubot History SAC
0.6823779743749803).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_experiments.leaderboard_score import criteria, score, swingup_time

L1, L2 = 0.2, 0.3


def test_every_criterion_of_a_short_trajectory_is_the_hand_computed_one():
    T = [0.0, 0.5, 1.0, 2.0]
    X = [[0.0, 0.0, 1.0, 0.0],          # hanging: y = -0.5
         [math.pi, 0.0, 2.0, -1.0],     # upright: y = 0.5 > 0.45
         [math.pi, 0.0, 0.0, 3.0],      # upright
         [0.0, 0.0, 0.0, 0.0]]          # hanging again, but the last sample is not looked at
    U = [[1.0, 0.0], [-2.0, 0.0], [4.0, 0.0], [5.0, 0.0]]
    c = criteria(T, X, U, L1, L2)
    assert c["success"] and c["swingup_time"] == 0.5
    assert c["max_tau"] == 5.0
    # |dq1 tau1| per step: |pi * 1| + |0 * -2| + |-pi * 4|; q2 does not move
    assert c["energy"] == pytest.approx(5.0 * math.pi)
    assert c["integ_tau"] == pytest.approx(1 * 0.5 + 2 * 0.5 + 4 * 1.0)
    assert c["tau_cost"] == pytest.approx(1 * 0.5 + 4 * 0.5 + 16 * 1.0)
    assert c["tau_smoothness"] == pytest.approx(np.std([-3.0, 6.0, 1.0]))
    assert c["velocity_cost"] == pytest.approx(1 * 0.5 + 5 * 0.5 + 9 * 1.0)


def test_an_arm_that_falls_back_before_the_end_or_never_rises_fails_and_scores_0():
    T = [0.0, 1.0, 2.0, 3.0]
    up, down = [math.pi, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]
    assert swingup_time(T, [down, up, down, up], L1, L2) == (3.0, False)
    assert swingup_time(T, [down, down, down, down], L1, L2) == (3.0, False)
    c = criteria(T, [down, up, down, up], [[0, 0]] * 4, L1, L2)
    assert score(c, "v1") == 0.0 and score(c, "v2") == 0.0
    # 0.449 m is not above 0.45 m (0.9 of the reach), 0.451 m is
    for height, ok in ((0.449, False), (0.451, True)):
        at = [math.acos(-height / 0.5), 0.0, 0.0, 0.0]
        assert swingup_time(T, [down, at, at, up], L1, L2) == (1.0 if ok else 3.0, ok)


@pytest.mark.parametrize("row,published", [
    ((4.045999999999776, 10.433058105019839, 1.8688740810272428, 0.015537700445571286,
      105.83028573430587), 0.5042327646623914),
    ((1.0000000000000007, 8.077749161960673, 1.8037118196867141, 0.009546752841345449,
      88.4965605525382), 0.6552699844147534),
    ((1.152, 7.673973574502183, 2.359531440786147, 0.007146586919567306,
      62.072620040729596), 0.6823779743749803),
], ids=["acrobot TVLQR", "acrobot History SAC", "pendubot History SAC"])
def test_the_v2_score_is_the_published_one_for_the_published_criteria(row, published):
    keys = ("swingup_time", "energy", "tau_cost", "tau_smoothness", "velocity_cost")
    values = dict(zip(keys, row), success=True)
    assert score(values, "v2") == pytest.approx(published, abs=1e-12)


def test_the_v1_score_weighs_the_seven_criteria_linearly():
    values = {"success": True, "swingup_time": 1.0, "max_tau": 6.0, "energy": 10.0,
              "integ_tau": 6.0, "tau_cost": 36.0, "tau_smoothness": 1.2,
              "velocity_cost": 100.0}
    # 0.2 * 0.1 + 0.1 * 1 + 0.1 * 0.1 + 0.1 * 0.1 + 0.1 * 0.1 + 0.2 * 0.1 + 0.2 * 0.1
    assert score(values, "v1") == pytest.approx(1.0 - 0.19)
    with pytest.raises(ValueError, match="version"):
        score(values, "v9")


def test_a_recorded_run_is_cut_to_the_scored_window_with_each_torque_on_its_step():
    from uam_experiments.leaderboard_score import run_samples
    t = np.arange(0, 13) * 0.5 + 1.0          # states at 1.0, 1.5, ... 7.0 s
    position = np.column_stack([t, -t])
    velocity = np.column_stack([2 * t, -2 * t])
    held = np.column_stack([10 * t, 0 * t])   # the torque held from each state on
    applied = np.vstack([[np.nan, np.nan], held[:-1]])   # a state reports the step before
    T, X, U = run_samples(t, position, velocity, applied, start=2.0, horizon=3.0)
    np.testing.assert_allclose(T, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0])
    np.testing.assert_allclose(X[:, 0], t[2:9])
    np.testing.assert_allclose(X[:, 3], -2 * t[2:9])
    np.testing.assert_allclose(U[:, 0], 10 * t[2:9])       # U[k] is held over [T[k], T[k+1]]
    with pytest.raises(ValueError, match="t:"):
        run_samples(t, position, velocity, applied, start=100.0)
