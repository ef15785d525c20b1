"""P_a R_u goals on a quadrant boundary: steering to a via point, then a prism motion that
drags q2 onto the goal (laws/steering/boundary_approach.py, docs/laws.md).

Truth: the closed-loop runs use the independent plant of tests/pr_plant.py (full
dynamics from ERRATA.md, RK4); the plan's reduced-model shooting is checked against
solve_ivp of the full dynamics under the PFL, and the via point against the first-order
invariant ``ln|tan(q2/2)| - q1/k2``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pr_plant
from testing import steering
from uam_control.laws.steering.boundary_approach import (BoundaryApproachSteering,
                                                         plan_boundary_approach)
from uam_control.laws.steering.settings import SteeringSettings
from uam_control.models.pr_model import PRModel

P = math.pi
TOL, VTOL = 1e-4, 2e-5       # the law's own tolerances (steering.* defaults)


def plan(goal, limits=(-10.0, 10.0)):
    return plan_boundary_approach(PRModel(), goal, boundary_margin=0.02, tolerance=TOL,
                                  velocity_tolerance=VTOL, q1_limits=limits)


def full_dynamics_drag(p):
    """q2, q2' after the plan's quintic, integrated on the full dynamics (PFL force)."""
    model = PRModel()
    x = [p.q1_via, p.q2_via, 0.0, 0.0]
    for start, end, T in p.segments(p.q1_via):
        d = end - start

        def rhs(t, x, d=d, T=T):
            q1, q2, v1, w = x
            tau = t / T
            a = 60.0 * d * tau * (1 - tau) * (1 - 2 * tau) / (T * T)
            return [v1, w, *pr_plant.accelerations(q2, v1, w, model.pfl_force(q2, v1, w, a))]

        x = solve_ivp(rhs, (0.0, T), x, rtol=1e-11, atol=1e-13).y[:, -1]
    return x


@pytest.mark.parametrize("goal", [(0.5, P / 2), (0.0, -P / 2), (-3.0, 3 * P / 2),
                                  (1.0, P / 2 - 0.01)])
def test_the_via_point_drags_onto_the_goal_on_the_full_dynamics(goal):
    p = plan(goal)
    assert p is not None and "quadrant boundary" in p.note
    assert abs(math.cos(p.q2_via)) == pytest.approx(math.sin(0.25), abs=1e-12)
    # The via point is on the goal's drag curve (first order: up to the second order).
    k2 = PRModel().k2
    invariant = [math.log(abs(math.tan(q2 / 2))) - q1 / k2
                 for q1, q2 in ((p.q1_via, p.q2_via), (goal[0], goal[1]))]
    assert invariant[0] == pytest.approx(invariant[1], abs=0.05)
    assert p.overshoot * (goal[0] - p.q1_via) > 0.0      # past q1d, then back
    q1, q2, v1, w = full_dynamics_drag(p)
    assert q1 == pytest.approx(goal[0], abs=1e-9) and abs(v1) < 1e-9
    assert abs(q2 - goal[1]) < 1e-6
    assert abs(w) < 0.1 * VTOL


def test_a_goal_off_the_boundaries_needs_no_approach():
    assert plan((0.0, P / 4)) is None
    assert plan((3.0, -2.0)) is None
    assert plan((0.0, P / 2 - 0.09)) is None and plan((0.0, P / 2 - 0.07)) is not None


def test_a_goal_on_the_prism_line_is_refused_saying_why():
    with pytest.raises(ValueError, match="goal: .*link along the prism.*at rest"):
        plan((-5.0, 0.0))
    with pytest.raises(ValueError, match="goal: .*link along the prism"):
        plan((2.0, P + 0.005))


def test_a_via_point_outside_the_prism_range_is_refused_naming_the_range():
    # The motion spans about q1d -0.66 m .. +0.52 m, from either side of pi/2.
    with pytest.raises(ValueError, match=r"goal: .*outside the prism range \[-10, 10\]"):
        plan((9.8, P / 2))
    assert plan((9.2, P / 2)) is not None and plan((-9.2, P / 2)) is not None


def approach_law(goal):
    p = plan(goal)
    s = SteeringSettings(adapt_k2=False)
    return BoundaryApproachSteering(PRModel(), goal, p, s, effort_limit=100.0,
                                    control_period=1e-3, q1_limits=(-10.0, 10.0))


@pytest.mark.parametrize("start, goal", [
    ((0.0, P / 2), (0.5, P / 2)),          # the example: only q1 moves
    ((1.0, -P / 4), (0.0, P / 2)),         # the paper's start, a boundary goal
    # 0.064 rad from pi/2: plain steering did not reach it in 300 s (a bench pair)
    ((1.9966260081971061, 2.309047840551907), (-4.9593554467535395, 1.6347950747275029)),
])
def test_a_boundary_goal_is_reached_within_the_tolerances_on_the_independent_plant(
        start, goal):
    law = approach_law(goal)
    r = pr_plant.run(law, start, (0.0, 0.0), 150.0, substep=2.5e-4, effort_limit=100.0,
                     stop_after_done=2.0)
    assert r.nonfinite == 0 and r.over_limit == 0
    assert r.done_time is not None, r.phases
    assert "approach" in r.phases and r.phases[-1] == "hold"
    assert abs(r.x[0] - goal[0]) < 1e-4
    assert abs(pr_plant.angle_error(r.x[1], goal[1])) < 1e-4
    assert abs(r.x[2]) < 1e-4 and abs(r.x[3]) < 1e-4
    # Plain steering stops at the moved goal, 0.02 rad away (what the issue saw).
    plain = steering(PRModel(), goal)
    if abs(math.cos(goal[1])) < math.sin(0.02):
        assert abs(plain.q2d - goal[1]) == pytest.approx(0.02)


def test_the_law_says_what_it_does_and_survives_bad_states():
    law = approach_law((0.5, P / 2))
    out = law.update(0.0, np.array([0.0, P / 2]), np.zeros(2))
    assert np.all(np.isfinite(out.effort))
    law._stage, law._t0 = "approach", 0.0
    out = law.update(0.1, np.array([np.nan, 0.0]), np.zeros(2))
    assert np.all(out.effort == 0.0) and "invalid state" in out.note
