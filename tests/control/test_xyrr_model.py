"""The controller's closed-form XYRR model against independent truths.

Truths used: a kinetic energy written from the body geometry (not from the model's
matrices), its numerical Lagrangian (finite differences), MuJoCo's own rigid-body
algorithms on an equivalent MJCF model, and eq. (11) typed from the paper.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_control.models.xyrr_model import XYRRModel, absolute_to_joint, joint_to_absolute
from uam_common.robot_spec import load_robot

RNG = np.random.default_rng(20020)
MODEL = XYRRModel.from_spec(load_robot("xyrr"))
# A less symmetric model too, so that coincidences of the nominal numbers cannot hide errors.
ODD = XYRRModel(m_x=1.3, m_y=0.7, m3=1.1, d3=0.45, I3=0.2, l3=0.9, m4=0.8, d4=0.35, I4=0.07,
                friction=(0.3, 0.2, 0.05, 0.04))


def kinetic_energy(p: XYRRModel, q, qd) -> float:
    """0.5 sum m |v_com|^2 + 0.5 I w^2 of the four bodies, from the geometry."""
    x, y, q3, q4 = q
    xd, yd, q3d, q4d = qd
    th4, w4 = q3 + q4, q3d + q4d
    # Link 3 centre of mass at (x, y) + d3 e3; link 4 at (x, y) + l3 e3 + d4 e4.
    v3 = np.array([xd - p.d3 * q3d * math.sin(q3), yd + p.d3 * q3d * math.cos(q3)])
    v4 = np.array([xd - p.l3 * q3d * math.sin(q3) - p.d4 * w4 * math.sin(th4),
                   yd + p.l3 * q3d * math.cos(q3) + p.d4 * w4 * math.cos(th4)])
    return 0.5 * (p.m_x * xd ** 2 + p.m_y * (xd ** 2 + yd ** 2) + p.m3 * v3 @ v3
                  + p.I3 * q3d ** 2 + p.m4 * v4 @ v4 + p.I4 * w4 ** 2)


def inertia_from_energy(p, q):
    """B_ij by polarization of the (quadratic) kinetic energy."""
    E = np.eye(4)
    B = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            B[i, j] = (kinetic_energy(p, q, E[i] + E[j]) - kinetic_energy(p, q, E[i])
                       - kinetic_energy(p, q, E[j]))
    for i in range(4):
        B[i, i] = 2.0 * kinetic_energy(p, q, E[i])
    return B


def bias_from_lagrangian(p, q, qd, eps=1e-6):
    """c = (dB/dt) qd - d/dq (0.5 qd^T B qd), derivatives by central differences."""
    q = np.asarray(q, dtype=float)
    dB = []
    for k in range(4):
        e = np.zeros(4)
        e[k] = eps
        dB.append((inertia_from_energy(p, q + e) - inertia_from_energy(p, q - e)) / (2 * eps))
    Bdot = sum(dB[k] * qd[k] for k in range(4))
    grad = np.array([0.5 * qd @ dB[k] @ qd for k in range(4)])
    return Bdot @ qd - grad + np.asarray(p.friction) * qd


def random_state():
    q = np.r_[RNG.uniform(-2, 2, 2), RNG.uniform(-math.pi, math.pi, 2)]
    qd = RNG.uniform(-2, 2, 4)
    return q, qd


def test_spec_constants_match_paper():
    assert MODEL.k3 == pytest.approx(1.0) and MODEL.l3 == 1.0
    assert MODEL.k4 == pytest.approx(2.0 / 3.0)
    assert MODEL.lambda34 == pytest.approx(1.0 / 3.0)
    assert MODEL.hinged_at_cp
    assert MODEL.M_x == 4.0 and MODEL.M_y == 3.0
    assert not ODD.hinged_at_cp


@pytest.mark.parametrize("model", [MODEL, ODD], ids=["xyrr", "odd"])
def test_inertia_equals_hessian_of_kinetic_energy(model):
    for _ in range(20):
        q, qd = random_state()
        B = model.inertia(q)
        np.testing.assert_allclose(B, inertia_from_energy(model, q), atol=1e-12)
        assert np.all(np.linalg.eigvalsh(B) > 0)
        assert model.kinetic_energy(q, qd) == pytest.approx(kinetic_energy(model, q, qd),
                                                            rel=1e-12)


@pytest.mark.parametrize("model", [MODEL, ODD], ids=["xyrr", "odd"])
def test_bias_equals_numerical_lagrangian(model):
    for _ in range(20):
        q, qd = random_state()
        np.testing.assert_allclose(model.bias(q, qd), bias_from_lagrangian(model, q, qd),
                                   atol=2e-8)


def _mujoco_model(p: XYRRModel):
    mujoco = pytest.importorskip("mujoco")
    small = 1e-6  # carriages need some inertia in MJCF; links are flat plates (Ixx+Iyy=Izz)
    xml = f"""
    <mujoco><option gravity="0 0 0" timestep="0.001"/>
      <worldbody>
        <body name="cx"><joint name="x" type="slide" axis="1 0 0" damping="{p.friction[0]}"/>
          <inertial pos="0 0 0" mass="{p.m_x}" diaginertia="{small} {small} {small}"/>
          <body name="cy"><joint name="y" type="slide" axis="0 1 0" damping="{p.friction[1]}"/>
            <inertial pos="0 0 0" mass="{p.m_y}" diaginertia="{small} {small} {small}"/>
            <body name="l3"><joint name="q3" type="hinge" axis="0 0 1" damping="{p.friction[2]}"/>
              <inertial pos="{p.d3} 0 0" mass="{p.m3}" diaginertia="{p.I3 / 2} {p.I3 / 2} {p.I3}"/>
              <body name="l4" pos="{p.l3} 0 0">
                <joint name="q4" type="hinge" axis="0 0 1" damping="{p.friction[3]}"/>
                <inertial pos="{p.d4} 0 0" mass="{p.m4}" diaginertia="{p.I4 / 2} {p.I4 / 2} {p.I4}"/>
              </body></body></body></body>
      </worldbody></mujoco>"""
    return mujoco, mujoco.MjModel.from_xml_string(xml)


@pytest.mark.parametrize("model", [MODEL, ODD], ids=["xyrr", "odd"])
def test_matches_mujoco_rigid_body_algorithms(model):
    """MuJoCo's hinge q4 is relative to link 3, like our joint coordinates."""
    mujoco, mj = _mujoco_model(model)
    data = mujoco.MjData(mj)
    for _ in range(10):
        q, qd = random_state()
        data.qpos[:] = q
        data.qvel[:] = qd
        data.qacc[:] = 0.0
        mujoco.mj_forward(mj, data)
        M = np.zeros((4, 4))
        try:
            mujoco.mj_fullM(mj, data, M)            # mujoco >= 3.3 signature
        except TypeError:
            mujoco.mj_fullM(mj, M, data.qM)         # older releases
        np.testing.assert_allclose(model.inertia(q), M, atol=1e-9)
        # MuJoCo puts damping in qfrc_passive (as -b qd) and Coriolis in qfrc_bias.
        np.testing.assert_allclose(model.bias(q, qd), data.qfrc_bias - data.qfrc_passive,
                                   atol=1e-9)


