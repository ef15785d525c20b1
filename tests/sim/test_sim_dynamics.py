"""The generated MuJoCo models have the paper's dynamics (Sects. VI-A, VII-A, ERRATA).

Checked against closed forms written here, independently of the engine:

* P_a R_u: B(q) = [[m1+m2, -m2 d2 s2], [-m2 d2 s2, J2]], c = [-m2 d2 c2 q2'^2, 0].
* (XY)_a(RR)_u in the simulator's joint coordinates (x, y, q3, q4) with q4
  *relative* to link 3: with the absolute angles p = (x, y, th3, th4) = T q,
  th4 = q3 + q4, the model is M(q) = T^T B_abs(p) T and c(q, q') = T^T c_abs.
* Partial feedback linearization (eq. 4), computed from MuJoCo's own M and
  bias, gives q_a'' = a and passive rows equal to eq. (11) in absolute angles;
  the centre of percussion CP4 then accelerates along link 4.
* Viscous friction enters as -b q' (MuJoCo joint damping).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from uam_sim import mjcf
from uam_sim.engine import SimEngine
from uam_common.robot_spec import load_robot

pytestmark = pytest.mark.timeout(60)

N_STATES = 200
TOL = 1e-8


def mj_dynamics(engine: SimEngine, q, qd):
    """MuJoCo's (M, bias, qacc) at a state with the engine's current command."""
    engine.reset(q, qd)
    m, d = engine.model, engine.data
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M, d.qfrc_bias.copy(), d.qacc.copy()


# ------------------------------------------------------------------ P_a R_u
def pr_closed_form(spec, q, qd):
    m1, m2 = spec.link_mass
    d2, i2 = spec.link_com[1], spec.link_inertia[1]
    j2 = i2 + m2 * d2 * d2
    s2, c2 = math.sin(q[1]), math.cos(q[1])
    B = np.array([[m1 + m2, -m2 * d2 * s2], [-m2 * d2 * s2, j2]])
    c = np.array([-m2 * d2 * c2 * qd[1] ** 2, 0.0])
    return B, c


def random_pr_state(rng):
    return (np.array([rng.uniform(-5, 5), rng.uniform(-3 * math.pi, 3 * math.pi)]),
            rng.uniform(-4, 4, size=2))


@pytest.mark.parametrize("name", ["pr", "pr_full"])
def test_pr_inertia_matrix_and_bias_equal_the_closed_form_at_random_states(name):
    spec = load_robot(name)
    engine = SimEngine(spec)
    rng = np.random.default_rng(1)
    worst_m = worst_c = 0.0
    for _ in range(N_STATES):
        q, qd = random_pr_state(rng)
        M, bias, _ = mj_dynamics(engine, q, qd)
        B, c = pr_closed_form(spec, q, qd)
        worst_m = max(worst_m, np.abs(M - B).max())
        worst_c = max(worst_c, np.abs(bias - c).max())
    print(f"{name}: max |M - B| = {worst_m:.1e}, max |bias - c| = {worst_c:.1e}")
    assert worst_m < TOL, worst_m
    assert worst_c < TOL, worst_c


def test_pr_centre_of_percussion_is_2_5_m():
    spec = load_robot("pr")
    assert spec.centre_of_percussion(1) == pytest.approx(2.5, abs=1e-15)


def test_pr_nominal_pfl_gives_q1dd_equal_a_and_q2dd_equal_sin_q2_a_over_k2():
    spec = load_robot("pr")
    engine = SimEngine(spec)
    m1, m2 = spec.link_mass
    d2, j2 = spec.link_com[1], spec.link_inertia[1] + m2 * spec.link_com[1] ** 2
    k2 = spec.centre_of_percussion(1)
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(N_STATES):
        q, qd = random_pr_state(rng)
        a = rng.uniform(-5, 5)
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        tau = (m1 + m2 - (m2 * d2 * s2) ** 2 / j2) * a - m2 * d2 * c2 * qd[1] ** 2
        engine.reset(q, qd)
        engine.set_command([tau, 0.0])
        _, _, qdd = mj_dynamics_keep_command(engine, q, qd)
        worst = max(worst, abs(qdd[0] - a), abs(qdd[1] - s2 * a / k2))
    print(f"pr PFL: max acceleration error = {worst:.1e}")
    assert worst < TOL, worst


def mj_dynamics_keep_command(engine, q, qd):
    """Like mj_dynamics but without resetting (reset clears the command)."""
    m, d = engine.model, engine.data
    assert np.allclose(engine.q, q) and np.allclose(engine.qdot, qd)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M, d.qfrc_bias.copy(), d.qacc.copy()


# ------------------------------------------------------------ (XY)_a(RR)_u
T_REL_TO_ABS = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]], float)


def xyrr_closed_form(spec, q, qd):
    """(M, c) in joint coordinates (x, y, q3, q4 relative)."""
    mx, my, m3, m4 = spec.link_mass
    d3, d4 = spec.link_com[2], spec.link_com[3]
    i3, i4 = spec.link_inertia[2], spec.link_inertia[3]
    l3 = spec.link_length[2]
    th3, th4 = q[2], q[2] + q[3]
    w3, w4 = qd[2], qd[2] + qd[3]
    s3, c3, s4, c4 = math.sin(th3), math.cos(th3), math.sin(th4), math.cos(th4)
    s34, c34 = math.sin(th3 - th4), math.cos(th3 - th4)
    a3 = m3 * d3 + m4 * l3
    a4 = m4 * d4
    B = np.array([
        [mx + my + m3 + m4, 0.0, -a3 * s3, -a4 * s4],
        [0.0, my + m3 + m4, a3 * c3, a4 * c4],
        [-a3 * s3, a3 * c3, i3 + m3 * d3 ** 2 + m4 * l3 ** 2, m4 * l3 * d4 * c34],
        [-a4 * s4, a4 * c4, m4 * l3 * d4 * c34, i4 + m4 * d4 ** 2]])
    c = np.array([-a3 * c3 * w3 ** 2 - a4 * c4 * w4 ** 2,
                  -a3 * s3 * w3 ** 2 - a4 * s4 * w4 ** 2,
                  m4 * l3 * d4 * s34 * w4 ** 2,
                  -m4 * l3 * d4 * s34 * w3 ** 2])
    T = T_REL_TO_ABS
    return T.T @ B @ T, T.T @ c


def random_xyrr_state(rng):
    q = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5),
                  rng.uniform(-2 * math.pi, 2 * math.pi), rng.uniform(-2 * math.pi, 2 * math.pi)])
    return q, rng.uniform(-3, 3, size=4)


@pytest.mark.parametrize("name", ["xyrr", "xyrr_full"])
def test_xyrr_inertia_matrix_and_bias_equal_the_closed_form_in_relative_joint_angles(name):
    spec = load_robot(name)
    engine = SimEngine(spec)
    rng = np.random.default_rng(3)
    worst_m = worst_c = 0.0
    for _ in range(N_STATES):
        q, qd = random_xyrr_state(rng)
        M, bias, _ = mj_dynamics(engine, q, qd)
        B, c = xyrr_closed_form(spec, q, qd)
        worst_m = max(worst_m, np.abs(M - B).max())
        worst_c = max(worst_c, np.abs(bias - c).max())
    print(f"{name}: max |M - B| = {worst_m:.1e}, max |bias - c| = {worst_c:.1e}")
    assert worst_m < TOL, worst_m
    assert worst_c < TOL, worst_c


def test_xyrr_config_meets_the_hinging_condition_k3_l3_1_k4_2_3_lambda34_1_3():
    spec = load_robot("xyrr")
    m3, m4 = spec.link_mass[2], spec.link_mass[3]
    d3, d4, l3 = spec.link_com[2], spec.link_com[3], spec.link_length[2]
    assert spec.centre_of_percussion(2) == pytest.approx(1.0, abs=1e-15)
    assert l3 == 1.0
    assert spec.link_length[3] == 1.0
    assert spec.centre_of_percussion(3) == pytest.approx(2.0 / 3.0, abs=1e-15)
    assert m4 * l3 * d4 / (m3 * d3 + m4 * l3) == pytest.approx(1.0 / 3.0, abs=1e-15)


def pfl_effort(M, bias, a, act, pas):
    """Eq. (4) with e = 0, from a given inertia matrix and bias vector."""
    Maa, Mau = M[np.ix_(act, act)], M[np.ix_(act, pas)]
    Mua, Muu = M[np.ix_(pas, act)], M[np.ix_(pas, pas)]
    K = Mau @ np.linalg.inv(Muu)
    return (Maa - K @ Mua) @ a + bias[act] - K @ bias[pas]


def test_xyrr_pfl_from_mujocos_model_gives_qa_dd_equal_a_and_the_passive_rows_of_eq_11():
    spec = load_robot("xyrr")
    engine = SimEngine(spec)
    act, pas = spec.actuated_indices, spec.passive_indices
    m3, m4 = spec.link_mass[2], spec.link_mass[3]
    d3, d4, l3 = spec.link_com[2], spec.link_com[3], spec.link_length[2]
    lam = m4 * l3 * d4 / (m3 * d3 + m4 * l3)
    k4 = spec.centre_of_percussion(3)
    rng = np.random.default_rng(4)
    worst_a = worst_11 = worst_cp = 0.0
    for _ in range(N_STATES):
        q, qd = random_xyrr_state(rng)
        a = rng.uniform(-5, 5, size=2)
        M, bias, _ = mj_dynamics(engine, q, qd)
        tau = np.zeros(4)
        tau[act] = pfl_effort(M, bias, a, act, pas)
        assert np.all(np.abs(tau[act]) < spec.effort_limit[act])  # not saturated
        engine.set_command(tau)
        _, _, qdd = mj_dynamics_keep_command(engine, q, qd)
        worst_a = max(worst_a, np.abs(qdd[act] - a).max())
        # Absolute angles and their derivatives.
        th3, th4 = q[2], q[2] + q[3]
        w3, w4 = qd[2], qd[2] + qd[3]
        al3, al4 = qdd[2], qdd[2] + qdd[3]
        ax, ay = qdd[0], qdd[1]
        s3, c3, s4, c4 = math.sin(th3), math.cos(th3), math.sin(th4), math.cos(th4)
        s34, c34 = math.sin(th3 - th4), math.cos(th3 - th4)
        row3 = l3 * al3 + lam * c34 * al4 - (s3 * a[0] - c3 * a[1] - lam * s34 * w4 ** 2)
        row4 = l3 * c34 * al3 + k4 * al4 - (s4 * a[0] - c4 * a[1] + l3 * s34 * w3 ** 2)
        worst_11 = max(worst_11, abs(row3), abs(row4))
        # CP4 acceleration z'' = (x'', y'') + l3 (al3 n3 - w3^2 e3) + k4 (al4 n4 - w4^2 e4).
        e3, n3 = np.array([c3, s3]), np.array([-s3, c3])
        e4, n4 = np.array([c4, s4]), np.array([-s4, c4])
        terms = [np.array([ax, ay]), l3 * al3 * n3, -l3 * w3 ** 2 * e3, k4 * al4 * n4,
                 -k4 * w4 ** 2 * e4]
        zdd = sum(terms)
        scale = sum(np.linalg.norm(t) for t in terms)
        worst_cp = max(worst_cp, abs(zdd[0] * e4[1] - zdd[1] * e4[0]) / scale)
    print(f"xyrr PFL: max |qa'' - a| = {worst_a:.1e}, eq. (11) residual = {worst_11:.1e}, "
          f"|z'' x e4| / scale = {worst_cp:.1e}")
    assert worst_a < TOL, worst_a
    assert worst_11 < TOL, worst_11
    assert worst_cp < TOL, worst_cp


# ------------------------------------------------------------------ friction
@pytest.mark.parametrize("name, closed_form", [("pr", pr_closed_form),
                                               ("xyrr", xyrr_closed_form)])
def test_viscous_friction_adds_b_qdot_to_the_equations_of_motion(name, closed_form):
    spec = load_robot(name)
    b = np.linspace(0.1, 0.4, spec.n)
    engine = SimEngine(spec, friction=b)
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(50):
        q = rng.uniform(-3, 3, size=spec.n)
        qd = rng.uniform(-3, 3, size=spec.n)
        engine.reset(q, qd)
        tau = np.where(spec.actuated, rng.uniform(-5, 5, size=spec.n), 0.0)
        engine.set_command(tau)
        _, _, qdd = mj_dynamics_keep_command(engine, q, qd)
        B, c = closed_form(spec, q, qd)
        expected = np.linalg.solve(B, tau - c - b * qd)
        worst = max(worst, np.abs(qdd - expected).max())
        assert np.allclose(engine.data.qfrc_passive, -b * qd, rtol=0, atol=1e-12)
    print(f"{name} with friction: max qacc error = {worst:.1e}")
    assert worst < TOL, worst


# ------------------------------------------------------- model construction
@pytest.mark.parametrize("name", ["pr", "pr_full", "xyrr", "xyrr_full"])
def test_actuators_exist_exactly_on_actuated_joints_as_gear_1_limited_motors(name):
    spec = load_robot(name)
    m = SimEngine(spec).model
    joints = [int(m.actuator_trnid[k, 0]) for k in range(m.nu)]
    assert joints == list(spec.actuated_indices)
    for k, j in enumerate(joints):
        assert m.actuator_gear[k, 0] == 1.0
        assert m.actuator_ctrllimited[k]
        assert list(m.actuator_ctrlrange[k]) == [-spec.effort_limit[j], spec.effort_limit[j]]
        assert m.actuator_trntype[k] == mujoco.mjtTrn.mjTRN_JOINT
    if name.endswith("_full"):
        assert m.nu == spec.n
    else:
        assert m.nu == len(spec.actuated_indices) < spec.n


@pytest.mark.parametrize("name", ["pr", "xyrr"])
def test_model_options_masses_and_joints_follow_the_parameters(name):
    spec = load_robot(name)
    b = np.linspace(0.01, 0.04, spec.n)
    m = SimEngine(spec, physics_dt=2e-3, friction=b).model
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.timestep == 2e-3
    assert list(m.opt.gravity) == [0.0, 0.0, 0.0]
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    np.testing.assert_array_equal(m.body_mass[1:], spec.link_mass)  # geoms add nothing
    np.testing.assert_array_equal(m.dof_damping, b)
    np.testing.assert_array_equal(m.dof_armature, 0.0)
    np.testing.assert_array_equal(m.dof_frictionloss, 0.0)
    for i, kind in enumerate(spec.joint_types):
        if kind == "hinge":
            assert m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE and not m.jnt_limited[i]
        else:
            assert m.jnt_type[i] == mujoco.mjtJoint.mjJNT_SLIDE and m.jnt_limited[i]
            assert list(m.jnt_range[i]) == [spec.position_min[i], spec.position_max[i]]


def test_inertia_components_other_than_izz_of_rotating_bodies_do_not_change_the_dynamics(
        monkeypatch):
    spec = load_robot("xyrr")
    rng = np.random.default_rng(6)
    states = [random_xyrr_state(rng) for _ in range(20)]

    def responses():
        engine = SimEngine(spec)
        out = []
        for q, qd in states:
            engine.reset(q, qd)
            engine.set_command([3.0, -2.0, 0.0, 0.0])
            out.append(mj_dynamics_keep_command(engine, q, qd))
        return out

    reference = responses()
    # A larger value changes the translating carriages' inertia and the ixx,
    # iyy of both links (they are max(izz, this)).
    monkeypatch.setattr(mjcf, "TRANSLATING_BODY_INERTIA", 0.5)
    assert "0.5 0.5 0.25" in mjcf.build_mjcf(spec)
    for (M0, c0, a0), (M1, c1, a1) in zip(reference, responses()):
        assert np.abs(M0 - M1).max() < 1e-13
        assert np.abs(c0 - c1).max() < 1e-13
        assert np.abs(a0 - a1).max() < 1e-12


def test_build_mjcf_rejects_bad_arguments_naming_them():
    spec = load_robot("pr")
    with pytest.raises(ValueError, match="^physics_dt"):
        mjcf.build_mjcf(spec, physics_dt=0.0)
    with pytest.raises(ValueError, match="^physics_dt"):
        mjcf.build_mjcf(spec, physics_dt=float("nan"))
    with pytest.raises(ValueError, match="^friction"):
        mjcf.build_mjcf(spec, friction=np.array([0.1]))
    with pytest.raises(ValueError, match="^friction"):
        mjcf.build_mjcf(spec, friction=np.array([0.1, -1.0]))
    with pytest.raises(ValueError, match="^effort_limit"):
        mjcf.build_mjcf(spec, effort_limit=np.array([10.0, 5.0]))  # passive q2
    with pytest.raises(ValueError, match="^effort_limit"):
        mjcf.build_mjcf(spec, effort_limit=np.array([np.inf, 0.0]))
