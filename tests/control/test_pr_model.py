"""The controller's closed-form P_a R_u model against independent truth.

Truth here: the kinetic energy of the two bodies written from the kinematics (prism at
(q1, 0), link centre of mass at (q1 + d2 cos q2, d2 sin q2)), differentiated numerically
(Lagrange's equations), conservation laws integrated by solve_ivp, and the paper's k2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_control.models.pr_model import PRModel
from uam_control.laws.pfl.pfl import RobotModel
from uam_common.robot_spec import load_robot

M1, M2, I2, D2 = 1.3, 0.8, 0.7, 0.45


def kinetic_energy(q, qd):
    """From the kinematics, not from M(q)."""
    q1, q2 = q
    v1, w = qd
    vx = v1 - D2 * math.sin(q2) * w
    vy = D2 * math.cos(q2) * w
    return 0.5 * M1 * v1 ** 2 + 0.5 * M2 * (vx ** 2 + vy ** 2) + 0.5 * I2 * w ** 2


def lagrange_terms(q, qd, eps=1e-5, ev=0.5):
    """``M`` (Hessian of T in qd) and ``h = Mdot qd - dT/dq`` by central differences
    (exact in qd, where T is quadratic, for any step ``ev``; step ``eps`` in q)."""
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    n = 2
    M = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            ei, ej = np.eye(n)[i] * ev, np.eye(n)[j] * ev
            M[i, j] = (kinetic_energy(q, qd + ei + ej) - kinetic_energy(q, qd + ei - ej)
                       - kinetic_energy(q, qd - ei + ej) + kinetic_energy(q, qd - ei - ej)) / (
                4 * ev * ev)

    def p(qq):   # generalized momenta dT/dqd at configuration qq
        return np.array([(kinetic_energy(qq, qd + np.eye(n)[i] * ev)
                          - kinetic_energy(qq, qd - np.eye(n)[i] * ev)) / (2 * ev)
                         for i in range(n)])

    # d/dt (dT/dqd) at qdd = 0 is (dp/dq) qd; then subtract dT/dq.
    dpdq = np.column_stack([(p(q + np.eye(n)[k] * eps) - p(q - np.eye(n)[k] * eps)) / (2 * eps)
                            for k in range(n)])
    dTdq = np.array([(kinetic_energy(q + np.eye(n)[k] * eps, qd)
                      - kinetic_energy(q - np.eye(n)[k] * eps, qd)) / (2 * eps)
                     for k in range(n)])
    return M, dpdq @ qd - dTdq


def test_inertia_and_bias_match_lagranges_equations_at_random_states():
    model = PRModel(M1, M2, I2, D2)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform([-2, -4], [2, 4])
        qd = rng.uniform(-2, 2, 2)
        M_true, h_true = lagrange_terms(q, qd)
        np.testing.assert_allclose(model.inertia(q), M_true, atol=1e-10)
        np.testing.assert_allclose(model.bias(q, qd), h_true, atol=1e-7)


def test_bias_includes_viscous_friction_of_both_joints():
    b = (0.3, 0.07)
    model = PRModel(M1, M2, I2, D2, friction=b)
    q, qd = np.array([0.2, 1.1]), np.array([0.5, -0.8])
    _, h0 = lagrange_terms(q, qd)
    np.testing.assert_allclose(model.bias(q, qd), h0 + np.array(b) * qd, atol=1e-7)


def test_forward_dynamics_conserves_energy_and_x_momentum_without_force_or_friction():
    model = PRModel(M1, M2, I2, D2)

    def f(t, x):
        return np.concatenate([x[2:], model.forward_dynamics(x[:2], x[2:], (0.0, 0.0))])

    x0 = np.array([0.0, 0.3, 0.4, 2.0])
    sol = solve_ivp(f, (0, 5), x0, rtol=1e-11, atol=1e-12)
    xs = sol.y.T
    energy = [kinetic_energy(x[:2], x[2:]) for x in xs]
    # x momentum of the whole robot: (m1 + m2) q1' - m2 d2 sin(q2) q2'
    px = [(M1 + M2) * x[2] - M2 * D2 * math.sin(x[1]) * x[3] for x in xs]
    assert max(energy) - min(energy) < 1e-8
    assert max(px) - min(px) < 1e-8
    assert abs(xs[-1, 1] - x0[1]) > 1.0   # the link really turned


def test_forward_dynamics_inverts_the_equations_of_motion():
    model = PRModel(M1, M2, I2, D2, friction=(0.1, 0.2))
    rng = np.random.default_rng(2)
    for _ in range(10):
        q, qd, tau = rng.normal(size=2), rng.normal(size=2), np.array([rng.normal() * 5, 0.0])
        qdd = model.forward_dynamics(q, qd, tau)
        np.testing.assert_allclose(model.inertia(q) @ qdd + model.bias(q, qd), tau, atol=1e-12)


def test_pr_config_gives_the_papers_centre_of_percussion_and_the_generic_protocol():
    spec = load_robot("pr")
    model = PRModel.from_spec(spec)
    assert model.k2 == pytest.approx(2.5)
    assert model.k2 == pytest.approx(spec.centre_of_percussion(1))
    assert (model.m1, model.m2, model.I2, model.d2) == (1.0, 1.0, 1.0, 0.5)
    assert model.friction == tuple(float(b) for b in spec.viscous_friction)
    assert PRModel.from_spec(spec, friction=(0.02, 0.02)).friction == (0.02, 0.02)
    assert isinstance(model, RobotModel) and model.n == 2
    assert model.actuated_idx == (0,) and model.passive_idx == (1,)


@pytest.mark.parametrize("kwargs, name", [
    (dict(m2=0.0), "m2"), (dict(d2=0.0), "d2"), (dict(I2=-1.0), "I2"),
    (dict(m1=float("nan")), "m1"), (dict(friction=(0.1,)), "friction"),
    (dict(friction=(-0.1, 0.0)), "friction")])
def test_invalid_parameters_are_rejected_naming_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        PRModel(**kwargs)


def test_from_spec_rejects_other_structures():
    with pytest.raises(ValueError, match="pr robot"):
        PRModel.from_spec(load_robot("xyrr"))
