"""Rest-to-rest planning on the flat outputs (Sect. VI-A, Figs. 3-6, ERRATA 8-9).

"Reaches the goal" is judged by an accurate integration (DOP853, rtol 1e-11) of the full
closed-form plant, either under the plan's effort tau(t) (open loop, exponentially
sensitive: ERRATA 9) or under the continuous compensator fed v = z_d^(6) without
feedback (the flat chain only grows errors polynomially).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_control.laws.dfl import (DEFAULT_XI_GOAL, DEFAULT_XI_START, JetCompensator, PlanError,
                             plan_rest_to_rest, search_rest_to_rest)
from uam_control.models.xyrr_model import XYRRModel
from uam_common.robot_spec import load_robot

from testing import xyrr_joint_error as angle_error

SPEC = load_robot("xyrr")
MODEL = XYRRModel.from_spec(SPEC)
Q0 = np.array([1.0, 1.0, 0.0, math.pi / 8])
QD = np.array([1.0, 2.0, 0.0, math.pi / 4])    # th3 = 0, so relative = absolute q4 here
T = 10.0


@pytest.fixture(scope="module")
def paper_plan():
    return plan_rest_to_rest(MODEL, Q0, QD, T)




def integrate(plan, how):
    comp = JetCompensator(MODEL)

    def rhs(t, s):
        q, qd = s[:4], s[4:8]
        if how == "compensator":
            zd = plan.flat([t])[0]
            a, xid = comp.output(q, qd, s[8:], zd[6])
            qdd = MODEL.acceleration(q, qd, MODEL.pfl_effort(q, qd, a))
            return np.concatenate([qd, qdd, xid])
        return np.concatenate([qd, MODEL.acceleration(q, qd, plan.effort(t))])

    s0 = np.r_[plan.q_start, np.zeros(4)]
    if how == "compensator":
        s0 = np.r_[s0, plan.xi_start]
    sol = solve_ivp(rhs, (0.0, plan.duration), s0, method="DOP853", rtol=1e-11, atol=1e-12)
    assert sol.success
    return sol.y[:4, -1], sol.y[4:8, -1]


def test_paper_plan_reproduces_start_goal_and_rest(paper_plan):
    S = paper_plan.sample([0.0, T])
    np.testing.assert_allclose(S["q"][0], Q0, atol=1e-9)
    assert angle_error(S["q"][1], QD) < 1e-9
    assert S["q"][1, 2] == pytest.approx(2 * math.pi, abs=1e-9)   # one turn, continuous
    np.testing.assert_allclose(S["qdot"], 0.0, atol=1e-9)
    np.testing.assert_allclose(S["xi"][0], DEFAULT_XI_START, atol=1e-9)
    np.testing.assert_allclose(S["xi"][1], DEFAULT_XI_GOAL, atol=1e-9)
    # z_d matches eq. (12) at both ends, z_d' = 0.
    for k, q in enumerate((Q0, QD)):
        z = [q[0] + math.cos(q[2]) + 2 / 3 * math.cos(q[2] + q[3]),
             q[1] + math.sin(q[2]) + 2 / 3 * math.sin(q[2] + q[3])]
        np.testing.assert_allclose(S["z"][k, 0], z, atol=1e-12)
        np.testing.assert_allclose(S["z"][k, 1], 0.0, atol=1e-10)   # polynomial round-off


def test_paper_plan_reaches_goal_under_true_dynamics(paper_plan):
    q_ol, qd_ol = integrate(paper_plan, "open_loop")
    q_c, qd_c = integrate(paper_plan, "compensator")
    e_ol, e_c = angle_error(q_ol, QD), angle_error(q_c, QD)
    print(f"\nplan end error: open-loop tau(t) {e_ol:.2e} (|qdot| {np.abs(qd_ol).max():.1e}), "
          f"continuous compensator {e_c:.2e} (|qdot| {np.abs(qd_c).max():.1e})")
    assert e_ol < 2e-5          # ~5e-6: the integration error, amplified ~6e7 (ERRATA 9)
    assert np.abs(qd_ol).max() < 5e-5
    assert e_c < 1e-7
    assert np.abs(qd_c).max() < 1e-7


def test_paper_plan_is_regular_on_a_dense_grid(paper_plan):
    t = np.linspace(0, T, 20001)
    S = paper_plan.sample(t)
    xi1 = S["xi"][:, 0]
    assert np.all(xi1 > 0.1)
    np.testing.assert_allclose(np.abs(xi1), np.hypot(S["z"][:, 2, 0], S["z"][:, 2, 1]),
                               atol=1e-12)     # xi1^2 = |z''|^2 (Sect. VI-A)
    assert np.all(np.cos(S["q"][:, 3]) > 0.5)
    assert np.all(np.isfinite(S["tau"]))


def test_paper_plan_sizes_errata9(paper_plan):
    r = paper_plan.report
    print("\n" + paper_plan.summary())
    assert r.rotation_link3_deg == pytest.approx(360.0, abs=1e-6)   # counterclockwise
    assert r.rotation_link4_deg == pytest.approx(360.0 + 22.5, abs=1e-6)
    assert r.peak_acceleration == pytest.approx(14.5, abs=0.2)
    assert r.x_range[0] == pytest.approx(1.0, abs=1e-6)
    assert r.x_range[1] == pytest.approx(5.6, abs=0.1)
    assert r.y_range[0] == pytest.approx(0.1, abs=0.05)
    assert r.y_range[1] == pytest.approx(5.0, abs=0.1)
    assert max(r.peak_effort) < 400.0
    # The input steps at the ends although the robot is at rest (ERRATA 9).
    a = paper_plan.sample([0.0, T])["a"]
    assert np.linalg.norm(a[0]) > 0.1 and np.linalg.norm(a[1]) > 0.1


def test_xi_end_values_change_the_motion():
    """ERRATA 8: the compensator end values are a real design parameter."""
    p = plan_rest_to_rest(MODEL, Q0, QD, T, (0.1, 0, 0, 0), (0.1, 0, 0, 0))
    assert p.report.peak_acceleration > 50.0
    best = search_rest_to_rest(MODEL, Q0, QD, T)
    print(f"\nsearch: xi1 {best.xi_start[0]} -> {best.xi_goal[0]}, peak "
          f"{best.report.peak_acceleration:.2f} m/s^2, rotation "
          f"{best.report.rotation_link3_deg:.0f} deg")
    assert best.report.peak_acceleration <= 14.5 + 1e-6


@pytest.mark.parametrize("xi_start,xi_goal,parameter", [
    ((0.4, 0, 0, 0), (-0.2, 0, 0, 0), "regularity.xi1"),   # xi1 would cross 0
    ((-0.4, 0, 0, 0), (-0.2, 0, 0, 0), "regularity.c34"),  # link 4 turns orthogonal
    ((1.0, 0, 0, 0), (1.0, 0, 0, 0), "regularity.xi1"),    # |z''| dips to ~0.01
    ((0.0, 0, 0, 0), (0.2, 0, 0, 0), "xi_start"),
    ((0.3, 0, 0, 0), (0.3, 0, 0, 0), "effort_limit"),      # > 1000 N needed
])
def test_irregular_or_infeasible_plans_are_refused(xi_start, xi_goal, parameter):
    with pytest.raises(PlanError) as info:
        plan_rest_to_rest(MODEL, Q0, QD, T, xi_start, xi_goal)
    err = info.value
    print(f"\nrefused: {err}")
    assert err.parameter == parameter
    if parameter.startswith("regularity") and "sign" not in str(err):
        assert err.time is not None and 0.0 <= err.time <= T
        assert "t =" in str(err)


@pytest.mark.parametrize("kwargs,parameter", [
    (dict(duration=0.0), "duration"), (dict(duration=float("nan")), "duration"),
    (dict(q_goal=[1, 2, 0, math.pi / 2]), "q_goal"),
    (dict(q_start=[1, 1, 0]), "q_start"), (dict(q_goal=[1, 2, float("inf"), 0]), "q_goal"),
    (dict(q_goal=[1, 2, 0, math.pi]), "q_goal"),                # c34 changes sign
])
def test_bad_arguments_are_refused_by_name(kwargs, parameter):
    args = dict(q_start=Q0, q_goal=QD, duration=T)
    args.update(kwargs)
    with pytest.raises(PlanError) as info:
        plan_rest_to_rest(MODEL, args["q_start"], args["q_goal"], args["duration"])
    assert info.value.parameter == parameter


def test_pure_translation_along_the_links_has_no_regular_plan():
    """All data on one line: z2 = 0 throughout, z'' cannot turn, so xi1 must cross 0."""
    with pytest.raises(PlanError) as info:
        search_rest_to_rest(MODEL, [0, 0, 0, 0], [1, 0, 0, 0], 10.0)
    assert info.value.parameter == "xi_search"


# Several other tasks (the documented range): base moves up to ~2 m, link angle changes
# up to ~1 rad, durations 5-30 s; xi1 end values by search_rest_to_rest.
OTHER_TASKS = [
    ([0, 0, 1, 0.5], [-2, 1, 0, 0.2], 10.0),
    ([2, -1, -2, -0.4], [1, 0, -1.5, 0.4], 10.0),
    ([0, 0, 0, 0], [0, 0, 1, 0], 8.0),
    ([0, 0, 0, 0], [0, 0, 0, 0.5], 15.0),
    ([0, 0, 0, 0.3], [1.5, -1, 1, -0.2], 20.0),
    ([0, 0, 3, 0.2], [0.5, 0.5, 3.5, -0.3], 30.0),
    (Q0.tolist(), QD.tolist(), 5.0),
    (Q0.tolist(), QD.tolist(), 20.0),
]


@pytest.mark.parametrize("q_start,q_goal,duration", OTHER_TASKS)
def test_other_starts_goals_durations_plan_and_reach(q_start, q_goal, duration):
    plan = search_rest_to_rest(MODEL, q_start, q_goal, duration,
                               position_min=SPEC.position_min, position_max=SPEC.position_max)
    S = plan.sample([0.0, duration])
    np.testing.assert_allclose(S["q"][0], q_start, atol=1e-9)
    # 1e-8: the end of a link that turned several times (|q3| ~ 14 rad) is the sum of
    # degree-11 polynomial terms; its last bits vary with the BLAS kernel the machine runs.
    assert angle_error(S["q"][1], np.asarray(q_goal, dtype=float)) < 1e-8
    np.testing.assert_allclose(S["qdot"], 0.0, atol=1e-9)
    q, qd = integrate(plan, "compensator")
    err = angle_error(q, np.asarray(q_goal, dtype=float))
    r = plan.report
    print(f"\n{np.round(q_start, 3).tolist()} -> {np.round(q_goal, 3).tolist()} in {duration} s: xi1 {plan.xi_start[0]} -> "
          f"{plan.xi_goal[0]}, peak a {r.peak_acceleration:.1f} m/s^2, peak effort "
          f"{max(r.peak_effort):.0f} N, rotation {r.rotation_link3_deg:.0f} deg, "
          f"min xi1 {r.min_xi1:.3f}, min c34 {r.min_c34:.2f}, end error {err:.1e}")
    assert err < 1e-6 and np.abs(qd).max() < 1e-6
