"""DFL tracking at 1 kHz with a zero-order hold, like the simulator (Sect. VI-A, Fig. 7).

The plant is the closed-form full model (validated against MuJoCo and a numerical
Lagrangian in test_xyrr_model.py), integrated by classical RK4 with two substeps per 1 ms
period while the law's effort is held. The output error is measured from the plant state
(eq. 12) against the plan, and compared with the solution of the designed 6th-order
linear error ODE (gains rebuilt here from the poles with numpy).
"""

from __future__ import annotations

import math
import time as _time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_control.laws.dfl import DFLTracking, TrackingGains, plan_rest_to_rest
from uam_control.models.xyrr_model import XYRRModel
from uam_common.robot_spec import load_robot

from testing import cp4

SPEC = load_robot("xyrr")
MODEL = XYRRModel.from_spec(SPEC)
Q0 = np.array([1.0, 1.0, 0.0, math.pi / 8])
QD = np.array([1.0, 2.0, 0.0, math.pi / 4])
T = 10.0
H = 1e-3
POLE = 2.0           # the law's default: all poles at -2 rad/s


@pytest.fixture(scope="module")
def plan():
    return plan_rest_to_rest(MODEL, Q0, QD, T)


def held_step(s, tx, ty, h, n=2):
    """RK4 over h with (tx, ty) held; s = (q, qdot) as 8 floats (plain floats: fast)."""
    acc = MODEL.acceleration_xyrr

    def f(u):
        return (u[4], u[5], u[6], u[7]) + acc(u[2], u[3], u[4], u[5], u[6], u[7], tx, ty)

    u = [float(v) for v in s]
    dt = h / n
    for _ in range(n):
        k1 = f(u)
        k2 = f([u[i] + 0.5 * dt * k1[i] for i in range(8)])
        k3 = f([u[i] + 0.5 * dt * k2[i] for i in range(8)])
        k4 = f([u[i] + dt * k3[i] for i in range(8)])
        u = [u[i] + dt / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(8)]
    return np.array(u)


def run(law, q0, t_end=T, periods=None, disturb=None):
    """Simulate the law on the plant. Returns final state, log of (t, q, effort, output)."""
    s = np.r_[np.asarray(q0, dtype=float), np.zeros(4)]
    t, k, log = 0.0, 0, []
    while t <= t_end + 1e-12:
        if disturb is not None:
            s = disturb(t, s)
        out = law.update(t, s[:4], s[4:])
        assert np.all(np.isfinite(out.effort)), out.note
        log.append((t, s.copy(), out))
        h = H if periods is None else periods[k % len(periods)]
        if t + h > t_end + 1e-12:
            break
        s = held_step(s, out.effort[0], out.effort[1], h)
        t, k = t + h, k + 1
    return s, log


def goal_error(q):
    d = np.asarray(q, dtype=float) - QD
    d[2:] = (d[2:] + math.pi) % (2 * math.pi) - math.pi
    return float(np.abs(d).max())




@pytest.fixture(scope="module")
def tracking_run(plan):
    law = DFLTracking(MODEL, plan)
    return run(law, Q0)


def test_tracking_reaches_goal_at_T_paper_example(plan, tracking_run):
    s, log = tracking_run
    err = goal_error(s[:4])
    peak = np.max([np.abs(o.effort[:2]) for _, _, o in log], axis=0)
    zerr = max(np.abs(plan.flat([t])[0, 0] - cp4(x[:4])).max() for t, x, _ in log)
    print(f"\ntracking: end error {err:.2e} (|qdot| {np.abs(s[4:]).max():.1e}), max output "
          f"error {zerr:.1e} m, peak effort x {peak[0]:.1f} N, y {peak[1]:.1f} N")
    assert err < 1e-4
    assert np.abs(s[4:]).max() < 1e-3
    assert zerr < 1e-4
    assert np.all(peak < SPEC.effort_limit[:2])
    assert log[-1][2].phase == "hold" and log[-1][2].done
    assert all(o.phase == "tracking" and not o.note for t, _, o in log if t < T - 1e-9)
    np.testing.assert_array_equal([o.effort[2:] for _, _, o in log], 0.0)


