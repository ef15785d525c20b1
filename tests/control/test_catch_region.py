"""The LQR's catch region on the Pendubot and the Acrobot (laws/gravity/catch_region.py).

Truth: the vectorized Lyapunov rate against the closed-form model's own forward dynamics
one state at a time; the estimate against a second method, the nonlinear closed loop
(RK4 at the leaderboard's 2 ms, the torque clipped) from states on the region's boundary;
and the estimate's tightness (just outside it, V stops decreasing somewhere).
"""

from __future__ import annotations

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.laws.gravity.catch_region import (CatchRegion, estimate_catch_region,
                                                   lyapunov_rates)
from uam_control.laws.gravity.lqr_balance import UPRIGHT, LQRBalance
from uam_control.models.closed_form import closed_form_model
from uam_control.models.rr_rollout import rollout

ROBOTS = {"pendubot": 0, "acrobot": 1}
LIMIT = 6.0


@pytest.fixture(scope="module", params=list(ROBOTS))
def arm(request):
    name = request.param
    model = closed_form_model(load_robot(name))
    law = LQRBalance(model, ROBOTS[name], LIMIT)
    region = estimate_catch_region(model, ROBOTS[name], law.K, law.P, LIMIT)
    return name, model, law, region


def _on_level(P, level, count, seed):
    """``count`` errors with ``dx^T P dx = level``, directions uniform."""
    L = np.linalg.cholesky(P)
    d = np.random.default_rng(seed).standard_normal((count, 4))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.linalg.solve(L.T, d.T).T * np.sqrt(level)


def test_the_vectorized_lyapunov_rate_is_the_models_forward_dynamics(arm):
    name, model, law, _ = arm
    a = ROBOTS[name]
    dxs = np.random.default_rng(3).normal(0.0, 0.4, (20, 4))
    expected = []
    for dx in dxs:
        tau = np.zeros(2)
        tau[a] = np.clip(-law.K @ dx, -LIMIT, LIMIT)
        qdd = model.forward_dynamics([np.pi + dx[0], dx[1]], dx[2:], tau)
        expected.append(2.0 * dx @ law.P @ np.concatenate([dx[2:], qdd]))
    np.testing.assert_allclose(lyapunov_rates(model, a, law.K, law.P, LIMIT, dxs), expected,
                               rtol=1e-9, atol=1e-9)


def test_the_estimate_is_a_real_neighbourhood_that_does_not_depend_on_the_seed(arm):
    name, model, law, region = arm
    assert region.rho > 0.0
    # at least a few degrees of q1 alone: a catch region the swing-up can hit
    extent = np.sqrt(region.rho * np.linalg.inv(region.P)[0, 0])
    assert extent > 0.05
    other = estimate_catch_region(model, ROBOTS[name], law.K, law.P, LIMIT, seed=7)
    assert other.rho == pytest.approx(region.rho, rel=0.15)   # one level of the grid


def test_every_state_on_the_boundary_is_caught_by_the_nonlinear_closed_loop(arm):
    name, model, law, region = arm
    limit = [0.0, 0.0]
    limit[ROBOTS[name]] = LIMIT
    for dx in _on_level(region.P, region.rho, 12, seed=11):
        run = rollout(model, law, UPRIGHT + dx, t_final=3.0, effort_limit=limit)
        final = law.error(run.X[-1, :2], run.X[-1, 2:])
        assert np.max(np.abs(final)) < 1e-3, dx
        values = [region.value(law.error(x[:2], x[2:])) for x in run.X]
        # V decreases along the way (sampled every 2 ms; a hair of RK4 slack)
        assert max(values) <= region.rho * (1.0 + 1e-3)


def test_just_outside_the_estimate_the_lyapunov_function_stops_decreasing(arm):
    name, model, law, region = arm
    # the estimate is the least failing level on a 12 % grid: within two grid steps above
    # it some sampled state has dV/dt >= 0 (so the estimate is not needlessly small)
    dxs = np.concatenate([_on_level(region.P, region.rho * f, 40000, seed=5)
                          for f in (1.0, 1.12, 1.26)])
    rates = lyapunov_rates(model, ROBOTS[name], law.K, law.P, LIMIT, dxs)
    assert np.max(rates) >= 0.0


def test_membership_is_the_sublevel_set_and_a_non_finite_error_is_outside():
    region = CatchRegion(P=np.diag([1.0, 2.0, 3.0, 4.0]), rho=2.0)
    assert region.contains([1.0, 0.0, 0.0, 0.0])
    assert region.contains([0.0, 1.0, 0.0, 0.0])
    assert not region.contains([0.0, 1.0, 0.1, 0.0])
    assert not region.contains([0.0, 1.0, 0.0, 0.0], fraction=0.9)
    assert not region.contains([np.nan, 0.0, 0.0, 0.0])
