"""DFL plans from a moving state and the q3 + q4 actuator-fault scenario (Sect. VI-A).

When both distal actuators of the fully actuated XYRR robot fail mid-motion, the
supervisor switches to DFL for the (XY)_a(RR)_u robot that remains. The robot is then
moving, so the plan must start from the measured (q, qdot) (ERRATA 7's flatness map with
a chosen compensator start) and end at rest at the goal (ERRATA 8).

Independent truths used here:

* eq. (12) and its time derivative, typed here, for z(0) and z'(0); z''(0) = xi1 e4
  (ERRATA 7);
* the true dynamics of the simulator: MuJoCo's forward dynamics of the MJCF the simulator
  builds (not the controller's closed-form model), integrated by DOP853 at tight
  tolerances, under the paper's compensator (13)-(15) as printed with ERRATA 6
  (``PaperCompensator``, another implementation than the law's jet compensator) fed
  v = z_d^(6) without feedback, its state started from e4 . z_d^(k)(0);
* the MuJoCo ``SimEngine`` at 1 kHz with efforts held per 1 ms and the production
  ``ComputedTorque`` before the fault.
"""

from __future__ import annotations

import math
import time as _time

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_control.laws.computed_torque.computed_torque import ComputedTorque
from uam_control.laws.dfl import (DFLTracking, PaperCompensator, PlanError, plan_from_state,
                             plan_rest_to_rest)
from uam_control.models.xyrr_model import XYRRModel
from uam_control.laws.computed_torque.rest_to_rest_quintic import rest_to_rest_quintic
from uam_sim.engine import SimEngine
from uam_sim.mjcf import build_mjcf
from uam_common.robot_spec import load_robot

from testing import xyrr_joint_error as angle_error

FULL = load_robot("xyrr_full")
FAULTY = FULL.with_passive(["q3", "q4"])          # what remains after the fault
MODEL = XYRRModel.from_spec(FAULTY)
L3, K4 = 1.0, 2.0 / 3.0                           # the robot file's l3 and k4 (m)
Q0 = np.array([1.0, 1.0, 0.0, math.pi / 8])
QD_FAULT = np.array([2.0, 2.0, 1.0, 0.5])
QD_PAPER = np.array([1.0, 2.0, 0.0, math.pi / 4])
T_CT, T_FAULT, T_SWITCH, T_DFL = 3.0, 1.0, 1.03, 10.0
H = 1e-3




def cp4_and_rate(q, qd):
    """Eq. (12) and its time derivative (absolute angles th3 = q3, th4 = q3 + q4)."""
    th3, th4 = q[2], q[2] + q[3]
    w3, w4 = qd[2], qd[2] + qd[3]
    z = [q[0] + L3 * math.cos(th3) + K4 * math.cos(th4),
         q[1] + L3 * math.sin(th3) + K4 * math.sin(th4)]
    zd = [qd[0] - L3 * w3 * math.sin(th3) - K4 * w4 * math.sin(th4),
          qd[1] + L3 * w3 * math.cos(th3) + K4 * w4 * math.cos(th4)]
    return np.array(z), np.array(zd)


class MuJoCoPlant:
    """qddot = f(q, qdot, tau) by MuJoCo on the simulator's own MJCF (RK4 not involved)."""

    def __init__(self, spec):
        self.m = mujoco.MjModel.from_xml_string(build_mjcf(spec))
        self.d = mujoco.MjData(self.m)

    def acceleration(self, q, qd, tau):
        self.d.qpos[:] = q
        self.d.qvel[:] = qd
        self.d.qfrc_applied[:] = tau
        mujoco.mj_forward(self.m, self.d)
        return self.d.qacc.copy()


def integrate_under_paper_compensator(plan, plant):
    """Continuous (13)-(15) with v = z_d^(6)(t), PFL by the controller's model, true plant."""
    comp = PaperCompensator(MODEL, corrected=True)
    q0, v0 = plan.q_start, plan.qdot_start
    Z0 = plan.flat([0.0])[0]
    th4 = q0[2] + q0[3]
    e4 = np.array([math.cos(th4), math.sin(th4)])
    xi_p0 = [float(e4 @ Z0[k]) for k in (2, 3, 4, 5)]      # xi_k = e4 . z^(k+1)

    def rhs(t, s):
        q, qd = s[:4], s[4:8]
        a, xid = comp.output(q, qd, s[8:], plan.flat([t])[0, 6])
        return np.concatenate([qd, plant.acceleration(q, qd, MODEL.pfl_effort(q, qd, a)),
                               xid])

    sol = solve_ivp(rhs, (0.0, plan.duration), np.r_[q0, v0, xi_p0], method="DOP853",
                    rtol=1e-11, atol=1e-12)
    assert sol.success, sol.message
    return sol.y[:4, -1], sol.y[4:8, -1]