def test_open_loop_hold_consistent_sequence_reaches_goal(plan):
    law = DFLTracking(MODEL, plan, mode="open_loop")        # open_loop_input="zoh"
    s, log = run(law, Q0)
    err = goal_error(s[:4])
    print(f"\nopen loop (hold-consistent sequence): end error {err:.2e}")
    assert err < 1e-3
    assert all(o.phase == "open_loop" for t, _, o in log if t < T - 1e-9)


def test_open_loop_sampled_plan_effort_misses_goal_errata9(plan):
    """Holding samples of the continuous tau(t) differs from the hold-consistent sequence
    by milli-newtons, yet the unstable passive motion amplifies it ~6e7-fold."""
    sampled = DFLTracking(MODEL, plan, mode="open_loop", open_loop_input="sampled")
    zoh = DFLTracking(MODEL, plan, mode="open_loop")
    s, log = run(sampled, Q0)
    err = goal_error(s[:4])
    diff = max(abs(o.effort[0] - zoh._zoh[k][0]) for k, (t, _, o) in enumerate(log)
               if t < T - 1e-9)
    print(f"\nopen loop (plan tau sampled at mid-period): end error {err:.3g}; "
          f"max |tau_sampled - tau_zoh| = {diff * 1e3:.2f} mN")
    assert diff < 0.01
    assert err > 1e-2


def linear_error_prediction(e0, t):
    """Solution of e^(6) + f5 e^(5) + ... + f0 e = 0 with all poles at -POLE."""
    f = np.poly([-POLE] * 6)[1:][::-1]           # f0..f5
    A = np.zeros((6, 6))
    A[:5, 1:] = np.eye(5)
    A[5] = -f
    sol = solve_ivp(lambda _, e: A @ e, (0, t[-1]), e0, t_eval=t, rtol=1e-12, atol=1e-14)
    return sol.y[0]


def rest_flat_outputs(q, xi):
    """ERRATA 8: z, z', ..., z^(5) at a rest state with compensator values xi."""
    x0, x1, x2, x3 = xi
    th3, th4 = q[2], q[2] + q[3]
    t34, kap = math.tan(th3 - th4), 2 / 3 - 1 / 3
    e4, n4 = np.array([math.cos(th4), math.sin(th4)]), np.array([-math.sin(th4), math.cos(th4)])
    return np.array([cp4(q), [0.0, 0.0], x0 * e4, x1 * e4,
                     x2 * e4 - x0 ** 2 * t34 / kap * n4, x3 * e4 - 4 * x0 * x1 * t34 / kap * n4])