def test_fast_forward_dynamics_equals_linear_solve():
    for model in (MODEL, ODD):
        for _ in range(10):
            q, qd = random_state()
            tau = np.r_[RNG.uniform(-50, 50, 2), RNG.uniform(-5, 5, 2)]
            fast = model.acceleration_xyrr(q[2], q[3], qd[0], qd[1], qd[2], qd[3], tau[0],
                                           tau[1], tau[2], tau[3])
            np.testing.assert_allclose(fast, model.acceleration(q, qd, tau), rtol=1e-10,
                                       atol=1e-10)


def eq11_residual(theta, thetad, thetadd, a, l3=1.0, k4=2.0 / 3.0, lam=1.0 / 3.0):
    """Eq. (11) as printed (absolute angles): left minus right side of both passive rows."""
    _, _, q3, q4 = theta
    _, _, w3, w4 = thetad
    _, _, q3dd, q4dd = thetadd
    s3, c3, s4, c4 = math.sin(q3), math.cos(q3), math.sin(q4), math.cos(q4)
    s34, c34 = math.sin(q3 - q4), math.cos(q3 - q4)
    r1 = l3 * q3dd + lam * c34 * q4dd - (s3 * a[0] - c3 * a[1] - lam * s34 * w4 ** 2)
    r2 = l3 * c34 * q3dd + k4 * q4dd - (s4 * a[0] - c4 * a[1] + l3 * s34 * w3 ** 2)
    return np.array([r1, r2])


