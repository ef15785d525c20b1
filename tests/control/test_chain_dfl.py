"""DFL of the (XY)_a (nR)_u CP-hinged chains, n = 1, 2, 3, with and without gravity.

The truth is the closed-form model ``PlanarChainModel`` (checked against MuJoCo elsewhere):
the CP lemma and the recursion are checked on its accelerations, the compensator by
integrating it (solve_ivp, rtol 1e-11) beside a chain of 2n + 2 integrators fed the same
``v(t)``, and tracking by a 1 ms zero-order-hold simulation of it. The n = 2 horizontal maps
are compared with the paper-specific implementation (:mod:`uam_control.laws.dfl`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_common.robot_spec import load_robot
from uam_control.laws.dfl import JetCompensator, flat_outputs
from uam_control.laws.dfl.chain_flatness import ChainFlatness
from uam_control.laws.dfl.chain_plan import ChainPlanError, plan_from_state, plan_rest_to_rest
from uam_control.laws.dfl.chain_tracking import ChainDFLTracking
from uam_control.models.xyrr_model import XYRRModel

ROBOTS = ["xyr", "xyrr", "xyrrr", "xyr_vertical", "xyrr_vertical", "xyrrr_vertical"]
FACT = np.array([math.factorial(k) for k in range(12)], dtype=float)


def setup(name):
    spec = load_robot(name)
    return spec, ChainFlatness.from_spec(spec)


def random_state(rng, f):
    """A random state with |s| >= 0.5 and the relative angles within 70 degrees."""
    n = f.n
    q = np.r_[rng.uniform(-2, 2, 2), rng.uniform(-3, 3), rng.uniform(-1.2, 1.2, n - 1)]
    qd = rng.uniform(-1, 1, n + 2)
    xi = np.r_[rng.choice([-1, 1]) * rng.uniform(0.5, 3), rng.uniform(-1, 1, 2 * n - 1)]
    return q, qd, xi


def rel_err(a, b):
    """Row-wise error relative to the row's size (derivatives of high order are large)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    return float((np.abs(a - b).max(axis=-1) / np.maximum(1.0, np.abs(b).max(axis=-1))).max())


def link_frames(q, qd, qdd):
    """Absolute angles, rates, accelerations and e_i, n_i (as 2-vectors), shape (n, ...)."""
    th, w, a = (np.cumsum(x[2:]) for x in (q, qd, qdd))
    e = np.stack([np.cos(th), np.sin(th)], axis=-1)
    return th, w, a, e, np.stack([-e[:, 1], e[:, 0]], axis=-1)


# ------------------------------------------------------------------------ the maps
@pytest.mark.parametrize("name", ROBOTS)
def test_flat_map_and_its_inverse_are_inverse_to_round_off_at_random_regular_states(name):
    spec, f = setup(name)
    rng = np.random.default_rng(11)
    for _ in range(25):
        q, qd, xi = random_state(rng, f)
        jet = f.jet_from_state(q, qd, xi)
        assert jet.shape == (2 * f.n + 2, 2)
        np.testing.assert_allclose(jet[0], f.flat_output(q), atol=1e-12)
        v = rng.uniform(-2, 2, 2)
        st = f.state_from_jet(np.vstack([jet, v]), f.branches(q, qd, xi), q_ref=q)
        assert rel_err(st.q, q) < 1e-11 and rel_err(st.qdot, qd) < 1e-10
        assert rel_err(st.xi, xi) < 1e-10
        # ... and back: the jet of the recovered state is the jet we started from.
        assert rel_err(f.jet_from_state(st.q, st.qdot, st.xi), jet) < 1e-10
        # The top row v is what the compensator is asked for: both give the same input.
        force, xi_dot = f.compensator(q, qd, xi, v)
        assert rel_err(st.force, force) < 1e-10 and rel_err(st.xi_dot, xi_dot) < 1e-10


@pytest.mark.parametrize("name", ROBOTS)
def test_forces_of_the_inverse_map_produce_its_accelerations_on_the_true_model(name):
    spec, f = setup(name)
    rng = np.random.default_rng(12)
    for _ in range(10):
        q, qd, xi = random_state(rng, f)
        st = f.state_from_jet(np.vstack([f.jet_from_state(q, qd, xi), rng.uniform(-2, 2, 2)]),
                              f.branches(q, qd, xi))
        qdd = f.model.forward_dynamics(st.q, st.qdot, np.r_[st.force, np.zeros(f.n)])
        assert rel_err(qdd, st.qddot) < 1e-10


