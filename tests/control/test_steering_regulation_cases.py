"""Iterative steering from other starts and goals, and its degenerate states.

Same closed loop as tests/test_steering_regulation.py (independent ERRATA plant, 1 kHz,
effort held per tick; RK4 on 2.5e-4 s substeps here to keep the file fast: the
paper-example test checks 1e-4 s against solve_ivp, and 2.5e-4 s differs from it by less
than 1e-9 on these smooth, held inputs, see test_coarser_substep_is_as_good below).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pr_plant
from uam_control.models.pr_model import PRModel

from testing import steering

P = math.pi
LIMIT = 100.0
SUB = 2.5e-4



CASES = {
    # name: (q0, qdot0, goal)
    "goal_in_II": ((1.0, -P / 4), (0.0, 0.0), (0.0, 3 * P / 4)),
    "goal_in_III": ((1.0, -P / 4), (0.0, 0.0), (0.0, -2.0)),
    "goal_in_IV": ((1.0, -P / 4), (0.0, 0.0), (0.0, -P / 4)),
    "q2_moving_away": ((0.0, 0.5), (0.0, -0.5), (0.0, P / 4)),
    "rest_with_q1_at_goal": ((0.0, -P / 4), (0.0, 0.0), (0.0, P / 4)),
    "just_past_the_goal_at_rest": ((0.0, P / 4 + 0.01), (0.0, 0.0), (0.0, P / 4)),
    "far_start_other_goal": ((5.0, 2.5), (0.0, 0.0), (-3.0, 0.3)),
    "spinning_fast": ((0.0, 0.3), (0.0, 3.0), (0.0, P / 4)),
    "several_turns_away": ((0.0, P / 4 + 4 * P), (0.0, 0.2), (0.0, P / 4)),
    "rest_on_q2_eq_pi_over_2": ((0.0, P / 2), (0.0, 0.0), (0.0, 1.0)),
    "rest_near_q2_eq_0": ((0.0, 0.02), (0.0, 0.0), (0.0, 1.0)),
    "goal_close_to_pi_over_2": ((1.0, -P / 4), (0.0, 0.0), (0.0, P / 2 - 0.1)),
}
FRICTION_CASES = ("goal_in_II", "goal_in_IV", "q2_moving_away", "rest_with_q1_at_goal",
                  "far_start_other_goal")


def run_case(name, friction=(0.0, 0.0), duration=150.0, **kw):
    q0, qd0, goal = CASES[name]
    law = steering(PRModel(), goal, effort_limit=LIMIT, q1_limits=(-10.0, 10.0), **kw)
    r = pr_plant.run(law, q0, qd0, duration, friction=friction, substep=SUB,
                     effort_limit=LIMIT, stop_after_done=3.0)
    return law, r, goal


def check(law, r, goal, name):
    e = (r.x[0] - goal[0], pr_plant.angle_error(r.x[1], goal[1]))
    print(f"\n[{name}] done at {r.done_time}; err ({e[0]:.1e}, {e[1]:.1e}); iterations "
          f"{len(law.iterations)}, pulses {len(law.pulses)}; peak |tau| {r.peak_effort:.1f} N, "
          f"|a| {r.peak_acceleration:.1f}; phases "
          + " ".join(f"{p.phase[:5]}@{p.start:.1f}" for p in law.phases))
    assert r.nonfinite == 0 and r.over_limit == 0
    assert r.done_time is not None, r.phases
    assert abs(e[0]) < 1e-3 and abs(e[1]) < 1e-3
    assert abs(r.x[2]) < 1e-3 and abs(r.x[3]) < 1e-3
    assert r.peak_acceleration <= law.acceleration_limit + 1e-9


@pytest.mark.parametrize("name", sorted(CASES))
def test_converges_from_other_starts_and_goals(name):
    law, r, goal = run_case(name)
    check(law, r, goal, name)


@pytest.mark.parametrize("name", FRICTION_CASES)
def test_converges_with_viscous_friction_in_the_plant(name):
    law, r, goal = run_case(name, friction=(0.02, 0.02))
    check(law, r, goal, name + " + friction")


def test_start_at_rest_on_the_goal_holds_at_once():
    law = steering(PRModel(), (0.3, 1.0))
    out = law.update(0.0, np.array([0.3, 1.0 + 2 * P]), np.zeros(2))   # q2 modulo 2 pi
    assert out.phase == "hold" and out.done and np.all(out.effort == 0.0)
    assert law.iterations == [] and law.pulses == []


def test_q2_at_rest_on_the_prism_axis_is_reported_uncontrollable_and_q1_held():
    law = steering(PRModel(), (0.0, 1.0))
    x = [0.2, 0.0, 0.0, 0.0]
    for i in range(3000):
        out = law.update(i * 1e-3, np.array(x[:2]), np.array(x[2:]))
        assert np.all(np.isfinite(out.effort)) and abs(out.effort[0]) <= 100.0
        x = pr_plant.rk4_hold(x, float(out.effort[0]), 1e-3, 1e-3)
    assert "uncontrollable" in out.note and not out.done
    assert abs(x[0]) < 1e-3 and x[1] == 0.0          # q1 brought to q1d, q2 cannot move


def test_degenerate_inputs_give_zero_effort_and_a_note_never_nan():
    law = steering(PRModel(), (0.0, P / 4))
    for q, qd in [((np.nan, 0.0), (0.0, 0.0)), ((0.0, np.inf), (0.0, 0.0)), ((0.0,), (0.0,)),
                  (None, None)]:
        out = law.update(0.0, q, qd)
        assert np.all(out.effort == 0.0) and "invalid state" in out.note
    out = law.update(1.0, np.array([1.0, 0.0]), np.zeros(2))
    assert np.all(np.isfinite(out.effort)) and out.phase == "alignment"
    out = law.update(0.5, np.array([1.0, 0.0]), np.zeros(2))             # time went back
    assert "restarted" in out.note and np.all(np.isfinite(out.effort))


def test_goal_on_a_quadrant_boundary_is_moved_inside_and_reached():
    law = steering(PRModel(), (0.0, P / 2))
    assert "quadrant boundary" in law.goal_note and law.q2d == pytest.approx(P / 2 - 0.02)
    law0 = steering(PRModel(), (0.0, 0.0))
    assert "along the prism" in law0.goal_note and law0.q2d == pytest.approx(0.02)
    r = pr_plant.run(law, (1.0, -P / 4), (0.0, 0.0), 120.0, substep=SUB, stop_after_done=1.0)
    assert r.done_time is not None
    assert abs(pr_plant.angle_error(r.x[1], law.q2d)) < 1e-3
    assert any("quadrant boundary" in n for n in r.notes)


def test_effort_is_clipped_to_the_limit_when_the_model_asks_for_more():
    # 3 rad/s of passive velocity: the centrifugal term alone, m2 d2 q2'^2 = 4.5 N
    law = steering(PRModel(), (0.0, P / 4), effort_limit=3.0)
    r = pr_plant.run(law, (0.0, 0.3), (0.0, 3.0), 2.0, substep=SUB, effort_limit=3.0)
    assert r.over_limit == 0 and r.nonfinite == 0 and r.peak_effort == pytest.approx(3.0)
    assert any("effort saturated" in n for n in r.notes) and law.saturated_ticks > 0


def test_invalid_parameters_are_rejected_naming_them():
    for kw, name in [(dict(eta1=0.45), "eta1"), (dict(eta2=0.3), "eta2"),
                     (dict(kp=-1.0), "kp"), (dict(entry_margin=1.5), "entry_margin"),
                     (dict(amplitude_sine="mid"), "amplitude_sine"),
                     (dict(effort_limit=0.0), "effort_limit")]:
        with pytest.raises(ValueError, match=name):
            steering(PRModel(), (0.0, P / 4), **kw)
    with pytest.raises(ValueError, match="goal"):
        steering(PRModel(), (0.0, np.nan))


def test_coarser_substep_is_as_good():
    q0, qd0, goal = CASES["rest_with_q1_at_goal"]
    finals = []
    for sub in (1e-4, SUB):
        law = steering(PRModel(), goal)
        finals.append(pr_plant.run(law, q0, qd0, 6.0, substep=sub).x)
    np.testing.assert_allclose(finals[0], finals[1], atol=1e-9)