def test_off_trajectory_error_follows_designed_linear_dynamics(plan):
    """Fig. 7: base 5 cm off the plan's start; e(t) = z_d - z vs the designed error ODE."""
    q_off = Q0 + np.array([0.03, -0.04, 0.0, 0.0])
    law = DFLTracking(MODEL, plan)
    s, log = run(law, q_off)
    # Initial error and its derivatives: the robot is at rest and the compensator starts
    # at the plan's xi, so z^(j)(0) follows from ERRATA 8 (typed here independently).
    zd0 = plan.flat([0.0])[0]
    z0 = rest_flat_outputs(q_off, plan.xi_start)
    e0 = zd0[0] - z0[0]
    ts = np.array([t for t, _, _ in log])
    e = np.array([plan.flat([t])[0, 0] - cp4(x[:4]) for t, x, _ in log])
    worst, preds = 0.0, []
    for i in range(2):
        E0 = zd0[:6, i] - z0[:, i]
        pred = linear_error_prediction(E0, ts)
        preds.append(pred)
        worst = max(worst, np.abs(e[:, i] - pred).max())
        # The law's own error estimate agrees with the measured one.
        law_e = np.array([o.extras["z_error"][0, i] for t, _, o in log if t < T - 1e-9])
        np.testing.assert_allclose(law_e, e[:len(law_e), i], atol=1e-9)
    e_T = np.abs(e[-1]).max()
    print(f"\noff-trajectory: |e(0)| = {np.linalg.norm(e0) * 100:.1f} cm, max |e - e_linear| "
          f"= {worst:.1e} m, |e(T)| = {e_T:.1e} m, q error at T {goal_error(s[:4]):.1e}")
    for tt in (1, 2, 4, 6, 8):
        k = int(round(tt / H))
        print(f"   t = {tt} s: e = {np.round(e[k], 7).tolist()}, "
              f"predicted {np.round([p[k] for p in preds], 7).tolist()}")
    assert worst < 2e-5 + 1e-3 * np.linalg.norm(e0)
    assert e_T < 1e-3
    assert goal_error(s[:4]) < 1e-3


def test_after_T_the_law_holds_the_rest_state(plan):
    law = DFLTracking(MODEL, plan)
    s, log = run(law, Q0, t_end=T + 2.0)
    after = [(t, x, o) for t, x, o in log if t >= T]
    assert all(o.phase == "hold" and o.done for _, _, o in after)
    drift = max(goal_error(x[:4]) for _, x, _ in after)
    print(f"\nhold after T: max goal error over 2 s {drift:.1e}, "
          f"max effort {max(np.abs(o.effort).max() for _, _, o in after):.2e} N")
    assert drift < 2e-4
    np.testing.assert_allclose(after[0][2].reference_position, QD)


def test_invalid_measurements_give_zero_effort_and_a_note(plan):
    law = DFLTracking(MODEL, plan)
    for q, qd in [([1, 1, float("nan"), 0], [0] * 4), ([1, 1, 0], [0] * 3),
                  ([1, 1, 0, 0.3], [0, float("inf"), 0, 0]), (None, None)]:
        out = law.update(0.0, q, qd)
        np.testing.assert_array_equal(out.effort, 0.0)
        assert "invalid measurement" in out.note


def test_singular_c34_enters_a_defined_hold(plan):
    law = DFLTracking(MODEL, plan)
    law.update(0.0, Q0, np.zeros(4))
    out = law.update(H, [1.0, 1.0, 0.0, math.pi / 2 - 1e-3], [0.2, 0.0, 0.0, 0.0])
    assert out.phase == "singular_hold" and "c34" in out.note.lower()
    assert np.all(np.isfinite(out.effort))
    assert out.acceleration[0] < 0.0                      # brakes the base
    out = law.update(2 * H, Q0, np.zeros(4))
    assert out.phase == "singular_hold"                   # stays until reset()
    law.reset()
    assert law.update(0.0, Q0, np.zeros(4)).phase == "tracking"


def test_xi1_below_floor_is_reset_and_reported(plan):
    law = DFLTracking(MODEL, plan, xi1_floor=0.5)          # above the plan's 0.4 at t = 0
    out = law.update(0.0, Q0, np.zeros(4))
    assert "xi1 reset" in out.note and np.all(np.isfinite(out.effort))
    assert law.stats["xi1_resets"] == 1


def kick_at(t_kick, index, amount):
    def disturb(t, s):
        if abs(t - t_kick) < 0.5 * H:
            s = s.copy()
            s[index] += amount
        return s
    return disturb


def test_small_velocity_kick_is_absorbed(plan):
    """An impact on link 4 at t = 2 s (+0.05 rad/s): the law keeps tracking and recovers."""
    law = DFLTracking(MODEL, plan)
    s, log = run(law, Q0, disturb=kick_at(2.0, 7, 0.05))
    err = goal_error(s[:4])
    peak = np.max([np.abs(o.effort[:2]) for _, _, o in log], axis=0)
    print(f"\nkick 0.05 rad/s on q4 at 2 s: end error {err:.1e}, peak effort {peak}")
    assert all(o.phase == "tracking" and not o.note for t, _, o in log if t < T - 1e-9)
    assert err < 5e-3


