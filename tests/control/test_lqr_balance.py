"""LQR balance of the Pendubot and the Acrobot upright (laws/gravity/lqr_balance.py).

Truth: the linearization against a finite-difference Jacobian of the closed-form forward
dynamics (itself tested against MuJoCo in test_rr_model.py), the Riccati solution's
closed loop (stable eigenvalues), and the full nonlinear arm integrated by solve_ivp under
the law held for 2 ms (the leaderboard's step).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_common.robot_spec import load_robot
from uam_control.laws.gravity.lqr_balance import (UPRIGHT, LQRBalance, lqr_gain,
                                                  upright_linearization)
from uam_control.models.closed_form import closed_form_model

ROBOTS = {"pendubot": 0, "acrobot": 1}


def f(model, x, tau):
    return np.concatenate([x[2:], model.forward_dynamics(x[:2], x[2:], tau)])


@pytest.mark.parametrize("name", ROBOTS)
def test_the_linearization_is_the_jacobian_of_the_dynamics_at_the_upright(name):
    model = closed_form_model(load_robot(name))
    A, B = upright_linearization(model, ROBOTS[name])
    h = 1e-6
    J = np.column_stack([(f(model, UPRIGHT + h * e, np.zeros(2))
                          - f(model, UPRIGHT - h * e, np.zeros(2))) / (2 * h)
                         for e in np.eye(4)])
    np.testing.assert_allclose(A, J, atol=1e-6)
    e = np.zeros(2)
    e[ROBOTS[name]] = 1.0
    np.testing.assert_allclose(B[:, 0], (f(model, UPRIGHT, h * e) - f(model, UPRIGHT, -h * e))
                               / (2 * h), atol=1e-6)
    assert np.max(np.linalg.eigvals(A).real) > 1.0          # upright is unstable alone


@pytest.mark.parametrize("name", ROBOTS)
def test_the_lqr_closed_loop_is_stable_and_catches_a_nearby_arm_within_the_torque_limit(name):
    spec = load_robot(name)
    model = closed_form_model(spec)
    A, B = upright_linearization(model, ROBOTS[name])
    K = lqr_gain(model, ROBOTS[name])
    assert np.max(np.linalg.eigvals(A - B @ K[None, :]).real) < 0.0
    law = LQRBalance(model, ROBOTS[name], effort_limit=6.0)
    x = UPRIGHT + np.array([0.05, -0.05, 0.0, 0.0])
    peak, h = 0.0, 0.002
    for k in range(int(5.0 / h)):
        tau = law.update(k * h, x[:2], x[2:]).effort
        assert tau[1 - ROBOTS[name]] == 0.0                 # the passive joint stays so
        peak = max(peak, abs(tau[ROBOTS[name]]))
        x = solve_ivp(lambda _, s: f(model, s, tau), (0.0, h), x, rtol=1e-10,
                      atol=1e-12).y[:, -1]
    assert np.abs(law.error(x[:2], x[2:])).max() < 1e-3
    assert peak <= 6.0


def test_angles_are_wrapped_to_the_nearest_upright():
    law = LQRBalance(closed_form_model(load_robot("pendubot")), 0, effort_limit=6.0)
    a = law.update(0.0, [math.pi + 0.01, 0.0], [0.0, 0.0]).effort
    b = law.update(0.0, [-math.pi + 0.01, 2 * math.pi], [0.0, 0.0]).effort
    np.testing.assert_allclose(a, b, atol=1e-12)
