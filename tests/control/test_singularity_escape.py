"""A /regulate goal of the (XY)_a(RR)_u robot from a start where link 4 is orthogonal to
link 3 (cos q4 = 0, where no DFL motion starts): a base motion out of it first, then the
DFL motion (laws/dfl/singularity_escape.py); a /track goal from there is refused.

Truth: the prediction of where the base motion leaves the links is checked against the
full 4-joint dynamics integrated by scipy's solve_ivp under the law's own efforts, and
the whole goal is run on the MuJoCo plant offline.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from uam_common.robot_spec import load_robot
from uam_control.laws.dfl.plan_checks import C34_MIN
from uam_control.laws.dfl.plan_error import PlanError
from uam_control.laws.dfl.singularity_escape import (ESCAPE_C34, SingularityEscape,
                                                     needs_escape, plan_escape)
from uam_control.laws.dfl.tracking import TrackingGains
from uam_control.laws.dfl.tracking_law import DFLTracking
from uam_control.laws.law_request import LawError
from uam_control.models.xyrr_model import XYRRModel
from uam_control.supervisor.goal_validation import validate_goal

SPEC = load_robot("xyrr")
MODEL = XYRRModel.from_spec(SPEC)
LIMITS = dict(position_min=SPEC.position_min, position_max=SPEC.position_max)
SINGULAR = np.array([1.0, 1.0, 0.3, math.pi / 2])
GOAL = np.array([1.0, 2.0, 0.0, math.pi / 4])
DEFAULTS = {"position_tolerance": 1e-3, "velocity_tolerance": 1e-3, "timeout": 100.0,
            "timeout_margin": 10.0, "regulate_duration": 10.0,
            "compensator_start": [0.4, 0, 0, 0], "compensator_end": [0.2, 0, 0, 0]}


def goal(kind, start, target, **kw):
    return validate_goal(SPEC, SPEC, kind, [], list(target), position_tolerance=0.0,
                         velocity_tolerance=0.0, timeout=0.0, defaults=DEFAULTS, now=0.0,
                         q_now=np.asarray(start, dtype=float), qdot_now=np.zeros(4), **kw)


def test_an_escape_is_needed_on_the_singularity_or_across_it_and_not_elsewhere():
    assert needs_escape(SINGULAR, GOAL)
    assert needs_escape([0, 0, 0, -math.pi / 2 + 0.01], GOAL)
    assert needs_escape([0, 0, 0, 0.2], [1, 1, 0, 2.5])        # goal across it
    assert not needs_escape([0, 0, 0, 0.2], GOAL)
    assert not needs_escape([0, 0, 0, 2.5], [1, 1, 0, 3.0])    # both beyond it: one side


def run_law(law, x, until, h=1e-3):
    """The plant M(q) q'' + h(q, q') = tau under ``law``, its effort held for 1 ms
    (solve_ivp), from the state ``x`` (8,) to ``until`` s; returns the state."""
    for k in range(int(round(until / h))):
        tau = law.update(k * h, x[:4], x[4:]).effort
        assert tau[2] == 0.0 and tau[3] == 0.0        # the links stay passive
        sol = solve_ivp(lambda _, s: np.concatenate([s[4:], MODEL.acceleration(
            s[:4], s[4:], tau)]), (0.0, h), x, rtol=1e-10, atol=1e-12)
        x = sol.y[:, -1]
    return x


def escape_law(q, qdot):
    escape = plan_escape(MODEL, q, qdot, GOAL, 10.0, **LIMITS)
    dfl = DFLTracking(MODEL, escape.plan, TrackingGains.from_poles(10.0),
                      start_time=escape.duration)
    return escape, SingularityEscape(MODEL, escape, dfl, start_time=0.0,
                                     effort_limit=SPEC.effort_limit)


@pytest.mark.parametrize("qdot", [np.zeros(4), np.array([0.3, -0.2, 0.1, 0.05])],
                         ids=["from rest", "base and links moving"])
def test_the_predicted_end_of_the_base_motion_is_the_full_dynamics_under_the_law(qdot):
    escape, law = escape_law(SINGULAR, qdot)
    assert abs(math.cos(SINGULAR[3])) < C34_MIN <= ESCAPE_C34 <= abs(math.cos(escape.end_q[3]))
    x = run_law(law, np.concatenate([SINGULAR, qdot]), escape.duration)
    assert x[:2] == pytest.approx(escape.base_end, abs=2e-3)
    assert x[2:4] == pytest.approx(escape.end_q[2:], abs=2e-3)
    assert x[6:] == pytest.approx(escape.end_qdot[2:], abs=5e-3)
    # and the DFL plan starts where the prediction ends
    assert escape.plan.q_start == pytest.approx(escape.end_q, abs=1e-9)
    assert law.plan is escape.plan and law.plan_start_time == escape.duration


def test_the_controller_builds_the_escape_the_supervisor_checked():
    from uam_control.laws.law_request import LawRequest
    from uam_control.laws.registry import make_law
    from uam_control.laws.settings import LawSettings
    g = goal("regulate", SINGULAR, GOAL)
    law = make_law(SPEC, SPEC, LawRequest("dfl_tracking", tuple(GOAL), g.duration), 0.0,
                   SINGULAR, np.zeros(4), LawSettings(), 1e-3)
    assert isinstance(law, SingularityEscape)
    assert law.plan.duration == g.duration


def test_a_goal_sent_during_the_base_motion_is_accepted_from_where_the_robot_is():
    # 0.45 s into the escape the base moves and cos q4 is still near 0: the plan from the
    # moving state may find no margin, and the escape starts again from there.
    _, law = escape_law(SINGULAR, np.zeros(4))
    x = run_law(law, np.concatenate([SINGULAR, np.zeros(4)]), 0.45)
    assert np.abs(x[4:6]).max() > 0.05
    g = validate_goal(SPEC, SPEC, "regulate", [], list(GOAL), position_tolerance=0.0,
                      velocity_tolerance=0.0, timeout=0.0, defaults=DEFAULTS, now=0.0,
                      q_now=x[:4], qdot_now=x[4:])
    assert g.duration > 0.0


def test_a_regulate_goal_from_the_singularity_is_accepted_and_a_track_goal_refused():
    g = goal("regulate", SINGULAR, GOAL)
    assert g.duration >= 10.0
    with pytest.raises(LawError) as refused:
        goal("track", SINGULAR, GOAL, duration=10.0)
    assert refused.value.field == "q_start" and "/regulate" in str(refused.value)


def test_a_goal_on_the_singularity_itself_is_refused_naming_the_goal():
    with pytest.raises(PlanError) as refused:
        plan_escape(MODEL, SINGULAR, np.zeros(4), [1.0, 2.0, 0.0, math.pi / 2], 10.0,
                    **LIMITS)
    assert refused.value.parameter == "q_goal"
    with pytest.raises(LawError):
        goal("regulate", SINGULAR, [1.0, 2.0, 0.0, math.pi / 2])


def test_a_goal_across_the_singularity_no_base_motion_reaches_is_refused_with_the_reason():
    with pytest.raises(LawError) as refused:
        goal("regulate", [0.0, 0.0, 0.0, 0.2], [1.0, 1.0, 0.5, 2.5])
    assert refused.value.field == "q_start" and "base motions tried" in str(refused.value)
    with pytest.raises(LawError) as refused:
        goal("track", [0.0, 0.0, 0.0, 0.2], [1.0, 1.0, 0.5, 2.5], duration=10.0)
    assert refused.value.field == "positions" and "other side" in str(refused.value)


@pytest.mark.slow
def test_the_regulate_goal_from_the_singularity_reaches_the_goal_on_the_mujoco_plant():
    from uam_experiments.experiment_config import experiment_from_document
    from uam_experiments.offline_runner import run_offline
    doc = {"experiment": {
        "name": "xyrr_escape", "robot": "xyrr", "mode": "lockstep", "duration": 40.0,
        "figures": "xyrr",
        "start": {"position": SINGULAR.tolist()},
        "goal": {"action": "regulate", "positions": GOAL.tolist()}}}
    r = run_offline(experiment_from_document(doc, path="escape"), record_every=50)
    assert r.goal_success, r.goal_message
    phases = [p for _, _, p in r.phases]
    assert phases[:2] == ["escape", "tracking"]
    error = r.position[-1] - GOAL
    error[2:] = (error[2:] + math.pi) % (2 * math.pi) - math.pi
    assert np.abs(error).max() < 1e-3
    assert max(r.max_abs_effort[:2]) <= SPEC.effort_limit[0]
