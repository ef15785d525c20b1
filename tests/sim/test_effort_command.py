"""validate_effort_command accepts good /effort_command messages and names what is wrong.

A command names only actuated joints, each at most once, in any order; the
joints it leaves out get 0. Every rejection carries a reason code and a
message naming the field (name[i], effort[i], header.stamp) and the joint.
"""

from __future__ import annotations

import numpy as np
import pytest

from uam_sim.effort_command import REASONS, CommandRejected, validate_effort_command
from uam_common.robot_spec import load_robot

pytestmark = pytest.mark.timeout(30)

NOW = 10.0
MAX_AGE = 0.0625  # exact in binary, so the boundary test is exact


@pytest.fixture(scope="module")
def xyrr():
    return load_robot("xyrr")


def check(spec, names, efforts, stamp=NOW):
    return validate_effort_command(spec, names, efforts, stamp, NOW, MAX_AGE)


def test_a_good_command_maps_names_to_joint_indices_in_any_order(xyrr):
    out = check(xyrr, ["y", "x"], [2.5, -1.0])
    assert out.shape == (4,)
    np.testing.assert_array_equal(out, [-1.0, 2.5, 0.0, 0.0])


def test_actuated_joints_left_out_get_zero(xyrr):
    np.testing.assert_array_equal(check(xyrr, ["y"], [3.0]), [0.0, 3.0, 0.0, 0.0])


def test_efforts_beyond_the_limit_pass_through_for_the_engine_to_saturate(xyrr):
    np.testing.assert_array_equal(check(xyrr, ["x"], [1e4]), [1e4, 0.0, 0.0, 0.0])


def test_fully_actuated_robot_accepts_every_joint():
    spec = load_robot("xyrr_full")
    out = check(spec, ["q4", "q3", "y", "x"], np.array([4.0, 3.0, 2.0, 1.0]))
    np.testing.assert_array_equal(out, [1.0, 2.0, 3.0, 4.0])


def test_stamps_exactly_max_age_old_or_ahead_are_accepted(xyrr):
    check(xyrr, ["x"], [1.0], stamp=NOW - MAX_AGE)
    check(xyrr, ["x"], [1.0], stamp=NOW + MAX_AGE)


@pytest.mark.parametrize("names, efforts, stamp, reason, field, joint", [
    ([], [], NOW, "empty", "name", None),
    (["x", "y"], [1.0], NOW, "length_mismatch", "effort", None),
    (["x"], [], NOW, "length_mismatch", "effort", None),
    (["x", "z"], [1.0, 2.0], NOW, "unknown_joint", "name[1]", "z"),
    (["q3"], [1.0], NOW, "passive_joint", "name[0]", "q3"),
    (["x", "y", "x"], [1.0, 2.0, 3.0], NOW, "duplicate_joint", "name[2]", "x"),
    (["x", "y"], [1.0, float("nan")], NOW, "not_finite", "effort[1]", "y"),
    (["x"], [float("-inf")], NOW, "not_finite", "effort[0]", "x"),
    (["x"], [1.0], float("nan"), "not_finite", "header.stamp", None),
    (["x"], [1.0], NOW - 0.063, "stale", "header.stamp", None),
    (["x"], [1.0], 0.0, "stale", "header.stamp", None),   # unstamped
    (["x"], [1.0], NOW + 0.063, "future", "header.stamp", None),
])
def test_each_rejection_has_its_reason_code_and_names_the_field_and_joint(
        xyrr, names, efforts, stamp, reason, field, joint):
    with pytest.raises(CommandRejected) as info:
        check(xyrr, names, efforts, stamp)
    error = info.value
    assert error.reason == reason
    assert error.field == field
    assert field in error.message
    assert error.joint == joint
    if joint is not None:
        assert f"'{joint}'" in error.message
    assert str(error).startswith(reason)


def test_every_reason_code_is_exercised_above():
    assert set(REASONS) == {"empty", "length_mismatch", "unknown_joint", "passive_joint",
                            "duplicate_joint", "not_finite", "stale", "future"}


def test_the_first_failing_check_is_reported(xyrr):
    # Both an unknown joint and a stale stamp: the structural error comes first.
    with pytest.raises(CommandRejected) as info:
        check(xyrr, ["nope"], [1.0], stamp=0.0)
    assert info.value.reason == "unknown_joint"


def test_bad_receiver_arguments_are_a_programming_error_not_a_rejection(xyrr):
    with pytest.raises(ValueError, match="max_age") as info:
        validate_effort_command(xyrr, ["x"], [1.0], NOW, NOW, 0.0)
    assert not isinstance(info.value, CommandRejected)
    with pytest.raises(ValueError, match="now"):
        validate_effort_command(xyrr, ["x"], [1.0], NOW, float("nan"), MAX_AGE)