def test_large_velocity_kick_is_handled_in_a_defined_way(plan):
    """+0.2 rad/s on link 4 at 5 s throws the flat outputs off the plan (and would drive
    xi1 and c34 toward 0): the law gives up (tracking lost) or resets xi1 or enters the
    singular hold, says so, and never outputs NaN."""
    law = DFLTracking(MODEL, plan)
    s, log = run(law, Q0, disturb=kick_at(5.0, 7, 0.2))
    notes = [o.note for _, _, o in log if o.note]
    print(f"\nkick 0.2 rad/s on q4 at 5 s: final phase {log[-1][2].phase}, "
          f"{len(notes)} notes, first: {notes[:1]}, stats {law.stats}")
    assert notes
    assert any("xi1 reset" in n or "singular" in n or "tracking lost" in n for n in notes)
    assert log[-1][2].phase in ("singular_hold", "tracking_lost", "hold")
    assert all(np.all(np.abs(o.effort[:2]) <= SPEC.effort_limit[:2]) for _, _, o in log)


def test_efforts_are_clipped_to_limits_and_said_so(plan):
    law = DFLTracking(MODEL, plan, effort_limit=(20.0, 20.0, 0.0, 0.0))
    s = np.r_[Q0, np.zeros(4)]
    clipped = False
    for k in range(8000):
        out = law.update(k * H, s[:4], s[4:])
        assert np.all(np.abs(out.effort[:2]) <= 20.0)
        clipped |= "clipped" in out.note
        if out.phase != "tracking":
            break
        s = held_step(s, out.effort[0], out.effort[1], H, 1)
    assert clipped


def test_jittered_tick_times_are_handled(plan):
    """Periods uniformly random in [0.9, 1.1] ms: the compensator is re-propagated over each
    actual interval (the held effort was computed for the nominal 1 ms, hence a looser bound)."""
    law = DFLTracking(MODEL, plan)
    periods = np.random.default_rng(3).uniform(0.9e-3, 1.1e-3, 20000).tolist()
    s, log = run(law, Q0, periods=periods)
    err = goal_error(s[:4])
    print(f"\njittered ticks: end error {err:.1e}, re-propagations {law.stats['repropagations']}")
    assert law.stats["repropagations"] > 1000
    assert err < 2e-3


MJCF_XYRR = """<mujoco><option gravity="0 0 0" timestep="0.001" integrator="{integrator}"/>
  <worldbody><body><joint name="x" type="slide" axis="1 0 0"/>
    <inertial pos="0 0 0" mass="1" diaginertia="1e-6 1e-6 1e-6"/>
    <body><joint name="y" type="slide" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1e-6 1e-6 1e-6"/>
      <body><joint name="q3" type="hinge" axis="0 0 1"/>
        <inertial pos="0.5 0 0" mass="1" diaginertia="0.125 0.125 0.25"/>
        <body pos="1 0 0"><joint name="q4" type="hinge" axis="0 0 1"/>
          <inertial pos="0.5 0 0" mass="1" diaginertia="{i4h!r} {i4h!r} {i4!r}"/>
  </body></body></body></body></worldbody></mujoco>"""