# A few random moving states (seeded), with goals up to 1.5 m / 1 rad away, T = 10 s:
# the first four regular ones of the seed with the default search, and one for which
# only negative xi1 is tried (a regular negative plan exists there).
def _random_tasks(n=5, seed=7):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = np.r_[rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi), rng.uniform(-1, 1)]
        v = rng.uniform(-0.5, 0.5, 4)
        g = np.r_[q[:2] + rng.uniform(-1.5, 1.5, 2), q[2] + rng.uniform(-1, 1),
                  rng.uniform(-0.8, 0.8)]
        out.append((q, v, g))
    return out


_TASKS = _random_tasks()
RANDOM_CASES = [(_TASKS[i], (1.0, -1.0)) for i in (0, 2, 3)] + [(_TASKS[4], (-1.0,))]


@pytest.mark.parametrize("task,signs", RANDOM_CASES,
                         ids=["state0", "state2", "state3", "state4-negative-xi1"])
def test_plan_from_random_moving_state_starts_at_it_and_reaches_rest_goal(task, signs):
    q, v, goal = task
    plan = plan_from_state(MODEL, q, v, goal, T_DFL, signs=signs,
                           position_min=FAULTY.position_min, position_max=FAULTY.position_max)
    S = plan.sample([0.0, T_DFL])
    # The plan's own start and end (inverse flatness map).
    np.testing.assert_allclose(S["q"][0], q, atol=1e-9)
    np.testing.assert_allclose(S["qdot"][0], v, atol=1e-9)
    assert angle_error(S["q"][1], goal) < 1e-9
    np.testing.assert_allclose(S["qdot"][1], 0.0, atol=1e-9)
    # Independent: z, z' of eq. (12) at the measured state, z'' = xi1 e4 (ERRATA 7),
    # the compensator start as chosen, xi1' = ... = 0, and its sign.
    z, zd = cp4_and_rate(q, v)
    np.testing.assert_allclose(S["z"][0, 0], z, atol=1e-12)
    np.testing.assert_allclose(S["z"][0, 1], zd, atol=1e-12)
    th4 = q[2] + q[3]
    np.testing.assert_allclose(S["z"][0, 2], plan.xi_start[0] * np.array(
        [math.cos(th4), math.sin(th4)]), atol=1e-12)
    np.testing.assert_array_equal(plan.xi_start[1:], 0.0)
    assert math.copysign(1.0, plan.xi_start[0]) in signs
    assert max(plan.report.peak_effort) <= 400.0
    # Independent: the true (MuJoCo) dynamics under the paper's compensator.
    qT, vT = integrate_under_paper_compensator(plan, MuJoCoPlant(FAULTY))
    err = angle_error(qT, goal)
    r = plan.report
    print(f"\nxi1 {plan.xi_start[0]:+g} -> {plan.xi_goal[0]:+g}, peak effort "
          f"{max(r.peak_effort):.0f} N, min |xi1| {r.min_xi1:.3f}, min c34 "
          f"{r.min_c34:.2f}, link 3 turns {r.rotation_link3_deg:.0f} deg, plan "
          f"{r.plan_time_s * 1e3:.0f} ms; integrated end error {err:.1e}, "
          f"|qdot| {np.abs(vT).max():.1e}")
    assert err < 1e-6
    assert np.abs(vT).max() < 1e-6


def test_plan_from_rest_equals_the_rest_to_rest_plan():
    a = plan_rest_to_rest(MODEL, Q0, QD_PAPER, T_DFL)
    b = plan_from_state(MODEL, Q0, np.zeros(4), QD_PAPER, T_DFL, a.xi_start, a.xi_goal)
    np.testing.assert_array_equal(a.coefficients, b.coefficients)
    assert b.report.xi_start_choice == "given"


