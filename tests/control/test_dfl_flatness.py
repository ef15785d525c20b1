"""Flatness maps and the linearizing compensator of the XYRR robot (Sect. VI-A, ERRATA 6-8).

The truth for "the closed loop is two chains of six integrators" is an integration of the
plant at tight tolerance: the plant is eq. (11) typed here from the paper (and, for the
law's compensator, the full model under PFL), compared with the chain prediction
z(t) = sum_j z^(j)(0) t^j / j! + int_0^t (t - s)^5/5! v(s) ds, computed by integrating a
separate 6-integrator chain in the same ODE.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_control.laws.dfl import (FlatnessError, JetCompensator, PaperCompensator, flat_outputs,
                             paper_xi, sixth_derivative_terms, state_from_flat_outputs,
                             xi_from_paper)
from uam_control.models.xyrr_model import XYRRModel
from uam_common.robot_spec import load_robot

from testing import cp4

MODEL = XYRRModel.from_spec(load_robot("xyrr"))
L3, K4, LAM = 1.0, 2.0 / 3.0, 1.0 / 3.0
RNG = np.random.default_rng(7)




def random_regular_state(c34_sign=1.0, xi1_sign=1.0):
    while True:
        q = np.r_[RNG.uniform(-2, 2, 2), RNG.uniform(-math.pi, math.pi), RNG.uniform(-1.3, 1.3)]
        if c34_sign < 0:
            q[3] += math.pi
        qd = RNG.uniform(-1.5, 1.5, 4)
        xi = np.r_[xi1_sign * RNG.uniform(0.2, 3.0), RNG.uniform(-1, 1, 3)]
        mu = xi[0] / (K4 - LAM) + (qd[2] + qd[3]) ** 2
        if abs(mu) > 0.2:
            return q, qd, xi


def true_zdd(q, qd, qdd):
    th3, th4 = q[2], q[2] + q[3]
    w3, w4 = qd[2], qd[2] + qd[3]
    a3, a4 = qdd[2], qdd[2] + qdd[3]
    e3, n3 = np.array([math.cos(th3), math.sin(th3)]), np.array([-math.sin(th3), math.cos(th3)])
    e4, n4 = np.array([math.cos(th4), math.sin(th4)]), np.array([-math.sin(th4), math.cos(th4)])
    return qdd[:2] + L3 * (a3 * n3 - w3 ** 2 * e3) + K4 * (a4 * n4 - w4 ** 2 * e4), e3, e4, n4


# ---------------------------------------------------------------------------- the maps
@pytest.mark.parametrize("c34_sign,xi1_sign", [(1, 1), (1, -1), (-1, 1)])
def test_maps_are_inverse_of_each_other_at_random_regular_states(c34_sign, xi1_sign):
    for _ in range(40):
        q, qd, xi = random_regular_state(c34_sign, xi1_sign)
        Z = flat_outputs(MODEL, q, qd, xi)
        assert Z.shape == (6, 2)
        q2, qd2, xi2 = state_from_flat_outputs(MODEL, Z, xi1_sign=xi1_sign, c34_sign=c34_sign,
                                               q_ref=q)
        np.testing.assert_allclose(q2, q, atol=1e-9)
        np.testing.assert_allclose(qd2, qd, atol=1e-8)
        np.testing.assert_allclose(xi2, xi, atol=1e-8)
        # ... and the other way round: the flat outputs of the recovered state.
        np.testing.assert_allclose(flat_outputs(MODEL, q2, qd2, xi2), Z, atol=1e-9)


def test_position_and_velocity_rows_are_cp4_and_its_rate():
    q, qd, xi = random_regular_state()
    Z = flat_outputs(MODEL, q, qd, xi)
    np.testing.assert_allclose(Z[0], cp4(q), atol=1e-14)
    h = 1e-6
    np.testing.assert_allclose(Z[1], (cp4(q + h * qd) - cp4(q - h * qd)) / (2 * h), atol=1e-8)


def test_zdd_equals_xi1_e4_under_the_compensator_on_the_full_model():
    """ERRATA 7 with eq. (14) corrected: the compensator's xi1 *is* the CP4 acceleration."""
    comp = JetCompensator(MODEL)
    for _ in range(20):
        q, qd, xi = random_regular_state()
        a, _ = comp.output(q, qd, xi, RNG.uniform(-1, 1, 2))
        qdd = MODEL.acceleration(q, qd, MODEL.pfl_effort(q, qd, a))
        zdd, e3, e4, n4 = true_zdd(q, qd, qdd)
        np.testing.assert_allclose(zdd, xi[0] * e4, atol=1e-10)
        np.testing.assert_allclose(flat_outputs(MODEL, q, qd, xi)[2], zdd, atol=1e-10)


