"""Optimized swing-up of the Pendubot and the Acrobot, tracked by TVLQR, then balanced
(laws/gravity/swingup_trajectory.py with laws/gravity/tvlqr.py and lqr_balance.py).

Truth: the RealAI Gym leaderboard's task as uam_control.models.rr_rollout simulates it
(RK4, 2 ms, torque held and clipped to 6 N m on the motor, 10 s from hanging at rest)
and its criteria and scores as uam_experiments.leaderboard_score computes them (checked
against published scores in tests/experiments); the published best scores as constants;
central finite differences for the optimizer's gradients. The optimization runs once
per robot for the module (about 5 to 20 s each on this machine, depending on load).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.laws.gravity import swingup_trajectory as st
from uam_control.laws.gravity.swingup_plans import swingup_plan
from uam_control.laws.gravity.lqr_balance import UPRIGHT, LQRBalance
from uam_control.laws.gravity.tvlqr import TrajectoryTracking, upright_dare
from uam_control.models.closed_form import closed_form_model
from uam_control.models.rr_rollout import rk4_step, rollout
from uam_experiments import leaderboard_score as lb

ROBOTS = {"pendubot": 0, "acrobot": 1}
LIMIT = 6.0
#: Best published Real AI Scores of the simulation leaderboards (v2: current, v1: archived,
#: on other models).
PUBLISHED_V2 = {"pendubot": 0.682, "acrobot": 0.655}
PUBLISHED_V1 = {"pendubot": 0.891, "acrobot": 0.869}


@pytest.fixture(scope="module")
def plans():
    out = {}
    for name, a in ROBOTS.items():
        spec = load_robot(name)
        model = closed_form_model(spec)
        # (the session's plan cache: the optimizer's result, computed once for every test)
        out[name] = (spec, model, swingup_plan(model, a, LIMIT, float(spec.link_length[1])))
    return out


def run(model, traj, plant=None, x0=(0.0, 0.0, 0.0, 0.0)):
    a = traj.actuated
    law = TrajectoryTracking(model, traj, effort_limit=LIMIT,
                             balance=LQRBalance(model, a, effort_limit=LIMIT))
    limit = np.zeros(2)
    limit[a] = LIMIT
    r = rollout(model, law, np.asarray(x0, dtype=float), 10.0, st.DT, effort_limit=limit,
                plant=plant)
    return r, lb.criteria(r.T, r.X, r.U, 0.2, 0.3)


def upright_error(x):
    return np.abs(np.concatenate([(x[:2] - UPRIGHT[:2] + math.pi) % (2 * math.pi) - math.pi,
                                  x[2:]])).max()


@pytest.mark.parametrize("objective", ["v2", "v1"])
@pytest.mark.parametrize("name", ROBOTS)
def test_the_shooting_gradients_are_exact(name, objective):
    model = closed_form_model(load_robot(name))
    a = ROBOTS[name]
    rng = np.random.default_rng(3)
    for free, extra in ((True, [0.4]), (False, [])):
        kw = {"n_steps": 100} if free else {"step": 0.004, "duration": 0.4}
        prob = st._Shooting(model, a, np.zeros(4), UPRIGHT, 8, objective, 0.3, 2, **kw)
        # The last segment starts near the upright: the success height is crossed, so
        # the swing-up time's interpolation is differentiated too.
        p = np.concatenate([0.1 * rng.normal(size=6), [math.pi - 0.01, 0.01, 0.0, 0.0], extra])
        cost, grad, d, jac = prob.evaluate(p)[:4]
        assert prob.evaluate(p)[7]["swingup_time"] < 0.4 - 1e-3
        h = 1e-6
        for i in range(len(p)):
            e = np.zeros(len(p))
            e[i] = h
            hi, lo = prob.evaluate(p + e), prob.evaluate(p - e)
            assert grad[i] == pytest.approx((hi[0] - lo[0]) / (2 * h), abs=1e-8)
            np.testing.assert_allclose(jac[:, i], (hi[2] - lo[2]) / (2 * h), atol=1e-6)


def test_the_optimizer_uses_the_leaderboards_weights():
    assert st.V2_NORMALIZE == lb.V2_NORMALIZE
    assert st.V1_WEIGHTS == lb.V1_WEIGHTS and st.V1_NORMALIZE == lb.V1_NORMALIZE
    assert st.LEADERBOARD_STEPS * st.DT == pytest.approx(10.0)


@pytest.mark.parametrize("name", ROBOTS)
def test_the_plan_is_an_rk4_run_from_rest_that_ends_upright_within_the_bound(plans, name):
    spec, model, traj = plans[name]
    a = ROBOTS[name]
    assert traj.actuated == a and traj.objective == "v2"
    np.testing.assert_allclose(np.diff(traj.t), st.DT, atol=1e-12)
    assert traj.t[0] == 0.0 and traj.duration == pytest.approx(traj.t[-1])
    assert np.max(np.abs(traj.u)) <= LIMIT - 0.5 + 1e-12 and traj.u[-1] == 0.0
    x = np.zeros(4)
    for k, u in enumerate(traj.u[:-1]):                 # re-simulated independently
        tau = np.zeros(2)
        tau[a] = u
        x = rk4_step(model, x, tau, st.DT)
        if k % 50 == 0:
            assert np.abs(x - traj.x[k + 1]).max() < 1e-8
    assert upright_error(x) < 1e-6
    assert traj.terminal_error < 1e-6


@pytest.mark.parametrize("name", ROBOTS)
def test_the_surrogates_are_the_leaderboards_criteria_of_the_plan_held_upright(plans, name):
    _, _, traj = plans[name]
    a = ROBOTS[name]
    n = st.LEADERBOARD_STEPS + 1 - len(traj.t)           # pad to 10 s at rest upright
    X = np.vstack([traj.x, np.tile(traj.x[-1], (n, 1))])
    U = np.zeros((len(X), 2))
    U[: len(traj.u), a] = traj.u
    truth = lb.criteria(np.arange(len(X)) * st.DT, X, U, 0.2, 0.3)
    s = traj.criteria
    assert s["swingup_time"] == pytest.approx(truth["swingup_time"], abs=st.DT)
    for key in ("tau_cost", "velocity_cost", "tau_smoothness"):
        assert s[key] == pytest.approx(truth[key], rel=1e-6)
    for key in ("energy", "integ_tau"):                  # |.| smoothed by 1e-4 J per step
        assert s[key] == pytest.approx(truth[key], abs=1e-4 * len(traj.u))


@pytest.mark.parametrize("name", ROBOTS)
def test_the_tvlqr_gains_at_the_end_of_the_plan_are_the_upright_lqr_gains(plans, name):
    _, model, traj = plans[name]
    law = TrajectoryTracking(model, traj, effort_limit=LIMIT)
    K_dare, _ = upright_dare(model, ROBOTS[name], st.DT)
    np.testing.assert_allclose(law.K[-2], K_dare, rtol=1e-4)
    np.testing.assert_allclose(law.K[-1], K_dare, rtol=1e-12)
    # Along the swing the gains are not the upright's (the recursion did something).
    assert np.abs(law.K[0] - K_dare).max() > 0.1 * np.abs(K_dare).max()


@pytest.mark.parametrize("name", ROBOTS)
def test_the_tracked_swingup_beats_the_published_best_scores(plans, name):
    _, model, traj = plans[name]
    a = ROBOTS[name]
    r, c = run(model, traj)
    assert c["success"]
    assert lb.score(c, "v2") > PUBLISHED_V2[name]
    assert lb.score(c, "v1") > PUBLISHED_V1[name]
    assert np.all(r.U[:, 1 - a] == 0.0) and np.abs(r.U).max() <= LIMIT
    # On the nominal model the run is the plan (no feedback), then stays upright.
    N = len(traj.t)
    assert np.abs(r.X[:N] - traj.x).max() < 1e-8
    assert np.abs(r.U[:N, a] - traj.u).max() < 1e-6
    assert upright_error(r.X[-1]) < 1e-6
    assert r.phases[N - 2] == "swingup" and r.phases[N] == "balance"


@pytest.mark.parametrize("scale", [0.95, 1.05])
@pytest.mark.parametrize("name", ROBOTS)
def test_the_swingup_survives_link_masses_off_by_five_percent(plans, name, scale):
    _, model, traj = plans[name]
    a = ROBOTS[name]
    plant = dataclasses.replace(model, m1=model.m1 * scale, m2=model.m2 * scale)
    r, c = run(model, traj, plant=plant)
    assert c["success"] and c["swingup_time"] < traj.duration
    assert upright_error(r.X[-1]) < 1e-3
    assert np.all(r.U[:, 1 - a] == 0.0) and np.abs(r.U).max() <= LIMIT
    assert lb.score(c, "v2") > 0.6


@pytest.mark.parametrize("name", ROBOTS)
def test_the_feedback_corrects_a_start_off_the_plan(plans, name):
    _, model, traj = plans[name]
    r, c = run(model, traj, x0=(0.02, -0.02, 0.1, 0.0))
    assert c["success"]
    assert upright_error(r.X[-1]) < 1e-3
