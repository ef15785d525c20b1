"""Partial feedback linearization (eqs. 4-6) and computed torque against independent truth.

Truth: the P_a R_u full dynamics written from ERRATA.md in tests/pr_plant.py, the
paper's reduced model ``q1'' = a, q2'' = sin(q2) a / k2``, and ``M^{-1} (tau - h)`` for
random SPD matrices.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pr_plant
from testing import rk4_held
from uam_control.laws.computed_torque.computed_torque import ComputedTorque
from uam_control.models.pr_model import PRModel
from uam_control.laws.pfl.pfl import RobotModel, model_pfl, passive_acceleration, pfl, pfl_effort

K2 = 2.5  # (I2 + m2 d2^2)/(m2 d2) for the paper's robot


def errata_pr_M_h(q2, v1, w, b1=0.0, b2=0.0):
    """M and h of the ERRATA full dynamics (m1 = m2 = I2 = 1, d2 = 0.5)."""
    s, c = math.sin(q2), math.cos(q2)
    M = np.array([[2.0, -0.5 * s], [-0.5 * s, 1.25]])
    h = np.array([-0.5 * c * w * w + b1 * v1, b2 * w])
    return M, h


def test_pfl_on_the_pr_closed_form_gives_the_papers_reduced_model():
    rng = np.random.default_rng(3)
    for _ in range(50):
        q2, v1, w, a = rng.uniform(-6, 6), rng.normal(), rng.normal() * 2, rng.normal() * 10
        M, h = errata_pr_M_h(q2, v1, w)
        tau = pfl_effort(M, h, [0], [1], [a])
        assert tau[1] == 0.0
        qdd1, qdd2 = pr_plant.accelerations(q2, v1, w, tau[0])
        assert qdd1 == pytest.approx(a, abs=1e-12)
        assert qdd2 == pytest.approx(math.sin(q2) * a / K2, abs=1e-12)
        # ERRATA's nominal PFL, written out
        nominal = (2.0 - (0.5 * math.sin(q2)) ** 2 / 1.25) * a - 0.5 * math.cos(q2) * w * w
        assert tau[0] == pytest.approx(nominal, rel=1e-12, abs=1e-12)
        # and eq. (6) gives the induced passive acceleration
        assert passive_acceleration(M, h, [0], [1], [a])[0] == pytest.approx(qdd2, abs=1e-12)


def test_the_models_scalar_pfl_linearizes_the_plant_with_friction_it_knows():
    b = (0.02, 0.05)
    model = PRModel(friction=b)
    rng = np.random.default_rng(4)
    for _ in range(30):
        q2, v1, w, a = rng.uniform(-6, 6), rng.normal(), rng.normal() * 2, rng.normal() * 10
        tau = model.pfl_force(q2, v1, w, a)
        qdd1, qdd2 = pr_plant.accelerations(q2, v1, w, tau, *b)
        assert qdd1 == pytest.approx(a, abs=1e-12)
        assert qdd2 == pytest.approx((0.5 * math.sin(q2) * a - b[1] * w) / 1.25, abs=1e-12)
        assert model.passive_acceleration(q2, w, a) == pytest.approx(qdd2, abs=1e-12)
        tau_vec, qdd_u = model_pfl(model, (0.3, q2), (v1, w), [a], [0], [1])
        assert tau_vec[0] == pytest.approx(tau, abs=1e-12) and tau_vec[1] == 0.0
        assert qdd_u[0] == pytest.approx(qdd2, abs=1e-12)


def random_spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


@pytest.mark.parametrize("actuated, passive", [([0, 1], [2, 3]), ([3, 0], [2, 1]),
                                               ([1], [0, 2, 3]), ([0, 2, 3], [1])])
def test_generic_pfl_gives_the_commanded_actuated_accelerations_exactly(actuated, passive):
    rng = np.random.default_rng(5)
    for _ in range(20):
        M = random_spd(rng, 4)
        h = rng.normal(size=4) * 3
        a = rng.normal(size=len(actuated))
        tau, qdd_u = pfl(M, h, actuated, passive, a)
        assert np.all(tau[passive] == 0.0)
        qdd = np.linalg.solve(M, tau - h)          # the robot's response
        np.testing.assert_allclose(qdd[actuated], a, atol=1e-10)
        np.testing.assert_allclose(qdd[passive], qdd_u, atol=1e-10)


def test_with_no_passive_joint_pfl_is_computed_torque():
    rng = np.random.default_rng(6)
    M, h, a = random_spd(rng, 3), rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(pfl_effort(M, h, [0, 1, 2], [], a), M @ a + h, atol=1e-12)


@pytest.mark.parametrize("args, match", [
    ((np.eye(2), np.zeros(2), [0], [0], [1.0]), "partition"),
    ((np.eye(2), np.zeros(3), [0], [1], [1.0]), "h must"),
    ((np.ones((2, 3)), np.zeros(2), [0], [1], [1.0]), "square"),
    ((np.eye(2), np.zeros(2), [0], [1], [1.0, 2.0]), "a must")])
def test_bad_pfl_arguments_are_rejected_naming_them(args, match):
    with pytest.raises(ValueError, match=match):
        pfl_effort(*args)


class FullPR:
    """The fully actuated PR robot (pr_full): the ERRATA dynamics with tau on both joints."""

    n = 2

    def inertia(self, q):
        return errata_pr_M_h(q[1], 0.0, 0.0)[0]

    def bias(self, q, qdot):
        return errata_pr_M_h(q[1], qdot[0], qdot[1])[1]


def simulate_full(law, q0, duration):
    x = np.array([q0[0], q0[1], 0.0, 0.0])
    peak = np.zeros(2)
    out = None
    for i in range(int(duration * 1000)):
        out = law.update(i * 1e-3, x[:2].copy(), x[2:].copy())
        tau = out.effort
        peak = np.maximum(peak, np.abs(tau))
        def f(y, tau=tau):
            M, h = errata_pr_M_h(y[1], y[2], y[3])
            return np.concatenate([y[2:], np.linalg.solve(M, tau - h)])
        x = rk4_held(f, x, 1e-3, substeps=10)   # effort held over the 1 ms tick
    return x, peak, out


def test_computed_torque_regulates_the_fully_actuated_pr_robot_within_limits():
    assert isinstance(FullPR(), RobotModel)
    law = ComputedTorque(FullPR(), goal=(0.0, math.pi / 4), kp=25.0, kd=10.0,
                         effort_limit=(100.0, 50.0), angular=(False, True))
    x, peak, out = simulate_full(law, (1.0, -math.pi / 4), 4.0)
    assert abs(x[0]) < 1e-4 and abs(x[1] - math.pi / 4) < 1e-4
    assert np.all(np.abs(x[2:]) < 1e-3)
    assert np.all(peak <= np.array([100.0, 50.0]) + 1e-12)
    assert out.done and out.phase == "hold"


def test_computed_torque_wraps_angles_and_clips_efforts():
    # Goal 2 pi away on the hinge: with wrapping nothing moves.
    law = ComputedTorque(FullPR(), goal=(0.0, 2 * math.pi), kp=25.0, kd=10.0,
                         effort_limit=1.0, angular=(False, True))
    out = law.update(0.0, np.array([0.0, 0.0]), np.zeros(2))
    np.testing.assert_allclose(out.effort, 0.0, atol=1e-12)
    out = law.update(0.0, np.array([5.0, 0.0]), np.zeros(2))     # large error: clipped
    assert out.effort[0] == -1.0 and out.note == "effort saturated"
    out = law.update(0.0, np.array([np.nan, 0.0]), np.zeros(2))
    assert np.all(out.effort == 0.0) and "invalid" in out.note


def test_computed_torque_tracks_a_reference_trajectory():
    ref = lambda t: (np.array([0.2 * math.sin(t), 0.5 * t]), np.array([0.2 * math.cos(t), 0.5]),
                     np.array([-0.2 * math.sin(t), 0.0]))
    law = ComputedTorque(FullPR(), goal=(0.0, 0.0), kp=100.0, kd=20.0,
                         effort_limit=(100.0, 50.0), reference=ref)
    x, _, _ = simulate_full(law, (0.0, 0.0), 3.0)
    qr, vr, _ = ref(2.999)
    np.testing.assert_allclose(x[:2], qr, atol=1e-3)
    np.testing.assert_allclose(x[2:], vr, atol=1e-2)
