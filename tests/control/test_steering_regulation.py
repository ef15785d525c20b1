"""Iterative steering in closed loop: the paper's example (Figs. 9-14), at 1 kHz.

The plant is the independent closed-form full dynamics of tests/pr_plant.py (ERRATA.md),
the effort held for each 1 ms tick as the simulator does, RK4 on 1e-4 s substeps (checked
against solve_ivp below). The controller only has its own friction-free PRModel. Run with
``-s`` to see the phase times, iterations, errors and peak effort/acceleration.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pr_plant
from uam_control.laws.steering import steering_command as sc
from uam_control.models.pr_model import PRModel

from testing import steering
from uam_common.robot_spec import load_robot

Q0, GOAL = (1.0, -math.pi / 4), (0.0, math.pi / 4)      # Sect. VII-A
LIMIT = float(load_robot("pr").effort_limit[0])



def law_for(goal=GOAL, **kw):
    return steering(PRModel.from_spec(load_robot("pr"), friction=(0.0, 0.0)), goal,
                    effort_limit=LIMIT, **kw)


def summary(name, law, r, goal=GOAL):
    e1 = r.x[0] - goal[0]
    e2 = pr_plant.angle_error(r.x[1], goal[1])
    phases = ", ".join(f"{p.phase} {p.start:.2f}-{'' if p.end is None else f'{p.end:.2f}'}"
                       for p in law.phases)
    print(f"\n[{name}] done at {r.done_time} s; errors ({e1:.1e} m, {e2:.1e} rad), "
          f"velocities ({r.x[2]:.1e}, {r.x[3]:.1e}); iterations {len(law.iterations)}, "
          f"pulses {len(law.pulses)}; peak |tau| {r.peak_effort:.1f} N, peak |a| "
          f"{r.peak_acceleration:.1f} m/s^2\n  phases: {phases}")
    for it in law.iterations[:6]:
        print(f"  k={it.index} t={it.start_time:.3f} T={it.period:.3f} A={it.amplitude:.1f} "
              f"q2k={it.q2k:.4f} q2k'={it.q2k_dot:.2e} e={it.position_error:.2e} "
              f"q2'/q2k'={it.velocity_ratio:.3f}")


def assert_converged(law, r, goal=GOAL, tol=1e-3):
    assert r.nonfinite == 0 and r.over_limit == 0
    assert r.done_time is not None, f"not done; phases {r.phases}"
    assert abs(r.x[0] - goal[0]) < tol
    assert abs(pr_plant.angle_error(r.x[1], goal[1])) < tol
    assert abs(r.x[2]) < tol and abs(r.x[3]) < tol
    assert r.peak_effort <= LIMIT


def first_occurrences(phases):
    seen = []
    for p in phases:
        if p not in seen:
            seen.append(p)
    return seen


# --------------------------------------------------------------------------- the harness
def test_rk4_plant_with_held_effort_matches_solve_ivp():
    law = law_for()
    r = pr_plant.run(law, Q0, (0.0, 0.0), 8.0, friction=(0.02, 0.02), record_efforts=True)
    x = np.array([Q0[0], Q0[1], 0.0, 0.0])
    for tau in r.efforts[:-1]:   # the effort is constant within each 1 ms tick
        x = solve_ivp(pr_plant.rhs, (0.0, 1e-3), x, args=(tau, 0.02, 0.02), method="DOP853",
                      rtol=1e-12, atol=1e-13).y[:, -1]
    np.testing.assert_allclose(r.x, x, atol=1e-8)
    assert "transition" in r.phases and "contraction" in r.phases


# --------------------------------------------------------------------------- Figs. 9-11
def test_paper_example_alignment_transition_contraction_reaches_the_goal():
    law = law_for()
    r = pr_plant.run(law, Q0, (0.0, 0.0), 60.0, effort_limit=LIMIT, stop_after_done=5.0)
    summary("paper example, no friction", law, r)
    assert first_occurrences(r.phases) == ["alignment", "transition", "contraction", "hold"]
    assert_converged(law, r)
    assert r.done_time < 40.0
    assert "realignment" not in r.phases               # the PFL is exact here
    times = {p.phase: (p.start, p.end) for p in law.phases}
    assert times["alignment"][1] == pytest.approx(times["transition"][0])
    # the paper: q2' constant (a = 0) during the transition, q2 enters the region
    ph = law.phases[1]
    assert ph.phase == "transition" and ph.end - ph.start > 0.5
    first = law.iterations[0]
    assert first.start_time == pytest.approx(ph.end)
    assert 0.0 < first.q2k < GOAL[1] and first.q2k_dot > 0.0         # region I, q2' > 0
    assert first.q2k >= law.entry_margin * GOAL[1] - 1e-9               # ERRATA 4 margin
    # every iteration contracts: q2' by about eta2, the position error by about rho1
    for it in law.iterations[1:8]:
        assert it.velocity_ratio == pytest.approx(law.eta2, abs=0.05)
        assert 0.3 < it.position_ratio < 0.5
    # records for the experiments
    assert all(it.end_time is not None and it.period > 0 for it in law.iterations)
    # contraction efforts are far below the alignment's
    assert max(it.peak_acceleration for it in law.iterations) < 0.5 * r.peak_acceleration


def test_paper_example_reference_is_the_steering_plan_during_contraction():
    law = law_for()
    x = [Q0[0], Q0[1], 0.0, 0.0]
    worst_q1 = worst_q2 = 0.0
    for i in range(12000):
        out = law.update(i * 1e-3, np.array(x[:2]), np.array(x[2:]))
        if out.phase == "contraction" and out.iteration <= 2:
            worst_q1 = max(worst_q1, abs(out.reference_position[0] - x[0]))
            worst_q2 = max(worst_q2, abs(out.reference_position[1] - x[1]))
        assert np.all(np.isfinite(out.effort))
        x = pr_plant.rk4_hold(x, float(out.effort[0]), 1e-3, 2.5e-4)
    assert 0.0 < worst_q1 < 1e-3          # q1 follows A P2(t/T) (open loop, exact PFL)
    assert 0.0 < worst_q2 < 0.1           # the second-order passive plan is indicative


# --------------------------------------------------------------------------- Figs. 12-14
def test_paper_example_with_viscous_friction_in_the_plant_realigns_between_contractions():
    law = law_for()
    r = pr_plant.run(law, Q0, (0.0, 0.0), 90.0, friction=(0.02, 0.02), effort_limit=LIMIT,
                     stop_after_done=5.0)
    summary("paper example, b1 = b2 = 0.02 in the plant", law, r)
    assert first_occurrences(r.phases)[:3] == ["alignment", "transition", "contraction"]
    assert_converged(law, r)
    seq = [p.phase for p in law.phases]
    between = [i for i in range(1, len(seq) - 1)
               if seq[i] == "realignment" and seq[i - 1] == "contraction"
               and seq[i + 1] == "contraction"]
    assert between, seq
    transition = next(p for p in law.phases if p.phase == "transition")
    print(f"  transition ends at {transition.end:.2f} s (paper, with its gains: 18.3 s)")
    assert transition.end > transition.start


def test_errata5_slow_pd_gains_fail_with_friction_within_a_minute():
    """ERRATA 5 on the paper's scheme: ERRATA 2's amplitude verbatim (sin 2q2k at the
    start, entered with a larger margin) and a re-alignment whenever q1 drifted, waiting
    for the PD to settle. Slow PD (kp = kd = 4): not done within a minute; the same scheme
    with the default (fast) gains is done in about half a minute. (With the law's own
    refinements, projected state and deferred re-alignments, even kp = kd = 4 converges, in
    about 50 s: see the report.)"""
    paper = dict(amplitude_sine="start", entry_margin=0.5, realign_time_fraction=1e9)
    slow = law_for(kp=4.0, kd=4.0, realign_kp=4.0, realign_kd=4.0, **paper)
    r = pr_plant.run(slow, Q0, (0.0, 0.0), 60.0, friction=(0.02, 0.02), substep=2.5e-4)
    print(f"\n[slow PD kp = kd = 4, friction, paper's scheme] phases: {r.phases}; T_k: "
          f"{[round(it.period, 2) for it in slow.iterations[:6]]}")
    assert r.done_time is None and r.nonfinite == 0
    fast = law_for(**paper)
    r2 = pr_plant.run(fast, Q0, (0.0, 0.0), 60.0, friction=(0.02, 0.02), substep=2.5e-4,
                      stop_after_done=0.5)
    print(f"[default gains, same scheme] done at {r2.done_time} s; T_k: "
          f"{[round(it.period, 2) for it in fast.iterations[:6]]}")
    assert r2.done_time is not None and r2.done_time < 40.0
    assert slow.iterations[0].period > 3.0 * fast.iterations[0].period


def test_default_parameters_pass_the_errata3_conditions():
    law = law_for()
    assert (law.eta1, law.eta2) == (0.2, 0.5)
    assert sc.check_contraction_rates(law.eta1, law.eta2) == []
    assert law.acceleration_limit * (1 + 1) <= 0.8 * LIMIT + 1e-9


def test_paper_example_on_the_mujoco_simulator_engine():
    """The same law on the stack's own simulator (uam_sim SimEngine, 1 ms steps, effort
    held per step): an independent implementation of the plant."""
    from uam_sim.engine import SimEngine
    spec = load_robot("pr")
    engine = SimEngine(spec, physics_dt=1e-3, friction=(0.02, 0.02))
    engine.reset([Q0[0], Q0[1]], [0.0, 0.0])
    law = law_for()
    done = None
    for i in range(60000):
        out = law.update(i * 1e-3, engine.q.copy(), engine.qdot.copy())
        assert np.all(np.isfinite(out.effort)) and abs(out.effort[0]) <= LIMIT
        engine.set_command(out.effort)
        engine.step(1)
        if out.done and done is None:
            done = i * 1e-3
        if done is not None and i * 1e-3 - done > 2.0:
            break
    print(f"\n[MuJoCo engine, friction 0.02] done at {done} s; q {engine.q}, qdot {engine.qdot}")
    assert done is not None and done < 60.0
    assert abs(engine.q[0] - GOAL[0]) < 1e-3
    assert abs(pr_plant.angle_error(engine.q[1], GOAL[1])) < 1e-3
    assert np.all(np.abs(engine.qdot) < 1e-3)
