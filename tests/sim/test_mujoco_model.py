"""The generic MuJoCo model agrees with the closed-form dynamics.

Independent truths: the P_a R_u model of paper/ERRATA.md written out here by
hand, including C^T qdot derived by hand; the closed-form PRModel / XYRRModel
of the control package when present; the skew-symmetry of Mdot - 2C; and
C^T qdot = dT/dq (a finite-difference gradient of the closed-form kinetic
energy).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_sim.mujoco_model import MuJoCoModel
from uam_common.robot_spec import load_robot

pytestmark = pytest.mark.timeout(60)

try:
    from uam_control.models.pr_model import PRModel
except ImportError:  # written by another engineer; optional here
    PRModel = None
try:
    from uam_control.models.xyrr_model import XYRRModel
except ImportError:
    XYRRModel = None

RNG = np.random.default_rng(20020101)


def random_states(n, count=25, qmax=3.0, vmax=3.0):
    for _ in range(count):
        yield RNG.uniform(-qmax, qmax, n), RNG.uniform(-vmax, vmax, n)


def errata_pr(spec):
    """ERRATA: B = [[m1+m2, -m2 d2 s2], [-m2 d2 s2, J2]], c = [-m2 d2 c2 q2'^2, 0]."""
    m1, m2 = spec.link_mass
    d2, i2 = spec.link_com[1], spec.link_inertia[1]
    j2 = i2 + m2 * d2 * d2

    def inertia(q):
        s2 = math.sin(q[1])
        return np.array([[m1 + m2, -m2 * d2 * s2], [-m2 * d2 * s2, j2]])

    def bias(q, v):
        return np.array([-m2 * d2 * math.cos(q[1]) * v[1] ** 2, 0.0])

    def ct_qdot(q, v):
        # T = 1/2 [(m1+m2) v1^2 - 2 m2 d2 s2 v1 v2 + J2 v2^2]; C^T qdot = dT/dq
        #   = (0, -m2 d2 c2 v1 v2); equivalently Mdot qdot - C qdot with
        #   Mdot = -m2 d2 c2 v2 [[0, 1], [1, 0]].
        return np.array([0.0, -m2 * d2 * math.cos(q[1]) * v[0] * v[1]])

    return inertia, bias, ct_qdot


@pytest.mark.parametrize("name", ["pr", "pr_full"])
def test_pr_inertia_bias_and_ct_qdot_match_the_errata_closed_form(name):
    spec = load_robot(name)
    model = MuJoCoModel(spec)
    inertia, bias, ct_qdot = errata_pr(spec)
    assert model.n == 2
    for q, v in random_states(2):
        np.testing.assert_allclose(model.inertia(q), inertia(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(model.bias(q, v), bias(q, v), rtol=0, atol=1e-9)
        np.testing.assert_allclose(model.coriolis_transpose_times_qdot(q, v), ct_qdot(q, v),
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(model.gravity(q), 0.0, atol=1e-12)


@pytest.mark.skipif(PRModel is None, reason="models/pr_model.py not present")
def test_pr_agrees_with_the_closed_form_pr_model():
    spec = load_robot("pr_full")
    model, closed = MuJoCoModel(spec), PRModel.from_spec(spec, friction=(0.0, 0.0))
    for q, v in random_states(2):
        np.testing.assert_allclose(model.inertia(q), closed.inertia(q), atol=1e-9)
        np.testing.assert_allclose(model.bias(q, v), closed.bias(q, v), atol=1e-9)


@pytest.mark.skipif(XYRRModel is None, reason="models/xyrr_model.py not present")
@pytest.mark.parametrize("name", ["xyrr", "xyrr_full"])
def test_xyrr_agrees_with_the_closed_form_xyrr_model(name):
    spec = load_robot(name)
    model, closed = MuJoCoModel(spec), XYRRModel.from_spec(spec)
    for q, v in random_states(4):
        np.testing.assert_allclose(model.inertia(q), closed.inertia(q), atol=1e-9)
        np.testing.assert_allclose(model.bias(q, v), closed.bias(q, v), atol=1e-9)


@pytest.mark.skipif(XYRRModel is None, reason="models/xyrr_model.py not present")
def test_xyrr_ct_qdot_is_the_gradient_of_the_closed_form_kinetic_energy():
    spec = load_robot("xyrr_full")
    model, closed = MuJoCoModel(spec), XYRRModel.from_spec(spec)
    h = 1e-4
    for q, v in random_states(4, count=10):
        grad = np.zeros(4)
        for k in range(4):
            e = np.zeros(4)
            e[k] = h
            # 4th-order central difference of T(q) at fixed qdot
            grad[k] = (-closed.kinetic_energy(q + 2 * e, v) + 8 * closed.kinetic_energy(q + e, v)
                       - 8 * closed.kinetic_energy(q - e, v)
                       + closed.kinetic_energy(q - 2 * e, v)) / (12 * h)
        np.testing.assert_allclose(model.coriolis_transpose_times_qdot(q, v), grad, atol=1e-8)


@pytest.mark.parametrize("name", ["xyrr_full", "pr_full"])
def test_skew_symmetry_qdot_T_mdot_minus_2c_qdot_is_zero(name):
    spec = load_robot(name)
    model = MuJoCoModel(spec)
    n = spec.n
    for q, v in random_states(n):
        mdot_v = model.mdot_times_qdot(q, v)
        c_v = model.coriolis_times_qdot(q, v)
        scale = float(v @ v) * np.abs(model.inertia(q)).max()
        assert abs(v @ mdot_v - 2.0 * v @ c_v) <= 1e-10 * scale
        # and Mdot = C + C^T applied to qdot: Mdot qdot = C qdot + C^T qdot
        np.testing.assert_allclose(mdot_v, c_v + model.coriolis_transpose_times_qdot(q, v),
                                   atol=1e-12 * scale)


def test_mdot_qdot_finite_difference_error_is_checked_against_an_exact_derivative():
    # PR: Mdot qdot = -m2 d2 c2 q2' (q2', q1') exactly; check the FD at large speeds too.
    spec = load_robot("pr_full")
    model = MuJoCoModel(spec)
    m2, d2 = spec.link_mass[1], spec.link_com[1]
    worst = 0.0
    for q, v in random_states(2, count=50, vmax=20.0):
        exact = -m2 * d2 * math.cos(q[1]) * v[1] * np.array([v[1], v[0]])
        err = np.abs(model.mdot_times_qdot(q, v) - exact).max() / max(1.0, float(v @ v))
        worst = max(worst, err)
    print(f"\nMdot qdot 4th-order FD: max error / max(1, |qdot|^2) = {worst:.2e}")
    assert worst < 1e-10
    assert np.all(model.mdot_times_qdot(np.zeros(2), np.zeros(2)) == 0.0)


def test_momentum_terms_match_the_single_calls_and_state_is_not_shared():
    spec = load_robot("xyrr_full")
    model = MuJoCoModel(spec)
    q, v = np.array([0.3, -0.2, 0.7, -1.1]), np.array([0.5, -0.4, 1.2, 2.0])
    M, c, g, ct = model.momentum_terms(q, v)
    np.testing.assert_allclose(M, model.inertia(q), atol=1e-14)
    np.testing.assert_allclose(c + g, model.bias(q, v), atol=1e-14)
    np.testing.assert_allclose(ct, model.coriolis_transpose_times_qdot(q, v), atol=1e-14)
    np.testing.assert_allclose(model.inertia_times(q, v), M @ v, atol=1e-14)
    np.testing.assert_allclose(model.acceleration(q, v, M @ np.ones(4) + c), np.ones(4),
                               atol=1e-12)
    assert model.kinetic_energy(q, v) == pytest.approx(0.5 * v @ M @ v, abs=1e-14)
    # A second model of the same spec is independent (its own MjData).
    other = MuJoCoModel(spec)
    other.inertia(np.zeros(4))
    np.testing.assert_allclose(model.bias(q, v), c + g, atol=1e-14)


def test_friction_is_optional_and_bad_input_names_the_field():
    spec = load_robot("pr_full")
    q, v = np.array([0.1, 0.4]), np.array([0.7, -0.3])
    bare, with_b = MuJoCoModel(spec), MuJoCoModel(spec, friction=[0.5, 0.2])
    np.testing.assert_allclose(with_b.bias(q, v) - bare.bias(q, v), [0.35, -0.06], atol=1e-14)
    with pytest.raises(ValueError, match="^friction"):
        MuJoCoModel(spec, friction=[1.0])
    with pytest.raises(ValueError, match="^q:"):
        bare.inertia([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="^qdot:"):
        bare.bias(q, [1.0])