# ---------------------------------------------------------------------- fault scenario
class _CTModel:
    """ComputedTorque needs ``model.n``; XYRRModel has inertia/bias but no ``n``."""

    n = 4

    def __init__(self, model):
        self.inertia, self.bias = model.inertia, model.bias


def run_fault_scenario(goal, t_dfl=T_DFL, plan_options=None, hold=1.0):
    """xyrr_full under computed torque; q3, q4 torque loss at 1 s; DFL from 1.03 s."""
    eng = SimEngine(FULL)
    eng.reset(Q0)
    ct = ComputedTorque(_CTModel(XYRRModel.from_spec(FULL)), goal, 25.0, 10.0,
                        FULL.effort_limit, angular=[False, False, True, True],
                        reference=rest_to_rest_quintic(Q0, goal, T_CT, 0.0))
    eng.inject_fault("q3", "torque_loss", at_time=T_FAULT)
    eng.inject_fault("q4", "torque_loss", at_time=T_FAULT)
    law, log = None, dict(applied=[], notes=[], phases=[])
    k_switch = int(round(T_SWITCH / H))
    k = 0
    while True:
        t = eng.time
        if k == k_switch:
            log["switch_state"] = (eng.q, eng.qdot)
            w = _time.perf_counter()
            law = DFLTracking.from_spec(FAULTY, eng.q, goal, t_dfl, xi_start=None,
                                        xi_goal=None, qdot_start=eng.qdot, period=H,
                                        start_time=t, plan_options=plan_options)
            log["build_s"] = _time.perf_counter() - w
            k_end = k_switch + int(round(law.plan.duration / H))
        out = (ct if law is None else law).update(t, eng.q, eng.qdot)
        if k == k_switch:
            log["first_z_error"] = float(np.abs(out.extras["z_error"]).max())
        assert np.all(np.isfinite(out.effort)), out.note
        eng.set_command(out.effort)
        log["applied"].append(eng.applied_effort)
        if law is not None:
            log["notes"].append(out.note)
            log["phases"].append(out.phase)
            if k == k_end:
                log["at_T"] = (eng.q, eng.qdot)
            if k == k_end + int(round(hold / H)):
                log["end"] = (eng.q, eng.qdot)
                break
        eng.step()
        k += 1
    log["applied"] = np.array(log["applied"])
    log["law"] = law
    log["k_switch"] = k_switch
    return log


@pytest.fixture(scope="module")
def fault_run():
    return run_fault_scenario(QD_FAULT)


def _report(name, log, goal):
    law, A, ks = log["law"], log["applied"], log["k_switch"]
    q, v = log["at_T"]
    qe, ve = log["end"]
    pre = np.abs(A[:ks]).max(axis=0)
    post = np.abs(A[ks:]).max(axis=0)
    r = law.plan.report
    print(f"\n{name}: switch state q = {np.round(log['switch_state'][0], 4).tolist()}, "
          f"qdot = {np.round(log['switch_state'][1], 4).tolist()}\n"
          f"  xi start {law.plan.xi_start.tolist()} -> goal {law.plan.xi_goal.tolist()} "
          f"(search: {len(r.search)} accepted), T = {law.plan.duration:g} s, plan in "
          f"{r.plan_time_s * 1e3:.0f} ms, law built in {log['build_s'] * 1e3:.0f} ms\n"
          f"  planned peak effort {np.round(r.peak_effort, 1).tolist()} N, min |xi1| "
          f"{r.min_xi1:.3f}, min c34 {r.min_c34:.2f}, link 3 turns "
          f"{r.rotation_link3_deg:.0f} deg\n"
          f"  applied peak before switch {np.round(pre, 2).tolist()}, after "
          f"{np.round(post, 2).tolist()} N (N m)\n"
          f"  first-tick |e| {log['first_z_error']:.1e}; at T: error {angle_error(q, goal):.2e}"
          f", |qdot| {np.abs(v).max():.1e}; 1 s later: {angle_error(qe, goal):.2e}, "
          f"|qdot| {np.abs(ve).max():.1e}")