def test_cp_lemma_hinge_force_does_not_enter_the_cp_acceleration_across_the_body():
    """One free body, random forces: (p'' - g) . n = (k/(m d)) G . n, whatever F is."""
    rng = np.random.default_rng(13)
    for _ in range(20):
        m, d, inertia = rng.uniform(0.2, 3), rng.uniform(0.1, 1), rng.uniform(0, 1)
        k = (inertia + m * d * d) / (m * d)
        th, w = rng.uniform(-3, 3), rng.uniform(-2, 2)
        e, nrm = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
        g, F, G = rng.uniform(-10, 10, 2), rng.uniform(-10, 10, 2), rng.uniform(-10, 10, 2)
        com_acc = (F + G) / m + g
        th_acc = ((k - d) * (G @ nrm) - d * (F @ nrm)) / inertia if inertia > 0 else None
        if th_acc is None:
            continue
        cp_acc = com_acc + (k - d) * (th_acc * nrm - w * w * e)
        assert (cp_acc - g) @ nrm == pytest.approx(k / (m * d) * (G @ nrm), abs=1e-10)


@pytest.mark.parametrize("name", ROBOTS)
def test_cp_lemma_every_parallel_vector_is_along_its_link_on_the_true_model(name):
    """Random states and forces: z'' - g is along the last link, and each
    u_i = h_{i+1}'' - g + k_i/(m_i d_i) F_{i+1} along link i (F from the model's c'')."""
    spec, f = setup(name)
    model, n, g = f.model, f.n, np.asarray(spec.gravity)
    rng = np.random.default_rng(14)
    for _ in range(20):
        q, qd = random_state(rng, f)[:2]
        tau = np.r_[rng.uniform(-50, 50, 2), np.zeros(n)]
        qdd = model.forward_dynamics(q, qd, tau)
        th, w, a, e, nrm = link_frames(q, qd, qdd)
        kin = model.kinematics(q, qd)
        com_acc = np.einsum("iak,k->ia", kin.com_jacobian, qdd) + kin.com_bias_acceleration
        hinge_acc = [qdd[:2]]
        for i in range(n):
            hinge_acc.append(hinge_acc[-1] + f.k[i] * (a[i] * nrm[i] - w[i] ** 2 * e[i]))
        for i in range(n):
            F_next = sum((spec.link_mass[2 + j] * (com_acc[2 + j] - g) for j in range(i + 1, n)),
                         np.zeros(2))
            u = hinge_acc[i + 1] - g + f.kappa[i] * F_next
            assert abs(u @ nrm[i]) < 1e-10 * max(1.0, np.linalg.norm(u)), (i, u, e[i])


