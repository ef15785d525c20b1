"""Per-joint actuator health from fault reports, and the effective robot it leaves."""

import math
from types import SimpleNamespace

import pytest

from uam_common.robot_spec import load_robot
from uam_control.supervisor.actuator_health import (ActuatorHealth, effective_from_health,
                                                    health_from_report, rest_balances)


def report(kind, fraction=math.nan, stuck=math.nan):
    return SimpleNamespace(joint_name="q2", kind=kind, delivered_fraction=fraction,
                           stuck_effort=stuck)


@pytest.mark.parametrize("kind,state", [("torque_loss", "lost"), ("unknown", "lost"),
                                        ("partial", "derated"), ("stuck", "stuck")])
def test_each_report_kind_maps_to_one_health_state(kind, state):
    assert health_from_report(report(kind, fraction=0.4, stuck=2.0)).state == state


def test_a_partial_loss_estimated_at_nothing_left_is_a_loss():
    assert health_from_report(report("partial", fraction=0.0)).state == "lost"
    assert health_from_report(report("partial", fraction=math.nan)).state == "lost"
    assert health_from_report(report("partial", fraction=1.2)).fraction == 1.0


def test_an_unknown_kind_is_refused_naming_kind():
    with pytest.raises(ValueError, match="kind"):
        health_from_report(report("melted"))


def test_the_effective_robot_has_lost_and_stuck_joints_passive_and_derated_limits_scaled():
    robot = load_robot("xyrr_full")   # limits 400, 400, 100, 100
    health = {"x": ActuatorHealth("derated", 0.25), "q3": ActuatorHealth("lost", 0.0),
              "q4": ActuatorHealth("stuck", 0.0, 7.0)}
    effective = effective_from_health(robot, health)
    assert effective.actuated.tolist() == [True, True, False, False]
    assert effective.effort_limit.tolist() == [100.0, 400.0, 0.0, 0.0]
    assert robot.effort_limit.tolist() == [400.0, 400.0, 100.0, 100.0]  # unchanged


def test_without_faults_the_effective_robot_is_the_robot():
    robot = load_robot("pr_full")
    assert effective_from_health(robot, {}) is robot


@pytest.mark.parametrize("robot", ["pr_full", "xyrr_full"])
def test_on_the_horizontal_robots_only_a_zero_constant_effort_balances_at_rest(robot):
    spec = load_robot(robot)
    for name in spec.joint_names:
        assert rest_balances(spec, name, 0.0)
        assert not rest_balances(spec, name, 1e-3)
        assert not rest_balances(spec, name, -5.0)


def test_rest_balance_of_an_unknown_joint_is_refused():
    with pytest.raises(KeyError, match="unknown joint"):
        rest_balances(load_robot("pr"), "q9", 1.0)