def test_errata7_link3_is_parallel_to_w():
    """w = z'' - (k4 - lambda34)(q4'' n4 - q4'^2 e4) points along +e3 when xi1, c34 > 0."""
    for _ in range(20):
        q, qd = random_regular_state()[:2]
        a = RNG.uniform(-5, 5, 2)
        qdd = MODEL.acceleration(q, qd, MODEL.pfl_effort(q, qd, a))
        zdd, e3, e4, n4 = true_zdd(q, qd, qdd)
        w4, a4 = qd[2] + qd[3], qdd[2] + qdd[3]
        w = zdd - (K4 - LAM) * (a4 * n4 - w4 ** 2 * e4)
        assert abs(w[0] * e3[1] - w[1] * e3[0]) < 1e-9 * max(1.0, np.linalg.norm(w))
        xi1 = zdd @ e4
        if xi1 > 0 and math.cos(q[3]) > 0:
            assert w @ e3 > 0
        # and q4 = atan2(z'') mod pi
        th4 = q[2] + q[3]
        d = (math.atan2(zdd[1], zdd[0]) - th4) % math.pi
        assert min(d, math.pi - d) < 1e-8


def test_errata8_rest_boundary_conditions():
    kap = K4 - LAM
    for _ in range(10):
        q = np.r_[RNG.uniform(-2, 2, 2), RNG.uniform(-3, 3), RNG.uniform(-1.2, 1.2)]
        x0, x1, x2, x3 = RNG.uniform(0.1, 2), *RNG.uniform(-1, 1, 3)
        th3, th4 = q[2], q[2] + q[3]
        t34 = math.tan(th3 - th4)
        e4, n4 = np.array([math.cos(th4), math.sin(th4)]), np.array([-math.sin(th4),
                                                                     math.cos(th4)])
        expected = np.array([cp4(q), [0.0, 0.0], x0 * e4, x1 * e4,
                             x2 * e4 - (x0 ** 2 * t34 / kap) * n4,
                             x3 * e4 - (4 * x0 * x1 * t34 / kap) * n4])
        np.testing.assert_allclose(flat_outputs(MODEL, q, np.zeros(4), [x0, x1, x2, x3]),
                                   expected, atol=1e-12)


def test_singular_flat_data_raise():
    q, qd, xi = random_regular_state()
    Z = flat_outputs(MODEL, q, qd, xi)
    Z[2] = 0.0
    with pytest.raises(FlatnessError):
        state_from_flat_outputs(MODEL, Z)


def test_decoupling_matrix_is_singular_exactly_when_psi_vanishes():
    for _ in range(10):
        q, qd, xi = random_regular_state()
        _, G = sixth_derivative_terms(MODEL, q, qd, xi)
        w4 = qd[2] + qd[3]
        psi = (xi[0] / (K4 - LAM) + w4 ** 2) * xi[0] / math.cos(q[3]) ** 2
        assert np.linalg.det(G) == pytest.approx(psi / L3, rel=1e-10)


def test_paper_and_jet_coordinates_agree():
    """Same state, same v: the paper's (13)-(15) (corrected) and the jet compensator give the
    same a, and their state derivatives correspond."""
    jet, paper = JetCompensator(MODEL), PaperCompensator(MODEL, corrected=True)
    for _ in range(20):
        q, qd, xi = random_regular_state()
        v = RNG.uniform(-2, 2, 2)
        xp = paper_xi(MODEL, q, qd, xi)
        np.testing.assert_allclose(xi_from_paper(MODEL, q, qd, xp), xi, atol=1e-12)
        a1, _ = jet.output(q, qd, xi, v)
        a2, _ = paper.output(q, qd, xp, v)
        np.testing.assert_allclose(a1, a2, atol=1e-9)


