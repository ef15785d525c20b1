"""Iterative steering of the R_a R_u arm (passive elbow, horizontal plane): the reduced
dynamics, the nilpotent approximation at the goal, the cyclic input, and the closed loop.

Truth for the closed loop is MuJoCo (``uam_sim.engine.SimEngine``, RK4 at 1 ms, its own
model built from the robot file): the law only has its controller model. Run with ``-s``
to see the iteration tables.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_common.robot_spec import load_robot
from uam_control.laws.pfl.pfl import pfl_effort
from uam_control.laws.steering.elbow import (ElbowParameters, ElbowSteering,
                                             ElbowSteeringSettings, NilpotentApproximation,
                                             ReducedDynamics, SteeringInfeasible,
                                             predict_end_state, steer)
from uam_control.models.planar_chain import PlanarChainModel
from uam_control.models.rr_model import RRModel
from uam_sim.engine import SimEngine

SPEC = load_robot("rr_horizontal")
MODEL = RRModel.from_spec(SPEC)
LIMIT = float(SPEC.effort_limit[0])
PARAMS = ElbowParameters.from_model(MODEL)
DT = 1e-3
TOL = 1e-3                      # default position / velocity tolerances

#: (name, q0, qdot0, goal): the task's starts.
CASES = [
    ("rest_to_(0.5,1)", (0.0, 0.0), (0.0, 0.0), (0.5, 1.0)),
    ("rest_to_(-1,-2)", (0.0, 0.0), (0.0, 0.0), (-1.0, -2.0)),
    ("elbow_moving_to_(0.5,1)", (0.0, 0.5), (0.0, 1.0), (0.5, 1.0)),
]


# --------------------------------------------------------------------------- helpers
def vector_fields(rd):
    """``f(x)``, ``g(x)`` of the reduced dynamics ``x' = f + g a``."""
    return (lambda x: rd.rhs(x, 0.0)), (lambda x: rd.rhs(x, 1.0) - rd.rhs(x, 0.0))


def bracket(X, Y, h):
    """``[X, Y] = DY X - DX Y`` with central-difference Jacobians (step ``h``)."""
    def jac(F, x):
        return np.column_stack([(F(x + h * e) - F(x - h * e)) / (2 * h) for e in np.eye(4)])
    return lambda x: jac(Y, x) @ X(x) - jac(X, x) @ Y(x)


def in_region_start(ap, p, v, z1=0.0, z2=0.0):
    """Privileged start with passive errors p, v > 0 in the goal frame."""
    return np.array([z1, z2, ap.sigma * p, -ap.sigma * v])


@functools.lru_cache(maxsize=None)
def closed_loop(q0, v0, goal, tmax=90.0, hold=2.0, **settings):
    """Run the law on MuJoCo from (q0, v0); stop ``hold`` s after it first reports done.

    Returns the law, the time it first reported done, the final state, the largest
    |effort| applied, the efforts on the passive joint, and whether ``done`` stayed true
    (with every error within the tolerances) for the ``hold`` seconds after.
    """
    law = ElbowSteering(MODEL, goal, ElbowSteeringSettings(**settings), LIMIT, DT)
    eng = SimEngine(SPEC, physics_dt=DT)
    eng.reset(np.array(q0, float), np.array(v0, float))
    done_t, stayed, peak, passive = None, True, 0.0, 0.0
    for i in range(int(round(tmax / DT))):
        t = i * DT
        out = law.update(t, eng.q, eng.qdot)
        assert np.isfinite(out.effort).all()
        peak = max(peak, abs(float(out.effort[0])))
        passive = max(passive, abs(float(out.effort[1])))
        if out.done and done_t is None:
            done_t = t
        if done_t is not None:
            e = np.array([eng.q[0] - goal[0], math.remainder(eng.q[1] - goal[1], 2 * math.pi),
                          eng.qdot[0], eng.qdot[1]])
            stayed = stayed and out.done and bool(np.abs(e).max() < TOL)
            if t > done_t + hold:
                break
        eng.set_command(out.effort)
        eng.step(1)
    return law, done_t, (eng.q.copy(), eng.qdot.copy()), peak, passive, stayed


def print_iterations(name, law):
    print(f"\n[{name}] phases: " + ", ".join(
        f"{p.phase} {p.start:.2f}" for p in law.phases))
    for r in law.iterations:
        print(f"  k={r.index:2d} t={r.start_time:6.2f} T={r.period:.3f} B={r.amplitude:.2e} "
              f"N={r.norm_start:.2e} ratio measured {r.measured_ratio:.4f} "
              f"predicted {r.predicted_ratio:.4f}")


