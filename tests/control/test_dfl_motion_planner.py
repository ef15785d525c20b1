"""The effort-aware DFL planner (laws/dfl/motion_planner.py): the plan a /track or DFL
/regulate goal gets, within the robot's limits, or a refusal naming the shortest
duration that fits.

Truth: every plan returned is re-checked here on its own grid by the independent checks
of :func:`plan_rest_to_rest` (regularity with its margins, effort and position limits) with
the compensator values the plan chose, and the "shortest" claims are checked by planning
just below them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.laws.dfl.motion_planner import plan_motion, shortest_shapes
from uam_control.laws.dfl.plan_construction import plan_rest_to_rest
from uam_control.laws.dfl.plan_error import PlanError
from uam_control.laws.law_request import LawError
from uam_control.models.xyrr_model import XYRRModel
from uam_control.supervisor.goal_validation import validate_goal

SPEC = load_robot("xyrr")
MODEL = XYRRModel.from_spec(SPEC)
LIMITS = dict(position_min=SPEC.position_min, position_max=SPEC.position_max)
PAPER_XI = ((0.4, 0.0, 0.0, 0.0), (0.2, 0.0, 0.0, 0.0))
START = np.array([1.0, 1.0, 0.0, math.pi / 8])
PAPER_GOAL = np.array([1.0, 2.0, 0.0, math.pi / 4])
TRANSLATION = np.array([3.0, 1.0, 0.0, math.pi / 8])     # the base 2 m along x
DEFAULTS = {"position_tolerance": 1e-3, "velocity_tolerance": 1e-3, "timeout": 100.0,
            "timeout_margin": 10.0, "regulate_duration": 10.0,
            "compensator_start": list(PAPER_XI[0]), "compensator_end": list(PAPER_XI[1])}


def plan(goal, T, **kw):
    return plan_motion(MODEL, START, goal, T, defaults=PAPER_XI, **LIMITS, **kw)


def recheck(p, goal):
    """The plan again, from its own end values, by the plain planner and its checks."""
    again = plan_rest_to_rest(MODEL, START, goal, p.duration, p.xi_start, p.xi_goal,
                              shape_terms=p.shape_terms, **LIMITS)
    assert max(again.report.peak_effort) <= SPEC.effort_limit[0]
    return again


def test_the_paper_example_keeps_the_paper_compensator_values():
    p = plan(PAPER_GOAL, 10.0)
    assert tuple(p.xi_start) == PAPER_XI[0] and tuple(p.xi_goal) == PAPER_XI[1]
    assert not p.report.search


def test_a_2_m_translation_in_5_s_refused_with_the_paper_values_now_fits():
    # Issue 14: "joint 0 needs -825 N, limit 400 N" with xi1 = 0.4 -> 0.2.
    with pytest.raises(PlanError, match="effort_limit"):
        plan_rest_to_rest(MODEL, START, TRANSLATION, 5.0, *PAPER_XI, **LIMITS)
    p = plan(TRANSLATION, 5.0)
    assert p.duration == 5.0 and p.report.search
    again = recheck(p, TRANSLATION)
    assert max(again.report.peak_effort) == pytest.approx(max(p.report.peak_effort), rel=1e-3)
    # the least peak effort of the candidates it accepted
    assert max(p.report.peak_effort) <= min(c.peak_effort for c in p.report.search) * 1.01


def test_nothing_fits_in_t_refuses_naming_a_shortest_t_that_does_fit():
    with pytest.raises(PlanError) as refused:
        plan(TRANSLATION, 2.0)
    assert refused.value.parameter == "duration"
    text = str(refused.value)
    shortest = float(text.split("the shortest found is T = ")[1].split(" s")[0])
    assert 2.0 < shortest < 8.0
    recheck(plan(TRANSLATION, shortest * 1.001), TRANSLATION)


def test_duration_0_is_the_fastest_found_and_nothing_fits_much_faster():
    p = plan(PAPER_GOAL, 0.0)
    recheck(p, PAPER_GOAL)
    assert p.duration < 10.0
    with pytest.raises(PlanError):
        plan(PAPER_GOAL, p.duration / 1.5)   # the search's grid: well below it, nothing


def test_a_track_goal_sent_with_duration_0_gets_the_planned_duration():
    g = validate_goal(SPEC, SPEC, "track", [], list(PAPER_GOAL), position_tolerance=0.0,
                      velocity_tolerance=0.0, timeout=0.0, defaults=DEFAULTS, now=0.0,
                      duration=0.0, q_now=START)
    assert 0.0 < g.duration < 10.0
    assert g.timeout == pytest.approx(g.duration + DEFAULTS["timeout_margin"])


def test_a_track_goal_nothing_fits_in_is_refused_before_it_starts_naming_the_shortest():
    with pytest.raises(LawError) as refused:
        validate_goal(SPEC, SPEC, "track", [], list(TRANSLATION), position_tolerance=0.0,
                      velocity_tolerance=0.0, timeout=0.0, defaults=DEFAULTS, now=0.0,
                      duration=2.0, q_now=START)
    assert refused.value.field == "duration" and "shortest found" in str(refused.value)


def test_a_dfl_regulate_goal_gets_a_longer_motion_when_the_default_does_not_fit():
    fast = dict(DEFAULTS, regulate_duration=2.0)
    g = validate_goal(SPEC, SPEC, "regulate", [], list(TRANSLATION), position_tolerance=0.0,
                      velocity_tolerance=0.0, timeout=0.0, defaults=fast, now=0.0,
                      q_now=START)
    assert g.duration > 2.0
    recheck(plan(TRANSLATION, g.duration), TRANSLATION)


def test_bad_durations_are_refused_naming_the_field():
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(PlanError, match="duration"):
            plan(PAPER_GOAL, bad)


def test_a_time_scaled_shape_has_its_efforts_scaled_by_1_over_t_squared_and_its_margins_kept():
    # sigma = xi1 T^2 fixed: the same path at another speed (motion_planner's docstring).
    sigma = (40.0, 20.0)
    at = {T: plan_rest_to_rest(MODEL, START, TRANSLATION, T, (sigma[0] / T ** 2, 0, 0, 0),
                               (sigma[1] / T ** 2, 0, 0, 0), effort_limit=False, samples=4001,
                               **LIMITS)
          for T in (5.0, 10.0, 20.0)}
    for T in (5.0, 20.0):
        ratio = np.array(at[T].report.peak_effort) / np.array(at[10.0].report.peak_effort)
        assert ratio == pytest.approx([(10.0 / T) ** 2] * 2, rel=1e-6)
        assert at[T].report.min_c34 == pytest.approx(at[10.0].report.min_c34, rel=1e-9)
        assert at[T].report.x_range == pytest.approx(at[10.0].report.x_range, rel=1e-9)


def test_shape_terms_change_the_path_and_no_boundary_condition():
    terms = np.array([[0.3, -0.2], [-0.1, 0.4]])
    plain = plan_rest_to_rest(MODEL, START, PAPER_GOAL, 10.0, *PAPER_XI, **LIMITS)
    shaped = plan_rest_to_rest(MODEL, START, PAPER_GOAL, 10.0, *PAPER_XI, shape_terms=terms,
                               **LIMITS)
    ends = [0.0, 10.0]
    assert shaped.flat(ends)[:, :6] == pytest.approx(plain.flat(ends)[:, :6], abs=1e-9)
    middle = shaped.flat([5.0])[0, 0] - plain.flat([5.0])[0, 0]
    assert middle == pytest.approx(terms[:, 0], abs=1e-12)     # b_0 = 1, b_1 = 0 mid-motion
    assert shaped.report.end_error_goal < 1e-9 and shaped.report.end_error_start < 1e-9


def test_the_optimized_shape_terms_shorten_the_shortest_motion_and_it_fits_just_there():
    shapes = shortest_shapes(MODEL, START, TRANSLATION, **LIMITS)
    best, plain = shapes[0], min(s.shortest for s in shapes if s.terms is None)
    assert best.terms is not None and best.shortest < 0.9 * plain
    with pytest.raises(PlanError) as refused:
        plan(TRANSLATION, 0.5 * best.shortest)
    shortest = refused.value.shortest
    assert best.shortest <= shortest <= 1.02 * best.shortest
    fits = recheck(plan(TRANSLATION, shortest), TRANSLATION)
    assert fits.shape_terms is not None
    # feasibility is monotone in T for a shape: the same shape a little faster is refused
    T = 0.97 * best.shortest
    with pytest.raises(PlanError, match="effort_limit"):
        plan_rest_to_rest(MODEL, START, TRANSLATION, T, best.sigma_start / T ** 2,
                          best.sigma_goal / T ** 2, shape_terms=best.terms, **LIMITS)


def test_given_compensator_values_get_a_searched_duration_0_and_a_named_shortest():
    p = plan(TRANSLATION, 0.0, xi_start=PAPER_XI[0], xi_goal=PAPER_XI[1])
    assert tuple(p.xi_start) == PAPER_XI[0] and tuple(p.xi_goal) == PAPER_XI[1]
    recheck(p, TRANSLATION)
    with pytest.raises(PlanError) as refused:
        plan(TRANSLATION, 2.0, xi_start=PAPER_XI[0], xi_goal=PAPER_XI[1])
    assert refused.value.parameter == "duration" and refused.value.shortest > 2.0
    fits = plan(TRANSLATION, refused.value.shortest, xi_start=PAPER_XI[0],
                xi_goal=PAPER_XI[1])
    assert tuple(fits.xi_start) == PAPER_XI[0]


def test_without_an_effort_limit_duration_0_is_refused_naming_the_duration():
    for limit in ((0.0, 0.0, 0.0, 0.0), (math.inf, math.inf, 0.0, 0.0)):
        with pytest.raises(PlanError, match="effort limit") as refused:
            plan(TRANSLATION, 0.0, effort_limit=limit)
        assert refused.value.parameter == "duration"
    with pytest.raises(PlanError) as refused:
        plan_motion(MODEL, [math.nan, 0, 0, 0], TRANSLATION, 0.0, defaults=PAPER_XI, **LIMITS)
    assert refused.value.parameter == "q_start"