def test_n2_horizontal_map_and_compensator_agree_with_the_paper_specific_implementation():
    spec, f = setup("xyrr")
    model = XYRRModel.from_spec(spec)
    paper = JetCompensator(model)
    rng = np.random.default_rng(15)
    for _ in range(30):
        q, qd, xi = random_state(rng, f)
        q[3] = rng.uniform(-1.2, 1.2)
        xi[0] = abs(xi[0])            # the paper's branch xi1 > 0
        np.testing.assert_allclose(f.jet_from_state(q, qd, xi), flat_outputs(model, q, qd, xi),
                                   rtol=1e-11, atol=1e-11)
        v = rng.uniform(-2, 2, 2)
        acc, xi_dot = paper.output(q, qd, xi, v)
        force, xi_dot2 = f.compensator(q, qd, xi, v)
        np.testing.assert_allclose(force, model.pfl_effort(q, qd, acc)[:2], rtol=1e-11,
                                   atol=1e-11)
        np.testing.assert_allclose(xi_dot2, xi_dot, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("name", ["xyr_vertical", "xyrr_vertical", "xyrrr_vertical"])
def test_static_rest_under_gravity_is_regular_with_a_constant_jet(name):
    """Hanging or inverted, every link: xi = (-g . e_last, 0, ...) gives z' = ... = 0 and
    s_i = -/+ (1 + kappa_i sum of the masses above) |g|, never 0."""
    spec, f = setup(name)
    n, g = f.n, np.asarray(spec.gravity)
    for pattern in [(-1,) * n, (1,) * n, tuple((-1) ** i for i in range(n))]:
        th = np.where(np.array(pattern) < 0, -math.pi / 2, math.pi / 2)
        q = np.r_[0.5, -0.3, th[0], np.diff(th)]
        e_last = np.array([math.cos(th[-1]), math.sin(th[-1])])
        xi = np.r_[-g @ e_last, np.zeros(2 * n - 1)]
        jet = f.jet_from_state(q, np.zeros(n + 2), xi)
        np.testing.assert_allclose(jet[1:], 0.0, atol=1e-12)
        above = np.array([spec.link_mass[3 + i:].sum() for i in range(n)])
        expected = np.array(pattern, float) * 9.81 * (1 + f.kappa * above)
        np.testing.assert_allclose(f.magnitudes(q, np.zeros(n + 2), xi), expected, rtol=1e-12)
        assert f.branches(q, np.zeros(n + 2), xi) == tuple(float(p) for p in pattern)


@pytest.mark.parametrize("name", ["xyr", "xyrr", "xyrrr"])
def test_horizontal_rest_needs_zdd_along_the_last_link_and_zdd_zero_is_singular(name):
    spec, f = setup(name)
    n = f.n
    q = np.r_[0.5, -0.3, 0.4, np.full(n - 1, 0.3)]
    xi = np.r_[0.7, np.zeros(2 * n - 1)]
    jet = f.jet_from_state(q, np.zeros(n + 2), xi)
    th_last = q[2:].sum()
    np.testing.assert_allclose(jet[1], 0.0, atol=1e-14)
    np.testing.assert_allclose(jet[2], 0.7 * np.array([math.cos(th_last), math.sin(th_last)]),
                               atol=1e-14)
    with pytest.raises(ValueError, match="singular"):
        f.compensator(q, np.zeros(n + 2), np.zeros(2 * n), [0.0, 0.0])


# ------------------------------------------------------------------------ the closed loop
@pytest.mark.parametrize("name", ROBOTS)
def test_closed_loop_gives_z_2n_plus_2_equal_v_pointwise_on_the_true_dynamics(name):
    """d/dt of z^(2n+1)(q, q', xi) along the true vector field (model + compensator) is v;
    central differences along the flow, so agreement to ~1e-8 relative."""
    spec, f = setup(name)
    n = f.n
    rng = np.random.default_rng(17)
    worst = 0.0
    for _ in range(10):
        st = flat_start(rng, spec, f)[0]
        v = rng.uniform(-1, 1, 2) * FACT[2 * n + 2]
        force, xi_dot = f.compensator(st.q, st.qdot, st.xi, v)
        qdd = f.model.forward_dynamics(st.q, st.qdot, np.r_[force, np.zeros(n)])
        x, dx = np.r_[st.q, st.qdot, st.xi], np.r_[st.qdot, qdd, xi_dot]
        eps = 1e-4 / np.linalg.norm(dx)
        top = [f.jet_from_state(*np.split(x + c * eps * dx, [n + 2, 2 * n + 4]))[-1]
               for c in (-2, -1, 1, 2)]
        rate = (top[0] - 8 * top[1] + 8 * top[2] - top[3]) / (12 * eps)
        worst = max(worst, np.abs(rate - v).max() / np.abs(v).max())
    print(f"{name}: max |d/dt z^({2 * n + 1}) - v| / |v| = {worst:.1e}")
    assert worst < 1e-6


def smooth_v(rng, amplitude):
    amp = rng.uniform(-amplitude, amplitude, (2, 3))
    om, ph = rng.uniform(0.5, 3.0, (2, 3)), rng.uniform(0, 2 * math.pi, (2, 3))
    return lambda t: (amp * np.sin(om * t + ph)).sum(axis=1)


def flat_start(rng, spec, f):
    """A regular state from a mild flat-output jet (so the motion stays regular)."""
    n = f.n
    grav = np.any(np.asarray(spec.gravity) != 0.0)
    while True:
        jet = rng.uniform(-0.1, 0.1, (2 * n + 3, 2)) / FACT[:2 * n + 3, None]
        jet[0] = rng.uniform(-1, 1, 2)
        angle = rng.uniform(-3, 3)
        jet[2] = rng.uniform(-0.5, 0.5, 2) if grav else rng.uniform(0.8, 1.5) * np.array(
            [math.cos(angle), math.sin(angle)])
        branches = tuple(rng.choice([-1.0, 1.0], n)) if grav else (1.0,) * n
        st = f.state_from_jet(jet, branches)
        if np.abs(st.magnitudes).min() > 0.5 and (n == 1 or np.abs(st.cosines).min() > 0.5):
            return st, jet, branches


@pytest.mark.parametrize("name", ROBOTS)
def test_closed_loop_gives_z_2n_plus_2_equal_v_on_the_true_dynamics(name):
    spec, f = setup(name)
    n, N = f.n, 2 * f.n + 2
    rng = np.random.default_rng(16)
    st, jet, branches = flat_start(rng, spec, f)
    T = 1.5
    # v moves z by ~0.2 m over T beyond the initial jet's polynomial: a real motion.
    v_of = smooth_v(rng, 0.2 * FACT[N] / T ** N)

    def rhs(t, x):
        q, qd, xi, chain = x[:n + 2], x[n + 2:2 * n + 4], x[2 * n + 4:4 * n + 4], x[4 * n + 4:]
        v = v_of(t)
        force, xi_dot = f.compensator(q, qd, xi, v)
        qdd = f.model.forward_dynamics(q, qd, np.r_[force, np.zeros(n)])
        chain = chain.reshape(N, 2)
        return np.concatenate([qd, qdd, xi_dot, chain[1:].ravel(), v])

    x0 = np.concatenate([st.q, st.qdot, st.xi, jet[:N].ravel()])
    sol = solve_ivp(rhs, (0.0, T), x0, method="DOP853", rtol=1e-11, atol=1e-11,
                    dense_output=True)
    assert sol.success
    worst = travel = z_err = 0.0
    for t in np.linspace(0.0, T, 21):
        x = sol.sol(t)
        q, qd, xi = x[:n + 2], x[n + 2:2 * n + 4], x[2 * n + 4:4 * n + 4]
        mags = f.magnitudes(q, qd, xi)
        assert np.all(np.sign(mags) == branches)     # stayed regular
        travel = max(travel, np.abs(f.flat_output(q) - jet[0]).max())
        jet_t, chain = f.jet_from_state(q, qd, xi), x[4 * n + 4:].reshape(N, 2)
        worst = max(worst, rel_err(jet_t, chain))
        z_err = max(z_err, np.abs(jet_t[0] - chain[0]).max())
    print(f"{name}: max |z - chain| = {z_err:.1e} m, max |z^(j) - chain^(j)| / max(1, "
          f"|chain^(j)|) = {worst:.2e} over {T} s "
          f"(z travels {travel:.2f} m; {sol.nfev} evaluations)")
    assert worst < 1e-8


# ------------------------------------------------------------------------ plans
HANG = -math.pi / 2
#: robot: (q_start, q_goal, T s, error poles 1/s, hold after T s), as bench/chain_dfl_figures.py.
CASES = {
    "xyr": ([1.0, 1.0, 0.0], [1.0, 2.0, math.pi / 4], 4.0, 4.0, 0.2),
    "xyrr": ([1.0, 1.0, 0.0, math.pi / 8], [1.0, 2.0, 0.0, math.pi / 4], 6.0, 4.0, 0.2),
    "xyrrr": ([1.0, 1.0, 0.0, math.pi / 8, math.pi / 8],
              [1.0, 2.0, 0.0, math.pi / 4, -math.pi / 8], 20.0, 2.0, 0.2),
    "xyr_vertical": ([0.0, 0.0, HANG], [1.0, 0.5, HANG], 3.0, 6.0, 1.0),
    "xyrr_vertical": ([0.0, 0.0, HANG, 0.0], [1.0, 0.5, HANG, 0.0], 3.0, 6.0, 1.0),
    "xyrrr_vertical": ([0.0, 0.0, HANG, 0.0, 0.0], [1.0, 0.5, HANG, 0.0, 0.0], 3.0, 6.0, 1.0),
}


def slide_box(spec):
    """The slides' travel ``[[x_min, x_max], [y_min, y_max]]`` from the robot file (m)."""
    return np.c_[spec.position_min[:2], spec.position_max[:2]]


def wrapped(dq):
    dq = np.array(dq, dtype=float)
    dq[2:] = (dq[2:] + math.pi) % (2 * math.pi) - math.pi
    return dq


@pytest.mark.parametrize("name", ROBOTS)
def test_rest_to_rest_plan_meets_the_rest_jets_and_reaches_the_goal_within_limits(name):
    spec, f = setup(name)
    q0, q1, T = CASES[name][:3]
    n, N = f.n, 2 * f.n + 2
    plan = plan_rest_to_rest(f, q0, q1, T, effort_limit=spec.effort_limit[:2],
                             carriage_limits=slide_box(spec))
    print(f"{name}: {plan.report.summary()}; xi ends {plan.xi_start[0]:g}, {plan.xi_goal[0]:g}")
    rest = np.zeros(n + 2)
    np.testing.assert_allclose(plan.jet(0.0)[:N], f.jet_from_state(q0, rest, plan.xi_start),
                               atol=1e-9)
    np.testing.assert_allclose(plan.jet(T)[:N], f.jet_from_state(q1, rest, plan.xi_goal),
                               atol=1e-8)
    start, goal = plan.state(0.0), plan.state(T)
    assert np.abs(wrapped(start.q - q0)).max() < 1e-9 and np.abs(start.qdot).max() < 1e-9
    assert np.abs(wrapped(goal.q - q1)).max() < 1e-8 and np.abs(goal.qdot).max() < 1e-8
    assert np.abs(wrapped(plan.q_goal - q1)).max() < 1e-8
    assert np.all(plan.report.peak_force <= spec.effort_limit[:2])
    # The interpolated reference is the exact plan state between samples too.
    t = 0.37 * T
    q_ref, qd_ref = plan.reference(t)
    exact = plan.state(t)
    assert np.abs(q_ref - exact.q).max() < 1e-7 and np.abs(qd_ref - exact.qdot).max() < 1e-6
    if np.any(spec.gravity != 0):
        # Gravity: the static compensator values, all boundary derivatives zero.
        np.testing.assert_allclose(plan.jet(0.0)[1:N], 0.0, atol=1e-12)
        assert plan.branches == (-1.0,) * n


def rk4_step(model, q, qd, tau, dt):
    n = q.size

    def rhs(x):
        return np.r_[x[n:], model.forward_dynamics(x[:n], x[n:], tau)]

    x = np.r_[q, qd]
    k1 = rhs(x)
    k2 = rhs(x + 0.5 * dt * k1)
    k3 = rhs(x + 0.5 * dt * k2)
    k4 = rhs(x + dt * k3)
    x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[:n], x[n:]


@pytest.mark.parametrize("name", ROBOTS)
def test_tracking_from_a_perturbed_start_converges_on_the_true_model_with_a_1ms_hold(name):
    spec, f = setup(name)
    q0, q1, T, poles, hold = CASES[name]
    n, h = f.n, 1e-3
    limit = spec.effort_limit[:2]
    plan = plan_rest_to_rest(f, q0, q1, T, effort_limit=limit, carriage_limits=slide_box(spec))
    law = ChainDFLTracking(f, plan, poles, limit, h, start_time=0.0)
    q = plan.q_start + 0.02 * np.r_[1.0, -1.0, np.ones(n)]    # 2 cm / 0.02 rad off, at rest
    qd = np.zeros(n + 2)
    peak, phases = np.zeros(2), set()
    for k in range(int(round((T + hold) / h))):
        out = law.update(k * h, q, qd)
        assert np.all(np.abs(out.effort[:2]) <= limit) and np.all(out.effort[2:] == 0.0)
        peak = np.maximum(peak, np.abs(out.effort[:2]))
        phases.add(out.phase)
        q, qd = rk4_step(f.model, q, qd, out.effort, h)
    err = np.abs(wrapped(q - plan.q_goal)).max()
    print(f"{name}: final error {err:.2e} m/rad, speed {np.abs(qd).max():.1e}, peak force "
          f"({peak[0]:.1f}, {peak[1]:.1f}) N (plan {plan.report.peak_force.round(1).tolist()}),"
          f" clipped ticks {law.stats['clipped']}")
    assert phases == {"tracking", "hold"}
    assert out.done
    assert err < 1e-3


# ------------------------------------------------------------------------ refusals
def test_a_chain_not_hinged_at_the_centres_of_percussion_is_refused_naming_link_length():
    spec = load_robot("xyrrr")
    length = spec.link_length.copy()
    length[3] = 0.9 * length[3]
    with pytest.raises(ValueError, match="^link_length"):
        ChainFlatness.from_spec(spec.with_changes(link_length=length))


@pytest.mark.parametrize("robot,field", [("pr", "joint_types"), ("rr_full", "joint_types"),
                                         ("xyrrr_full", "actuated")])
def test_other_structures_are_refused_naming_the_field(robot, field):
    with pytest.raises(ValueError, match=f"^{field}"):
        ChainFlatness.from_spec(load_robot(robot))


def test_hinge_friction_is_refused_naming_viscous_friction():
    spec = load_robot("xyrr")
    with pytest.raises(ValueError, match="^viscous_friction"):
        ChainFlatness.from_spec(spec.with_changes(viscous_friction=np.array([0, 0, 0.1, 0.0])))


@pytest.mark.parametrize("goal,message", [
    ([1.0, 0.5, HANG + 0.1, 0.0], "not a rest configuration under gravity"),
    ([1.0, 0.5, HANG, math.pi], "other branch"),            # link 4 inverted, 3 hanging
])
def test_a_non_rest_or_other_branch_goal_under_gravity_is_refused_naming_q_goal(goal, message):
    spec, f = setup("xyrr_vertical")
    with pytest.raises(ChainPlanError, match=f"^q_goal: .*{message}") as info:
        plan_rest_to_rest(f, [0.0, 0.0, HANG, 0.0], goal, 3.0)
    assert info.value.field == "q_goal"


def test_an_inverted_chain_plans_on_its_own_branch():
    spec, f = setup("xyrr_vertical")
    up = [0.0, 0.0, -HANG, 0.0]
    plan = plan_rest_to_rest(f, up, [0.5, 0.0, -HANG, 0.0], 3.0)
    assert plan.branches == (1.0, 1.0)
    assert plan.xi_start[0] == pytest.approx(9.81)


def test_a_plan_leaving_the_slide_travel_is_refused_naming_carriage_limits():
    """Without gravity larger end values of s mean larger excursions: (0.8, 0.4) over 20 s
    takes the n = 3 chain's carriage ~85 m out (the default search keeps within +-20 m)."""
    spec, f = setup("xyrrr")
    q0, q1, T = CASES["xyrrr"][:3]
    with pytest.raises(ChainPlanError, match="^carriage_limits"):
        plan_rest_to_rest(f, q0, q1, T, xi_start=np.r_[0.8, np.zeros(5)],
                          xi_goal=np.r_[0.4, np.zeros(5)], carriage_limits=slide_box(spec))


def test_a_horizontal_goal_with_the_other_sign_of_cos_q4_is_refused_naming_q_goal():
    spec, f = setup("xyrr")
    with pytest.raises(ChainPlanError, match="^q_goal"):
        plan_rest_to_rest(f, [1.0, 1.0, 0.0, 0.4], [1.0, 2.0, 0.0, 2.5], 6.0,
                          xi_start=[0.8, 0, 0, 0], xi_goal=[0.4, 0, 0, 0])


@pytest.mark.parametrize("kwargs,field", [
    ({"q_goal": [1.0, math.nan, 0.0, 0.3]}, "q_goal"),
    ({"q_start": [1.0, 1.0, 0.0]}, "q_start"),
    ({"duration": -1.0}, "duration"),
    ({"duration": math.nan}, "duration"),
    ({"xi_start": [0.8, 0, 0, math.nan], "xi_goal": [0.4, 0, 0, 0]}, "xi_start"),
    ({"xi_start": [0.8, 0, 0, 0], "xi_goal": [-0.4, 0, 0, 0]}, "xi_goal"),
    ({"effort_limit": [5.0, 5.0], "xi_start": [0.8, 0, 0, 0], "xi_goal": [0.4, 0, 0, 0]},
     "effort_limit"),
])
def test_bad_plan_requests_raise_value_error_naming_the_field(kwargs, field):
    spec, f = setup("xyrr")
    args = {"q_start": [1.0, 1.0, 0.0, 0.3], "q_goal": [1.0, 2.0, 0.0, 0.6], "duration": 6.0}
    args.update(kwargs)
    q_start, q_goal, duration = args.pop("q_start"), args.pop("q_goal"), args.pop("duration")
    with pytest.raises(ValueError, match=f"^{field}"):
        plan_rest_to_rest(f, q_start, q_goal, duration, **args)


def test_nan_arguments_of_the_maps_raise_value_error_naming_the_field():
    spec, f = setup("xyrrr")
    q, qd, xi = np.zeros(5), np.zeros(5), np.r_[1.0, np.zeros(5)]
    with pytest.raises(ValueError, match="^q:"):
        f.jet_from_state(np.r_[math.nan, q[1:]], qd, xi)
    with pytest.raises(ValueError, match="^xi:"):
        f.compensator(q, qd, xi[:4], [0.0, 0.0])
    with pytest.raises(ValueError, match="^v:"):
        f.compensator(q, qd, xi, [math.nan, 0.0])
    jet = np.vstack([f.jet_from_state(q, qd, xi), [0.0, 0.0]])
    jet[3, 1] = math.nan
    with pytest.raises(ValueError, match="^jet:"):
        f.state_from_jet(jet, (1, 1, 1))
    with pytest.raises(ValueError, match="^branches:"):
        f.state_from_jet(np.zeros((9, 2)), (1, 0, 1))


def test_the_law_refuses_non_hurwitz_poles_and_gives_zero_effort_on_a_nan_measurement():
    spec, f = setup("xyr_vertical")
    plan = plan_rest_to_rest(f, [0.0, 0.0, HANG], [0.5, 0.0, HANG], 2.0)
    for poles in (0.0, [-1.0, -2.0, 1.0, -1.0], [-1.0, -1.0]):
        with pytest.raises(ValueError, match="^poles"):
            ChainDFLTracking(f, plan, poles, [400, 400], 1e-3)
    law = ChainDFLTracking(f, plan, [-1.0, -2.0, -3.0, -4.0], [400, 400], 1e-3, start_time=0.0)
    assert law.name == "dfl_tracking"
    np.testing.assert_allclose(np.poly([-1, -2, -3, -4])[1:][::-1], law.f)
    out = law.update(0.0, [0.0, math.nan, HANG], [0.0, 0.0, 0.0])
    assert np.all(out.effort == 0.0) and "invalid measurement" in out.note
    out = law.update(0.0, plan.q_start, np.zeros(3))
    assert out.phase == "tracking" and np.all(np.isfinite(out.effort))
    np.testing.assert_allclose(out.reference_position, plan.q_start, atol=1e-12)
    np.testing.assert_allclose(out.extras["z_error"], 0.0, atol=1e-9)   # starts on the plan
    tight = ChainDFLTracking(f, plan, 4.0, [1.0, 1.0], 1e-3, start_time=0.0)
    out = tight.update(0.0, plan.q_start, np.zeros(3))
    assert "effort clipped" in out.note and np.abs(out.effort).max() == pytest.approx(1.0)


@pytest.mark.parametrize("name", ["xyrrr", "xyr_vertical"])
def test_a_plan_from_a_moving_state_starts_at_that_state_and_ends_at_rest_on_the_goal(name):
    spec = load_robot(name)
    flat = ChainFlatness.from_spec(spec)
    if name == "xyrrr":
        q0, v0 = np.array([1.0, 1.0, 0.2, 0.3, 0.2]), np.array([0.3, -0.2, 0.5, -0.4, 0.3])
        goal = np.array([2.0, 2.0, 1.0, 0.5, -0.3])
    else:
        q0, v0 = np.array([0.0, 0.0, -1.4]), np.array([0.2, 0.0, 0.6])
        goal = np.array([1.0, 0.5, -math.pi / 2])
    plan = plan_from_state(flat, q0, v0, goal, 20.0 if name == "xyrrr" else 5.0)
    start, end = plan.state(0.0), plan.state(plan.duration)
    np.testing.assert_allclose(start.q, q0, atol=1e-9)
    np.testing.assert_allclose(start.qdot, v0, atol=1e-9)
    wrapped = np.r_[end.q[:2] - goal[:2],
                    [math.remainder(e, 2 * math.pi) for e in end.q[2:] - goal[2:]]]
    assert np.abs(wrapped).max() < 1e-9
    assert np.abs(end.qdot).max() < 1e-9
    assert np.all(plan.report.peak_force <= 400.0)