@pytest.mark.parametrize("mode,bound", [("tracking", 1e-4), ("open_loop", 1e-3)])
def test_on_a_mujoco_rk4_plant(plan, mode, bound):
    """An independent plant: MuJoCo's own dynamics, RK4 at 1 ms (the effort is held over
    each step). With MuJoCo's default semi-implicit Euler the same run ends ~1.6e-2 off
    (tracking) and ~1.5 rad off (open loop): the xyrr simulation needs integrator RK4.
    The open loop is that sensitive to everything: writing I4 = 0.083333333 instead of 1/12
    in the MJCF (a 4e-9 relative change) moves its end point by ~6e-3."""
    mujoco = pytest.importorskip("mujoco")
    mj = mujoco.MjModel.from_xml_string(MJCF_XYRR.format(integrator="RK4", i4=MODEL.I4,
                                                         i4h=MODEL.I4 / 2))
    data = mujoco.MjData(mj)
    data.qpos[:] = Q0
    law = DFLTracking(MODEL, plan, mode=mode)
    for k in range(int(round(T / H))):
        out = law.update(k * H, data.qpos.copy(), data.qvel.copy())
        data.qfrc_applied[:] = out.effort
        mujoco.mj_step(mj, data)
    err = goal_error(data.qpos)
    print(f"\nMuJoCo RK4 plant, {mode}: end error {err:.2e}")
    assert err < bound


def test_gains_are_validated_hurwitz():
    g = TrackingGains.from_poles(POLE)
    np.testing.assert_allclose(g.f[0], np.poly([-POLE] * 6)[1:][::-1])
    assert np.all(g.poles.real < 0)
    TrackingGains.from_poles([-1, -2, -3, -1 + 1j, -1 - 1j, -4])
    with pytest.raises(ValueError, match="Hurwitz"):
        TrackingGains.from_coefficients([1, 1, 1, 1, 1, 1])        # s^6+...+1 is not
    with pytest.raises(ValueError):
        TrackingGains.from_poles(-2.0)
    with pytest.raises(ValueError, match="conjugate"):
        TrackingGains.from_poles([-1, -2, -3, -1 + 1j, -1 - 2j, -4])


def test_from_spec_builds_a_working_law():
    law = DFLTracking.from_spec(SPEC, Q0, QD, T)
    out = law.update(0.0, Q0, np.zeros(4))
    assert out.phase == "tracking" and out.effort.shape == (4,)
    assert law.name == "dfl_tracking"


# Per-tick compute time is measured by bench/bench_laws.py, not asserted in a unit test.


def test_a_model_2_percent_off_loses_the_plan_and_the_law_gives_up_braking_the_base():
    # The controller believes masses and inertias 2 % higher than the plant's (MODEL):
    # its flat outputs are not the plant's, and the tracking error grows to 0.14 m.
    believed = XYRRModel.from_spec(
        SPEC.with_changes(link_mass=SPEC.link_mass * 1.02, link_inertia=SPEC.link_inertia * 1.02))
    plan_b = plan_rest_to_rest(believed, Q0, QD, T)
    law = DFLTracking(believed, plan_b, tracking_error_limit=0.05)
    _, log = run(law, Q0, t_end=5.0)
    phases = [o.phase for _, _, o in log]
    assert "tracking_lost" in phases, max(
        np.abs(o.extras["z_error"][0]).max() for _, _, o in log if "z_error" in o.extras)
    first = phases.index("tracking_lost")
    assert set(phases[:first]) == {"tracking"} and set(phases[first:]) == {"tracking_lost"}
    t_lost, _, out = log[first]
    assert 1.0 < t_lost < 5.0
    assert "tracking lost" in out.note and "dfl.tracking_error_limit" in out.note
    # the error the law saw just before was within the limit, the one it gave up at not
    before = log[first - 1][2].extras["z_error"][0]
    assert np.abs(before).max() <= 0.05
    for _, s, o in log[first + 1:]:                      # brakes the base where it is
        assert np.all(o.acceleration * s[4:6] <= 1e-12) and not o.done
    # with the limit off the same law keeps chasing the plan
    never = DFLTracking(believed, plan_b, tracking_error_limit=0.0)
    _, log = run(never, Q0, t_end=5.0)
    assert {o.phase for _, _, o in log} == {"tracking"}