# ---------------------------------------------------------------------------- ERRATA 6
def eq11_plant(theta, thetad, a):
    """Eq. (11) as printed, solved for the passive accelerations (absolute angles)."""
    q3, q4 = theta[2], theta[3]
    w3, w4 = thetad[2], thetad[3]
    s3, c3, s4, c4 = math.sin(q3), math.cos(q3), math.sin(q4), math.cos(q4)
    s34, c34 = math.sin(q3 - q4), math.cos(q3 - q4)
    M = np.array([[L3, LAM * c34], [L3 * c34, K4]])
    r = np.array([s3 * a[0] - c3 * a[1] - LAM * s34 * w4 ** 2,
                  s4 * a[0] - c4 * a[1] + L3 * s34 * w3 ** 2])
    return np.linalg.solve(M, r)


def v_of_t(t):
    return np.array([0.4 * math.sin(1.3 * t), -0.3 * math.cos(0.7 * t) + 0.1])


def chain_error(compensator, xi0_for_comp, q0, qd0, z0, plant, T=2.0):
    """Integrate plant + compensator + a reference 6-chain fed the same v; max |z - z_chain|."""
    def rhs(t, s):
        q, qd, xi = s[:4], s[4:8], s[8:12]
        v = v_of_t(t)
        a, xid = compensator.output(q, qd, xi, v)
        if plant == "eq11":
            th = np.r_[q[:2], q[2], q[2] + q[3]]
            thd = np.r_[qd[:2], qd[2], qd[2] + qd[3]]
            acc = eq11_plant(th, thd, a)
            qdd = np.r_[a, acc[0], acc[1] - acc[0]]
        else:
            qdd = MODEL.acceleration(q, qd, MODEL.pfl_effort(q, qd, a))
        chain = s[12:].reshape(6, 2)
        dchain = np.vstack([chain[1:], v])
        return np.concatenate([qd, qdd, xid, dchain.ravel()])

    s0 = np.concatenate([q0, qd0, xi0_for_comp, z0.ravel()])
    sol = solve_ivp(rhs, (0.0, T), s0, method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    assert sol.success
    return max(np.abs(cp4(sol.sol(t)[:4]) - sol.sol(t)[12:14]).max()
               for t in np.linspace(0, T, 41))


# A state well away from c34 = 1, where the printed and corrected (14) differ most.
Q0 = np.array([0.2, -0.1, 0.5, -0.7])
QD0 = np.array([0.1, -0.2, 0.4, 0.3])
XI0 = np.array([0.6, 0.1, -0.2, 0.3])


@pytest.mark.parametrize("plant", ["eq11", "full_model_pfl"])
def test_corrected_compensator_makes_z6_equal_v(plant):
    z0 = flat_outputs(MODEL, Q0, QD0, XI0)
    err_jet = chain_error(JetCompensator(MODEL), XI0, Q0, QD0, z0, plant)
    err_paper = chain_error(PaperCompensator(MODEL, corrected=True),
                            paper_xi(MODEL, Q0, QD0, XI0), Q0, QD0, z0, plant)
    print(f"{plant}: max |z - chain| jet {err_jet:.2e}, paper (13)-(15) corrected {err_paper:.2e}")
    assert err_jet < 1e-9
    assert err_paper < 1e-9


def test_printed_eq14_does_not_linearize():
    """ERRATA 6: with c34 (not c34^2) in (14) the CP4 acceleration is no longer xi1 e4."""
    z0 = flat_outputs(MODEL, Q0, QD0, XI0)
    printed = PaperCompensator(MODEL, corrected=False)
    xp = paper_xi(MODEL, Q0, QD0, XI0)
    err = chain_error(printed, xp, Q0, QD0, z0, "eq11")
    a, _ = printed.output(Q0, QD0, xp, v_of_t(0.0))
    qdd = MODEL.acceleration(Q0, QD0, MODEL.pfl_effort(Q0, QD0, a))
    zdd, _, e4, _ = true_zdd(Q0, QD0, qdd)
    print(f"printed (14): max |z - chain| {err:.3g} m over 2 s; |z''| = {zdd @ e4:.4f} "
          f"vs xi1 = {XI0[0]}")
    assert err > 1e-2
    assert abs(zdd @ e4 - XI0[0]) > 1e-2