@pytest.mark.parametrize("which", ["fault_goal", "paper_goal"])
def test_fault_scenario_q3_q4_torque_loss_dfl_from_moving_state_reaches_goal(which,
                                                                             fault_run):
    goal = QD_FAULT if which == "fault_goal" else QD_PAPER
    log = fault_run if which == "fault_goal" else run_fault_scenario(QD_PAPER)
    _report(which, log, goal)
    law = log["law"]
    _, qdot_switch = log["switch_state"]
    assert np.abs(qdot_switch).max() > 0.1                # really moving at the switch
    assert law.plan.xi_start[0] > 0.0                     # ERRATA 8's regular sign
    assert log["first_z_error"] < 1e-9                    # tracking from the first tick
    for key in ("at_T", "end"):
        q, v = log[key]
        assert angle_error(q, goal) < 1e-3
        assert np.abs(v).max() < 1e-3
    A = log["applied"]
    assert np.all(np.isfinite(A))
    assert np.all(np.abs(A) <= FULL.effort_limit + 1e-9)
    np.testing.assert_array_equal(A[log["k_switch"]:, 2:], 0.0)   # q3, q4 failed
    assert not any("clipped" in n or "reset" in n or "singular" in n for n in log["notes"])
    n_track = int(round(law.plan.duration / H))
    assert all(p == "tracking" for p in log["phases"][:n_track])
    assert all(p == "hold" for p in log["phases"][n_track:])


def test_retargeted_moving_state_without_regular_plan_is_refused(fault_run):
    """At the fault the robot heads for (2, 2, 1, 0.5); asking for the paper's goal in
    10 s instead has no regular plan within the effort limits: refused, naming why."""
    q, v = fault_run["switch_state"]
    with pytest.raises(PlanError) as info:
        plan_from_state(MODEL, q, v, QD_PAPER, T_DFL)
    err = info.value
    print(f"\nrefused: {str(err)[:400]}...")
    assert err.parameter == "xi_search"
    assert "effort_limit" in err.reasons and "regularity.c34" in err.reasons
    assert " at t = " in err.reasons["effort_limit"][1]
    # A given xi_start is refused with the condition and the time where it fails.
    with pytest.raises(PlanError) as info:
        plan_from_state(MODEL, q, v, QD_PAPER, T_DFL, (0.4, 0, 0, 0), (0.2, 0, 0, 0))
    assert info.value.parameter in ("effort_limit", "regularity.c34", "regularity.xi1")
    assert info.value.time is not None and 0.0 <= info.value.time <= T_DFL
    # xi1 < 0 with the link spinning (k4 - lambda34) th4'^2 > |xi1|: psi vanishes at once.
    with pytest.raises(PlanError) as info:
        plan_from_state(MODEL, q, v, QD_PAPER, T_DFL, (-0.05, 0, 0, 0), (-0.2, 0, 0, 0))
    assert info.value.parameter == "xi_start" and info.value.time == 0.0
    # With the option to extend T the planner finds a longer regular plan.
    plan = plan_from_state(MODEL, q, v, QD_PAPER, T_DFL, max_duration=20.0)
    print(f"re-planned: T = {plan.duration:g} s (asked {plan.report.duration_requested:g})"
          f", xi1 {plan.xi_start[0]:g} -> {plan.xi_goal[0]:g}, peak effort "
          f"{max(plan.report.peak_effort):.0f} N")
    assert plan.duration > T_DFL and plan.report.duration_requested == T_DFL
    np.testing.assert_allclose(plan.sample([0.0])["qdot"][0], v, atol=1e-9)


def test_bad_arguments_of_plan_from_state_are_refused_by_name():
    for kwargs, parameter in [(dict(qdot_start=[0, 0, 0]), "qdot_start"),
                              (dict(qdot_start=[0, 0, math.nan, 0]), "qdot_start"),
                              (dict(duration=-1.0), "duration"),
                              (dict(max_duration=5.0), "max_duration"),
                              (dict(signs=(2.0,)), "signs"),
                              (dict(xi1_values=(0.0,)), "xi1_values")]:
        args = dict(qdot_start=[0.1, 0, 0, 0], duration=10.0)
        args.update(kwargs)
        qdot, duration = args.pop("qdot_start"), args.pop("duration")
        with pytest.raises(PlanError) as info:
            plan_from_state(MODEL, Q0, qdot, QD_PAPER, duration, **args)
        assert info.value.parameter == parameter
