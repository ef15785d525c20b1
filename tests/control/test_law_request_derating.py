"""LawRequest's derated joints: what the controller refuses before anything changes, and
the limits the law then sees."""

import math

import pytest

from uam_common.robot_spec import load_robot
from uam_control.laws.law_request import LawError, LawRequest, delivered_gain, validate_request

GOAL = (0.0, math.pi / 4)


def request(derated, fractions, passive=(), law="computed_torque"):
    return LawRequest(law, GOAL, 4.0, passive_joints=passive, derated_joints=derated,
                      delivered_fractions=fractions)


def test_a_derated_joint_keeps_its_actuator_with_the_limit_scaled():
    robot = load_robot("pr_full")
    effective = validate_request(robot, request(("q2",), (0.5,)))
    assert effective.actuated.tolist() == [True, True]
    assert effective.effort_limit.tolist() == [100.0, 25.0]
    assert delivered_gain(robot, request(("q2",), (0.5,))).tolist() == [1.0, 0.5]


def test_a_fraction_of_one_is_no_derating():
    effective = validate_request(load_robot("pr_full"), request(("q1",), (1.0,)))
    assert effective.effort_limit.tolist() == [100.0, 50.0]


@pytest.mark.parametrize("derated,fractions,passive,field,words", [
    (("q7",), (0.5,), (), "derated_joints[0]", "unknown joint 'q7'"),
    (("q2", "q2"), (0.5, 0.5), (), "derated_joints[1]", "given twice"),
    (("q2",), (math.nan,), (), "delivered_fractions[0]", "(0, 1]"),
    (("q2",), (math.inf,), (), "delivered_fractions[0]", "(0, 1]"),
    (("q2",), (0.0,), (), "delivered_fractions[0]", "(0, 1]"),
    (("q2",), (-0.5,), (), "delivered_fractions[0]", "(0, 1]"),
    (("q2",), (1.5,), (), "delivered_fractions[0]", "(0, 1]"),
    (("q2",), (), (), "delivered_fractions", "one per derated joint"),
    (("q2",), (0.5,), ("q2",), "derated_joints[0]", "passive"),
])
def test_bad_derating_is_refused_naming_the_field(derated, fractions, passive, field, words):
    law = "hold" if passive else "computed_torque"
    with pytest.raises(LawError) as error:
        validate_request(load_robot("pr_full"), request(derated, fractions, passive, law))
    assert error.value.field == field and words in str(error.value)


def test_a_joint_passive_by_construction_cannot_be_derated():
    with pytest.raises(LawError) as error:
        validate_request(load_robot("pr"), request(("q2",), (0.5,), law="iterative_steering"))
    assert error.value.field == "derated_joints[0]"