# --------------------------------------------------------------------------- model
def test_arm_constants_read_off_both_models_agree():
    chain = ElbowParameters.from_model(PlanarChainModel.from_spec(SPEC))
    np.testing.assert_allclose([chain.a1, chain.a2, chain.a3],
                               [PARAMS.a1, PARAMS.a2, PARAMS.a3], rtol=1e-12)
    assert PARAMS.k == pytest.approx(1.5, rel=1e-12)


def test_a_model_with_friction_is_refused():
    with pytest.raises(ValueError, match="friction"):
        ElbowParameters.from_model(RRModel.from_spec(SPEC, friction=(0.1, 0.0)))


@pytest.mark.parametrize("model", [MODEL, PlanarChainModel.from_spec(SPEC)],
                         ids=["rr_model", "planar_chain"])
def test_pfl_reduced_dynamics_equal_the_full_models_forward_dynamics(model):
    rng = np.random.default_rng(3)
    rd = ReducedDynamics(PARAMS, (0.0, 0.0))
    worst = 0.0
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 2)
        qd = rng.uniform(-2.0, 2.0, 2)
        a = rng.uniform(-10.0, 10.0)
        tau1 = rd.effort(q[1], qd[0], qd[1], a)
        # The closed-form effort is eq. (4) of the generic PFL ...
        generic = pfl_effort(model.inertia(q), model.bias(q, qd), [0], [1], [a])
        assert tau1 == pytest.approx(generic[0], abs=1e-11)
        # ... and the full model then gives q1'' = a and the reduced q2''.
        acc = model.forward_dynamics(q, qd, np.array([tau1, 0.0]))
        reduced = np.array([a, rd.passive_acceleration(q[1], qd[0], a)])
        worst = max(worst, float(np.abs(acc - reduced).max()))
    assert worst < 1e-10


# --------------------------------------------------------------------------- approximation
@pytest.mark.parametrize("q2d", [1.0, -2.0])
def test_lie_brackets_at_the_goal_are_those_of_the_derivation(q2d):
    rd = ReducedDynamics(PARAMS, (0.5, q2d))
    ap = NilpotentApproximation(PARAMS, q2d)
    f, g = vector_fields(rd)
    x0 = np.zeros(4)
    fg = bracket(f, g, 1e-6)
    gfg = bracket(g, fg, 1e-4)
    np.testing.assert_allclose(g(x0), [0, 1, 0, ap.gamma0], atol=1e-12)
    np.testing.assert_allclose(fg(x0), [-1, 0, -ap.gamma0, 0], atol=1e-8)
    np.testing.assert_allclose(bracket(f, fg, 1e-4)(x0), 0.0, atol=1e-6)
    np.testing.assert_allclose(gfg(x0), [0, 0, 0, -2 * ap.kappa], atol=1e-5)
    np.testing.assert_allclose(bracket(f, gfg, 1e-3)(x0), [0, 0, 2 * ap.kappa, 0], atol=1e-4)
    # The linearization has rank 2 only: (B, AB, A^2 B, A^3 B) spans 2 dimensions.
    A = np.column_stack([(f(h * e) - f(-h * e)) / (2 * h) for e, h in zip(np.eye(4), [1e-6] * 4)])
    B = g(x0)
    ctrb = np.column_stack([B, A @ B, A @ A @ B, A @ A @ A @ B])
    assert np.linalg.matrix_rank(ctrb, tol=1e-6) == 2


def test_nilpotent_approximation_is_homogeneous_under_the_fixed_horizon_dilation():
    ap = NilpotentApproximation(PARAMS, 1.0)
    z, a = np.array([0.3, -0.2, 0.5, 0.7]), 1.3
    for eps in (0.5, 0.1, 0.01):
        lhs = ap.rhs(ap.dilate(z, eps), eps * a)
        np.testing.assert_allclose(lhs, ap.dilate(ap.rhs(z, a), eps), rtol=1e-14)


