"""TVLQR along a swing-up of the Pendubot and the Acrobot (laws/gravity/tvlqr.py).

Truth: central finite differences of the leaderboard's RK4 step
(uam_control.models.rr_rollout.rk4_step, written separately on RRModel.forward_dynamics)
for the discrete Jacobians and the fast simulator; RRModel.forward_dynamics for the
continuous ones; scipy's DARE solver for the infinite-horizon limit of the Riccati
recursion and the continuous LQR gain (lqr_balance, scipy's CARE) for its dt -> 0 limit;
the law's contract (passive joint 0, limit, non-finite state, end of the plan, start time)
on a short hand-made reference. The optimized swing-ups are tracked in
test_swingup_trajectory.py.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.laws.gravity.lqr_balance import UPRIGHT, LQRBalance, lqr_gain
from uam_control.laws.gravity.tvlqr import (TrajectoryTracking, dynamics, dynamics_jacobians,
                                            rk4_jacobians, simulate, tvlqr_gains, upright_dare)
from uam_control.models.closed_form import closed_form_model
from uam_control.models.rr_rollout import rk4_step

ROBOTS = {"pendubot": 0, "acrobot": 1}
DT = 0.002


def model_with_every_term():
    """The arm with friction and a gravity off the x axis, so no term of the Jacobian is 0."""
    model = closed_form_model(load_robot("pendubot"))
    return dataclasses.replace(model, friction=(0.02, 0.01), gravity=(9.81, 1.3))


def torque(actuated, u):
    tau = np.zeros(2)
    tau[actuated] = u
    return tau


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(16)
    return np.column_stack([rng.uniform(-math.pi, math.pi, (8, 2)),
                            rng.uniform(-12.0, 12.0, (8, 2))]), rng.uniform(-6.0, 6.0, 8)


def test_the_continuous_jacobians_are_those_of_the_forward_dynamics(states):
    model = model_with_every_term()
    X, U = states
    U2 = np.column_stack([U, -0.5 * U])
    F = dynamics(model, X, U2)
    Fx, Fu = dynamics_jacobians(model, X, U2)
    def ref(z, v):
        return np.concatenate([z[2:], model.forward_dynamics(z[:2], z[2:], v)])

    h = 1e-6
    for x, u, f, fx, fu in zip(X, U2, F, Fx, Fu):
        np.testing.assert_allclose(f[2:], model.forward_dynamics(x[:2], x[2:], u), atol=1e-10)
        J = np.column_stack([(ref(x + h * e, u) - ref(x - h * e, u)) / (2 * h)
                             for e in np.eye(4)])
        Ju = np.column_stack([(ref(x, u + h * e) - ref(x, u - h * e)) / (2 * h)
                              for e in np.eye(2)])
        np.testing.assert_allclose(fx, J, atol=1e-6)
        np.testing.assert_allclose(fu, Ju, atol=1e-6)


@pytest.mark.parametrize("actuated", [0, 1])
def test_the_discrete_jacobians_are_those_of_the_rk4_step(states, actuated):
    model = model_with_every_term()
    X, U = states
    A, B, C = rk4_jacobians(model, X, U, DT, actuated, with_dt=True)
    step = lambda x, u, dt=DT: rk4_step(model, x, torque(actuated, u), dt)  # noqa: E731
    h = 1e-6
    for x, u, a, b, c in zip(X, U, A, B, C):
        J = np.column_stack([(step(x + h * e, u) - step(x - h * e, u)) / (2 * h)
                             for e in np.eye(4)])
        np.testing.assert_allclose(a, J, atol=1e-8)
        np.testing.assert_allclose(b, (step(x, u + h) - step(x, u - h)) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(c, (step(x, u, DT + h) - step(x, u, DT - h)) / (2 * h),
                                   atol=1e-7)


@pytest.mark.parametrize("actuated", [0, 1])
def test_the_fast_simulation_is_the_rk4_step_repeated(actuated):
    model = model_with_every_term()
    U = 3.0 * np.sin(np.arange(1500) * 0.01)
    X = simulate(model, [0.1, -0.2, 0.0, 0.5], U, DT, actuated)
    x = np.array([0.1, -0.2, 0.0, 0.5])
    for k, u in enumerate(U):
        x = rk4_step(model, x, torque(actuated, u), DT)
        if k % 100 == 0:
            np.testing.assert_allclose(X[k + 1], x, atol=1e-12)
    np.testing.assert_allclose(X[-1], x, atol=1e-11)


@pytest.mark.parametrize("name", ROBOTS)
def test_the_riccati_recursion_at_the_upright_converges_to_the_dare_gain(name):
    model = closed_form_model(load_robot(name))
    a = ROBOTS[name]
    K_dare, P_dare = upright_dare(model, a, DT)
    n = 3000                                            # 6 s at the upright
    A, B = rk4_jacobians(model, np.tile(UPRIGHT, (n, 1)), np.zeros(n), DT, a)
    Qd, Rd = np.diag([10.0, 10.0, 1.0, 1.0]) * DT, DT
    K, _ = tvlqr_gains(A, B, Qd, Rd, np.zeros((4, 4)))  # from no final cost at all
    np.testing.assert_allclose(K[0], K_dare, rtol=1e-6)
    assert not np.allclose(K[-1], K_dare, rtol=1e-2)     # it did have to converge
    K, P = tvlqr_gains(A, B, Qd, Rd, P_dare)             # from the DARE: its fixed point
    np.testing.assert_allclose(K, np.tile(K_dare, (n, 1)), rtol=1e-8)
    np.testing.assert_allclose(P[0], P_dare, rtol=1e-8)


@pytest.mark.parametrize("name", ROBOTS)
def test_the_discrete_upright_gain_tends_to_the_continuous_lqr_gain(name):
    model = closed_form_model(load_robot(name))
    a = ROBOTS[name]
    Kc = lqr_gain(model, a)
    errors = [np.abs(upright_dare(model, a, dt)[0] / Kc - 1.0).max() for dt in (1e-4, 1e-5)]
    assert errors[1] < 1e-3
    assert 5.0 < errors[0] / errors[1] < 20.0            # first order in dt


def reference(actuated, n=100):
    """A short open-loop run from hanging: 0.2 s under a smooth torque."""
    model = closed_form_model(load_robot("pendubot"))
    u = np.concatenate([2.0 * np.sin(np.arange(n) * 0.05), [0.0]])
    x = simulate(model, np.zeros(4), u[:-1], DT, actuated)
    return model, SimpleNamespace(t=np.arange(n + 1) * DT, x=x, u=u, actuated=actuated)


@pytest.mark.parametrize("actuated", [0, 1])
def test_on_the_reference_the_law_is_the_feedforward_with_the_passive_joint_at_zero(actuated):
    model, traj = reference(actuated)
    law = TrajectoryTracking(model, traj, effort_limit=6.0, start_time=3.0)
    for k in (0, 1, 37, 99):
        out = law.update(3.0 + k * DT, traj.x[k, :2], traj.x[k, 2:])
        assert out.effort[actuated] == pytest.approx(traj.u[k], abs=1e-12)
        assert out.effort[1 - actuated] == 0.0
        assert out.phase == "swingup" and not out.done and out.note == ""
        np.testing.assert_array_equal(out.reference_position, traj.x[k, :2])
    # Before the start it holds the first sample.
    assert law.update(0.0, traj.x[0, :2], traj.x[0, 2:]).effort[actuated] == traj.u[0]


@pytest.mark.parametrize("actuated", [0, 1])
def test_the_law_clips_wraps_and_refuses_a_non_finite_state(actuated):
    model, traj = reference(actuated)
    law = TrajectoryTracking(model, traj, effort_limit=6.0)
    k = 50
    q, v = traj.x[k, :2], traj.x[k, 2:]
    dx = np.array([0.01, -0.02, 0.1, 0.05])
    u = law.update(k * DT, q + dx[:2], v + dx[2:]).effort[actuated]
    assert u == pytest.approx(traj.u[k] - law.K[k] @ dx, abs=1e-9)
    turned = law.update(k * DT, q + dx[:2] + [2 * math.pi, -2 * math.pi], v + dx[2:])
    assert turned.effort[actuated] == pytest.approx(u, abs=1e-9)
    far = law.update(k * DT, q + 1.0, v + 5.0)
    assert abs(far.effort[actuated]) == 6.0 and far.effort[1 - actuated] == 0.0
    for bad in (law.update(k * DT, [math.nan, 0.0], v), law.update(k * DT, q, [0.0, math.inf]),
                law.update(math.nan, q, v)):
        np.testing.assert_array_equal(bad.effort, np.zeros(2))
        assert "non-finite" in bad.note


@pytest.mark.parametrize("actuated", [0, 1])
def test_after_the_plan_the_law_is_done_and_holds_or_hands_over(actuated):
    model, traj = reference(actuated)
    end = traj.t[-1]
    held = TrajectoryTracking(model, traj, effort_limit=6.0, start_time=1.0)
    dx = np.array([0.01, 0.0, 0.0, -0.02])
    x = traj.x[-1] + dx
    for t in (1.0 + end, 1.0 + end + 5.0):
        out = held.update(t, x[:2], x[2:])
        assert out.done
        K_final, _ = upright_dare(model, actuated, DT)
        assert out.effort[actuated] == pytest.approx(-K_final @ dx, abs=1e-9)
    balance = LQRBalance(model, actuated, effort_limit=6.0)
    handed = TrajectoryTracking(model, traj, effort_limit=6.0, start_time=1.0, balance=balance)
    out = handed.update(1.0 + end + 0.5, x[:2], x[2:])
    assert out.done and out.phase == "balance"
    np.testing.assert_array_equal(out.effort, balance.update(0.0, x[:2], x[2:]).effort)
    # One step before the end it is still tracking.
    assert not handed.update(1.0 + end - DT, x[:2], x[2:]).done
