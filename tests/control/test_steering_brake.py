"""The last maneuvers of iterative steering with noisy sensors: the brake and the coast.

Truth for the brake: the reduced passive dynamics ``q2'' = sin(q2) q1'' / k2`` (ERRATA,
"P_a R_u robot") integrated with ``solve_ivp`` under the command (20) the brake plans,
not the second-order formula it was sized with. Truth for the coast: a passive joint
moving at constant velocity, sampled with noise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_control.laws.steering import steering_command as sc
from uam_control.laws.steering.contraction import ContractionPlanner
from uam_control.laws.steering.goal import SteeringGoal
from uam_control.laws.steering.measurement import PassiveMeasurement
from uam_control.laws.steering.tuning import SteeringTuning

K2 = 2.5                      # the paper's robot, m
Q2D = math.pi / 4
TOLERANCE = 1e-4


def planner():
    goal = SteeringGoal.from_goal((0.0, Q2D), SteeringTuning().boundary_margin)
    return ContractionPlanner(goal, 0.2, 0.5, TOLERANCE, 2e-5, SteeringTuning(),
                              acceleration_limit=40.0, q1_limits=(-10.0, 10.0)), goal


def passive_after(plan, q2, w):
    """(q2, q2') at the end of the command, from the reduced dynamics."""
    def rhs(t, y):
        return (y[1], math.sin(y[0]) * sc.steering_acceleration(t, plan.period,
                                                                  plan.amplitude) / K2)
    sol = solve_ivp(rhs, (0.0, plan.period), (q2, w), rtol=1e-11, atol=1e-14)
    return sol.y[0, -1], sol.y[1, -1]


@pytest.mark.parametrize("error,velocity", [(5e-5, 6.5e-5), (-2e-5, 9e-5), (8e-5, 3e-5)])
def test_the_brake_stops_a_residual_passive_velocity_within_the_position_tolerance(
        error, velocity):
    p, goal = planner()
    q2 = Q2D - error                          # error < 0: just past the goal
    phi, v = goal.frame(q2, velocity)
    plan, why_not = p.brake(phi, v, q2, K2, SteeringTuning().pulse_period)
    assert plan is not None, why_not
    q2_end, w_end = passive_after(plan, q2, velocity)
    assert abs(w_end) < 0.05 * velocity
    assert abs(q2_end - Q2D) < TOLERANCE


def test_the_brake_refuses_a_passive_joint_moving_away_from_the_goal():
    p, goal = planner()
    phi, v = goal.frame(Q2D - 5e-5, -6e-5)
    plan, why_not = p.brake(phi, v, Q2D - 5e-5, K2, 1.5)
    assert plan is None and "moves away" in why_not


def test_the_coast_locates_a_constant_velocity_passive_joint_far_better_than_one_sample():
    rng = np.random.default_rng(3)
    noise, e0, w = 1e-4, -1e-4, 2e-4
    m = PassiveMeasurement(10.0, 0.15, Q2D, "end of iteration")
    for k in range(151):
        t = 10.0 + k * 1e-3
        averaged = m.add(t, Q2D + e0 + w * (t - 10.0) + noise * rng.standard_normal(),
                         w + noise * rng.standard_normal())
    assert averaged is not None and m.samples == 151
    p2, pw = averaged
    assert abs(pw - w) < noise / 5
    assert abs(p2 - (Q2D + e0 + w * 0.15)) < noise / 5