@pytest.mark.parametrize("q2d", [1.0, -2.0])
def test_one_period_map_error_scales_as_the_dropped_terms_predict(q2d):
    """Along a ray of errors e = s e1 (s -> 0) the arm's one-period map minus the
    approximation's is O(s^1.5) in position (weight-3 terms) and O(s^2) in velocity (the
    weight-3 terms integrate to zero for the symmetric input); after the predicted D3 + D4
    the remainder is of higher order still."""
    ap = NilpotentApproximation(PARAMS, q2d)
    scales = np.array([1e-3, 4e-4, 1.6e-4, 6.4e-5])
    err3, err4, res = [], [], []
    for s in scales:
        z0 = in_region_start(ap, s, s)
        cyc = steer(ap, z0, (0.3 * z0[2], 0.3 * z0[3]))

        def rhs(t, y):
            a = float(cyc.acceleration(t))
            return np.concatenate([ap.rhs(y[:4], a), ap.exact_rhs(y[:4] + y[4:], a)
                                   - ap.rhs(y[:4], a)])
        y = solve_ivp(rhs, (0.0, cyc.T), np.concatenate([z0, np.zeros(4)]), method="DOP853",
                      rtol=1e-11, atol=1e-20).y[:, -1]
        d = y[4:]                                        # arm minus approximation at T
        pred = predict_end_state(ap, z0, cyc)
        err3.append(abs(d[2]))
        err4.append(abs(d[3]))
        res.append(np.abs(d - pred.d3 - pred.d4)[2:].max())
    slope3 = np.polyfit(np.log(scales), np.log(err3), 1)[0]
    slope4 = np.polyfit(np.log(scales), np.log(err4), 1)[0]
    slope_res = np.polyfit(np.log(scales), np.log(res), 1)[0]
    print(f"\nq2d={q2d}: slopes position {slope3:.3f}, velocity {slope4:.3f}, "
          f"after D3+D4 {slope_res:.3f}")
    assert slope3 == pytest.approx(1.5, abs=0.1)
    assert slope4 == pytest.approx(2.0, abs=0.05)
    assert slope_res > 2.3
    assert res[-1] < 1e-3 * max(err3[-1], err4[-1])


@pytest.mark.parametrize("q2d", [1.0, -2.0, 0.4, 2.6])
@pytest.mark.parametrize("p,v,z1,z2", [(0.3, 0.3, 0.0, 0.0), (0.1, 0.02, 0.0, 0.0),
                                       (0.2, 0.15, 0.01, -0.02)])
def test_cyclic_input_steers_the_approximation_exactly_to_the_goal(q2d, p, v, z1, z2):
    ap = NilpotentApproximation(PARAMS, q2d)
    z0 = in_region_start(ap, p, v, z1, z2)
    cyc = steer(ap, z0)
    sol = solve_ivp(lambda t, z: ap.rhs(z, float(cyc.acceleration(t))), (0.0, cyc.T), z0,
                    method="DOP853", rtol=1e-12, atol=1e-14)
    assert np.abs(sol.y[:, -1]).max() < 1e-9
    assert np.abs(cyc.end_state(ap, z0)).max() < 1e-9


def test_cyclic_amplitude_is_hoelder_continuous_with_exponent_one_half():
    ap = NilpotentApproximation(PARAMS, 1.0)
    e1 = in_region_start(ap, 0.2, 0.2)
    base = steer(ap, e1, (0.3 * e1[2], 0.3 * e1[3]))
    for s in (0.1, 1e-3, 1e-6):
        e = s * e1
        cyc = steer(ap, e, (0.3 * e[2], 0.3 * e[3]))
        assert cyc.T == pytest.approx(base.T, rel=1e-12)         # tau = p / v is kept
        assert cyc.B == pytest.approx(math.sqrt(s) * base.B, rel=1e-12)


@pytest.mark.parametrize("p,v", [(-0.1, 0.1), (0.1, -0.1)],
                         ids=["past_the_goal", "moving_away"])
def test_steering_from_outside_the_contraction_region_is_refused(p, v):
    ap = NilpotentApproximation(PARAMS, 1.0)
    with pytest.raises(SteeringInfeasible):
        steer(ap, in_region_start(ap, p, v))


# --------------------------------------------------------------------------- closed loop
@pytest.mark.parametrize("name,q0,v0,goal", CASES, ids=[c[0] for c in CASES])
def test_iterative_law_reaches_the_goal_on_mujoco_within_the_effort_limit(name, q0, v0, goal):
    law, done_t, (q, qd), peak, passive, stayed = closed_loop(q0, v0, goal)
    print_iterations(name, law)
    print(f"  done at {done_t:.2f} s, peak |tau1| {peak:.2f} N m, iterations "
          f"{len(law.iterations)}, pulses {len(law.pulses)}")
    assert done_t is not None and done_t < 60.0
    assert stayed                       # done, within 1e-3, for 2 s after
    assert abs(q[0] - goal[0]) < TOL and abs(math.remainder(q[1] - goal[1], 2 * math.pi)) < TOL
    assert abs(qd[0]) < TOL and abs(qd[1]) < TOL
    assert peak <= LIMIT and law.saturated_ticks == 0 and passive == 0.0
    assert [p.phase.value for p in law.phases][:1] == ["alignment"]
    assert "contraction" in [p.phase.value for p in law.phases]


