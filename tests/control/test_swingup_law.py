"""The swingup law as the registry builds it: swing-up, catch, balance, release; its plan
cache (laws/gravity/swingup_law.py, swingup_balance.py, swingup_plans.py).

Truth: the leaderboard's simulation of the arm (RK4 at 2 ms, the torque clipped,
uam_control.models.rr_rollout); the catch region's own definition; the plan re-simulated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.laws.gravity import swingup_plans
from uam_control.laws.gravity.settings import SwingUpSettings
from uam_control.laws.gravity.swingup_balance import upright_goal_error
from uam_control.laws.gravity.swingup_law import build_swingup, prepare_swingup
from uam_control.laws.law_request import LawError
from uam_control.models.closed_form import closed_form_model
from uam_control.models.rr_rollout import rollout

UPRIGHT = (math.pi, 0.0)


def arm(name="pendubot"):
    spec = load_robot(name)
    return spec, closed_form_model(spec)


def build(spec, model, x0, **settings):
    x0 = np.asarray(x0, dtype=float)
    return build_swingup(model, spec, UPRIGHT, 0.0, x0[:2], x0[2:],
                         SwingUpSettings(**settings))


def test_the_goal_must_be_the_upright_and_the_arm_have_one_motor():
    spec, model = arm()
    assert upright_goal_error((-math.pi, 2 * math.pi)) == ""
    assert "upright" in upright_goal_error((1.0, 0.0))
    with pytest.raises(LawError) as error:
        build_swingup(model, spec, (1.0, 0.0), 0.0, np.zeros(2), np.zeros(2),
                      SwingUpSettings())
    assert error.value.field == "goal"
    full = load_robot("rr_full")
    with pytest.raises(LawError) as error:
        build_swingup(model, full, UPRIGHT, 0.0, np.zeros(2), np.zeros(2), SwingUpSettings())
    assert error.value.field == "passive_joints"
    with pytest.raises(LawError) as error:
        build_swingup(model, load_robot("pr"), UPRIGHT, 0.0, np.zeros(2), np.zeros(2),
                      SwingUpSettings())
    assert error.value.field == "law"


@pytest.mark.parametrize("name", ["pendubot", "acrobot"])
def test_inside_the_catch_region_the_lqr_takes_over_at_once_and_no_plan_is_made(name):
    spec, model = arm(name)
    probe = build(spec, model, (math.pi, 0.0, 0.0, 0.0))
    dx = np.array([0.05, -0.05, 0.2, 0.0])
    dx *= math.sqrt(0.5 * probe.region.rho / probe.region.value(dx))   # V = rho / 2
    x0 = np.array([math.pi, 0.0, 0.0, 0.0]) + dx
    law = build(spec, model, x0)
    assert law.swing_up is law.recovery                     # (no optimized plan built)
    run = rollout(model, law, x0, 3.0, effort_limit=spec.effort_limit)
    assert run.phases[0] == "catch" and run.phases[-1] == "balance"
    assert "swingup" not in run.phases
    assert np.max(np.abs(law.balance.error(run.X[-1, :2], run.X[-1, 2:]))) < 1e-3


def test_from_hanging_at_rest_the_plan_is_tracked_caught_where_it_ends_and_balanced():
    spec, model = arm("pendubot")
    prepare_swingup(model, spec, SwingUpSettings())      # as the controller does at start
    law = build(spec, model, np.zeros(4))
    plan_end = law.swing_up.trajectory.duration
    run = rollout(model, law, np.zeros(4), 6.0, effort_limit=spec.effort_limit)
    phases = [p for i, p in enumerate(run.phases) if i == 0 or p != run.phases[i - 1]]
    assert phases[0] == "swingup" and phases[-1] == "balance"
    caught_at = next(t for t, p in law.transitions[1:] if p == "catch")
    assert caught_at == pytest.approx(plan_end, abs=0.003)   # the plan's end, not before
    assert np.max(np.abs(run.U)) <= 6.0 and np.all(run.U[:, 1] == 0.0)


def test_a_start_a_noisy_sensor_away_from_the_hanging_rest_still_tracks_the_plan():
    spec, model = arm("pendubot")
    prepare_swingup(model, spec, SwingUpSettings())
    x0 = np.array([0.01, -0.01, 0.05, -0.05])
    law = build(spec, model, x0)
    assert type(law.swing_up).__name__ == "TrajectoryTracking"
    run = rollout(model, law, x0, 6.0, effort_limit=spec.effort_limit)
    assert run.phases[-1] == "balance"


def test_a_push_out_of_the_catch_region_swings_up_again_with_energy_pumping():
    spec, model = arm("pendubot")
    law = build(spec, model, (math.pi, 0.0, 0.0, 0.0))
    out = law.update(0.0, np.array(UPRIGHT), np.zeros(2))
    assert out.phase == "balance" and out.done
    pushed = np.array([math.pi + 1.5, -1.0]), np.array([3.0, -4.0])   # far outside
    assert law.region.value(law.balance.error(*pushed)) > law.release_factor * law.region.rho
    out = law.update(0.002, *pushed)
    assert out.phase == "swingup" and not out.done and "swinging up again" in out.note
    assert law._active is law.recovery


def test_a_plan_is_kept_on_disk_and_a_damaged_one_is_not_used(tmp_path, monkeypatch):
    spec, model = arm("pendubot")
    monkeypatch.setenv("UAM_CACHE_DIR", str(tmp_path))
    plan = swingup_plans.swingup_plan(model, 0, 6.0, 0.3)          # computed (or memory)
    key = swingup_plans.plan_key(model, 0, 6.0, 0.3)
    path = tmp_path / "swingup" / f"{key}.npz"
    if not path.exists():            # it came from memory: keep it on disk as a fresh one
        swingup_plans._save(path, plan)
    loaded = swingup_plans._load(path, model)
    np.testing.assert_array_equal(loaded.u, plan.u)
    assert swingup_plans.plan_key(model, 0, 5.0, 0.3) != key       # the limit is in the key
    data = dict(np.load(path))
    data["u"] = data["u"] * 1.01                                  # no longer ends upright
    np.savez(path, **data)
    assert swingup_plans._load(path, model) is None


def test_a_law_built_in_the_loop_computes_no_plan_and_swings_up_by_energy_saying_so():
    spec, model = arm("acrobot")
    import dataclasses
    heavier = dataclasses.replace(model, m2=model.m2 * 1.001)   # a model never prepared
    law = build(spec, heavier, np.zeros(4))
    assert type(law.swing_up).__name__ == "EnergySwingUp"
    out = law.update(0.0, np.zeros(2), np.zeros(2))
    assert "no optimized plan prepared" in out.note


def test_preparing_an_arm_computes_a_region_for_each_motor_and_the_plan_for_one_motor():
    spec, model = arm("pendubot")
    prepared = prepare_swingup(model, spec, SwingUpSettings())
    assert len(prepared) == 2 and "plan" in prepared[1]
    full = load_robot("rr_full")
    prepared = prepare_swingup(closed_form_model(full), full, SwingUpSettings())
    assert len(prepared) == 2 and all("catch region" in p for p in prepared)
    assert prepare_swingup(None, load_robot("pr"), SwingUpSettings()) == []