def test_pfl_gives_commanded_base_acceleration_and_eq11():
    for _ in range(30):
        q, qd = random_state()
        a = RNG.uniform(-20, 20, 2)
        tau = MODEL.pfl_effort(q, qd, a)
        assert tau[2] == 0.0 and tau[3] == 0.0
        qdd = MODEL.acceleration(q, qd, tau)
        np.testing.assert_allclose(qdd[:2], a, atol=1e-10)
        np.testing.assert_allclose(qdd[2:], MODEL.passive_acceleration(q, qd, a), atol=1e-10)
        th, thd, thdd = joint_to_absolute(q), joint_to_absolute(qd), joint_to_absolute(qdd)
        np.testing.assert_allclose(eq11_residual(th, thd, thdd, a), 0.0, atol=1e-10)
        np.testing.assert_allclose(MODEL.eq11_acceleration(th, thd, a), thdd[2:], atol=1e-10)


def test_pfl_effort_equals_eq4_schur_form():
    """tau_a = (B_aa - B_au B_uu^-1 B_ua) a + c_a - B_au B_uu^-1 c_u, formed with numpy."""
    for model in (MODEL, ODD):
        for _ in range(10):
            q, qd = random_state()
            a = RNG.uniform(-10, 10, 2)
            B, c = model.inertia(q), model.bias(q, qd)
            Baa, Bau, Bua, Buu = B[:2, :2], B[:2, 2:], B[2:, :2], B[2:, 2:]
            K = Bau @ np.linalg.inv(Buu)
            expected = (Baa - K @ Bua) @ a + c[:2] - K @ c[2:]
            np.testing.assert_allclose(model.pfl_effort(q, qd, a)[:2], expected, rtol=1e-10,
                                       atol=1e-10)


def test_cp4_acceleration_is_along_link4_for_any_input():
    """ERRATA 7: n4 . z'' = 0 whatever the base does (here: arbitrary efforts, no PFL)."""
    for _ in range(30):
        q, qd = random_state()
        tau = np.r_[RNG.uniform(-100, 100, 2), 0.0, 0.0]
        qdd = MODEL.acceleration(q, qd, tau)
        th, thd, thdd = joint_to_absolute(q), joint_to_absolute(qd), joint_to_absolute(qdd)
        e3, n3 = np.array([math.cos(th[2]), math.sin(th[2])]), np.array([-math.sin(th[2]),
                                                                         math.cos(th[2])])
        e4, n4 = np.array([math.cos(th[3]), math.sin(th[3])]), np.array([-math.sin(th[3]),
                                                                         math.cos(th[3])])
        zdd = (qdd[:2] + MODEL.l3 * (thdd[2] * n3 - thd[2] ** 2 * e3)
               + MODEL.k4 * (thdd[3] * n4 - thd[3] ** 2 * e4))
        assert abs(zdd @ n4) < 1e-10 * max(1.0, np.abs(zdd).max())


def test_joint_absolute_round_trip():
    q = RNG.uniform(-3, 3, (5, 4))
    th = joint_to_absolute(q)
    np.testing.assert_allclose(th[:, 3], q[:, 2] + q[:, 3])
    np.testing.assert_allclose(absolute_to_joint(th), q)


def test_from_spec_rejects_other_structures():
    with pytest.raises(ValueError, match="xyrr"):
        XYRRModel.from_spec(load_robot("pr"))