@pytest.mark.parametrize("name,q0,v0,goal", CASES, ids=[c[0] for c in CASES])
def test_measured_contraction_ratio_agrees_with_the_predicted_one(name, q0, v0, goal):
    """Second-order steering (default) aims so that the predicted end is 0.3 e_k. The
    prediction drops O(eps^5) terms: at the entry error (N ~ 0.6) they shift the ratio by
    about 0.01; from N < 0.1 on the ratio is then set by discretization (1 ms hold, mid-tick
    PFL, MuJoCo's model) at the 1e-3 level."""
    law = closed_loop(q0, v0, goal)[0]
    recs = [r for r in law.iterations if r.measured_ratio is not None]
    assert len(recs) >= 6
    for r in recs:
        assert r.predicted_ratio == pytest.approx(0.3, abs=2e-3)
        tol = 0.02 if r.norm_start > 0.1 else 3e-3
        assert abs(r.measured_ratio - r.predicted_ratio) < tol, r


def test_first_order_steering_ratio_deviates_from_eta_as_the_dropped_terms_predict():
    """With the approximation aimed at 0.3 e_k itself, the measured ratio exceeds 0.3 by
    the effect of D3 + D4 (0.05 at the entry error), and the prediction from the dropped
    terms follows it to within 0.01 (0.002 once N < 0.1)."""
    law = closed_loop((0.0, 0.0), (0.0, 0.0), (0.5, 1.0), second_order=False)[0]
    print_iterations("first order, rest_to_(0.5,1)", law)
    recs = [r for r in law.iterations if r.measured_ratio is not None]
    assert recs[0].measured_ratio - 0.3 > 0.03
    for r in recs:
        tol = 0.01 if r.norm_start > 0.1 else 2e-3
        assert abs(r.measured_ratio - r.predicted_ratio) < tol, r
    # The excess over eta vanishes with the error (the dropped terms are of higher
    # weight): it decreases from one iteration to the next until it is below 1e-3.
    excess = [r.measured_ratio - 0.3 for r in recs]
    first_small = next(i for i, e in enumerate(excess) if abs(e) < 1e-3)
    assert all(a > b for a, b in zip(excess[:first_small], excess[1:first_small + 1]))
    assert abs(excess[-1]) < 1e-3


def test_goal_equal_to_the_start_is_done_immediately():
    law = ElbowSteering(MODEL, (0.5, 1.0), None, LIMIT, DT)
    out = law.update(0.0, np.array([0.5, 1.0]), np.zeros(2))
    assert out.done and out.phase == "hold" and out.iteration == 0
    assert np.abs(out.effort).max() < 1e-12


def test_output_is_a_control_law_tick():
    law = ElbowSteering(MODEL, (0.5, 1.0), None, LIMIT, DT)
    assert law.name == "elbow_steering"
    out = law.update(0.0, np.zeros(2), np.zeros(2))
    assert out.effort.shape == (2,) and out.effort[1] == 0.0
    assert out.acceleration.shape == (1,) and out.phase == "alignment"
    bad = law.update(0.001, np.array([np.nan, 0.0]), np.zeros(2))
    assert np.all(bad.effort == 0.0) and "invalid state" in bad.note


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("field,value", [
    ("kp", 0.0), ("kd", -1.0), ("period", 0.0), ("contraction", 1.0),
    ("tolerance", 0.0), ("velocity_tolerance", -1e-3), ("max_iterations", 0),
    ("entry_error", 0.0), ("effort_fraction", 1.5), ("second_order", "yes"),
    ("align_speed", float("nan")), ("max_pulses", 2.5)])
def test_bad_settings_raise_value_error_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ElbowSteeringSettings(**{field: value})


@pytest.mark.parametrize("kwargs,field", [
    (dict(goal=(0.0, math.pi / 2)), "q2d"), (dict(goal=(0.0,)), "goal"),
    (dict(effort_limit=0.0), "effort_limit"), (dict(control_period=-1e-3), "control_period")])
def test_bad_arguments_raise_value_error_naming_them(kwargs, field):
    args = dict(goal=(0.5, 1.0), effort_limit=LIMIT, control_period=DT) | kwargs
    with pytest.raises(ValueError, match=field):
        ElbowSteering(MODEL, args["goal"], None, args["effort_limit"], args["control_period"])
