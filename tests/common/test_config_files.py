"""Every file in config/ validates with the one pure validator the nodes use."""

import glob
import os

import numpy as np
import pytest

from uam_common.parameters import ParameterError, load_ros_parameters_file
from uam_common.robot_spec import load_robot, robot_from_parameters

from conftest import CONFIG

ROBOT_FILES = sorted(glob.glob(str(CONFIG / "robots" / "*.yaml")))


def test_the_four_robots_of_the_design_exist():
    names = {os.path.basename(p)[:-5] for p in ROBOT_FILES}
    assert {"pr", "pr_full", "xyrr", "xyrr_full"} <= names


@pytest.mark.parametrize("path", ROBOT_FILES, ids=os.path.basename)
def test_robot_file_validates(path):
    robot = load_robot(path)
    assert robot.n == len(robot.joint_names)
    assert robot.structure in ("pr", "xyrr", "rr", "xyr", "xyrrr")
    # gravity: none in the horizontal plane, in the plane of the vertical arms and the
    # two-link arms of the leaderboard
    name = os.path.basename(path)[:-5]
    vertical = name.endswith("_vertical") or name in ("pendubot", "acrobot", "rr_full")
    assert vertical == bool(np.any(robot.gravity != 0.0))


def test_pr_robot_has_the_papers_constants():
    robot = load_robot("pr")
    assert list(robot.actuated) == [True, False]
    assert robot.centre_of_percussion(1) == pytest.approx(2.5, abs=1e-12)  # k2, Sect. VII-A


def test_xyrr_link4_is_hinged_at_the_centre_of_percussion_of_link3():
    robot = load_robot("xyrr")
    m3, m4 = robot.link_mass[2], robot.link_mass[3]
    d3, d4, l3 = robot.link_com[2], robot.link_com[3], robot.link_length[2]
    assert robot.centre_of_percussion(2) == pytest.approx(l3, abs=1e-12)      # k3 = l3 = 1
    assert robot.centre_of_percussion(3) == pytest.approx(2 / 3, abs=1e-12)   # k4
    assert m4 * l3 * d4 / (m3 * d3 + m4 * l3) == pytest.approx(1 / 3, abs=1e-12)  # lambda34
    assert list(robot.actuated) == [True, True, False, False]


def test_the_cp_hinged_chain_has_each_link_at_the_centre_of_percussion_of_the_previous():
    robot = load_robot("xyrrr")
    assert robot.link_length[2] == pytest.approx(robot.centre_of_percussion(2), abs=1e-15)
    assert robot.link_length[3] == pytest.approx(robot.centre_of_percussion(3), abs=1e-15)
    assert robot.centre_of_percussion(2) == pytest.approx(1.0, abs=1e-12)
    assert robot.centre_of_percussion(4) == pytest.approx(2 / 3, abs=1e-12)


@pytest.mark.parametrize("base", ["pr", "xyrr", "pendubot", "acrobot", "xyr", "xyrrr",
                                  "rr_horizontal"])
def test_full_variant_differs_from_its_robot_only_in_actuation(base):
    full_name = "rr_full" if base in ("pendubot", "acrobot") else base + "_full"
    robot, full = load_robot(base), load_robot(full_name)
    assert full.actuated.all()
    assert full.joint_names == robot.joint_names
    for field in ("link_mass", "link_com", "link_inertia", "link_length", "gravity"):
        np.testing.assert_array_equal(getattr(full, field), getattr(robot, field))


@pytest.mark.parametrize("field,value,needle", [
    ("robot.link_mass", [1.0, float("nan")], "finite"),
    ("robot.link_mass", [1.0], "elements"),
    ("robot.joint_types", ["slide_x", "ball"], "must be one of"),
    ("robot.effort_limit", [100.0, 5.0], "passive joint 'q2'"),
    ("robot.link_com", [0.0, 0.0], "centre of mass off the axis"),
    ("robot.gravity", [9.81], "2 values"),
    ("robot.gravity", [9.81, float("inf")], "finite"),
])
def test_bad_robot_parameter_is_rejected_naming_the_field(field, value, needle):
    values = load_ros_parameters_file(str(CONFIG / "robots" / "pr.yaml"))
    values[field] = value
    with pytest.raises(ParameterError) as error:
        robot_from_parameters(values)
    assert error.value.name.startswith(field)
    assert needle in str(error.value)


@pytest.mark.parametrize("field,value,needle", [
    ("robot.hinged_at_cp", [False, False, True], "expected 5 values"),
    ("robot.hinged_at_cp", [False, False, True, False, False], "as a hinge on a hinge body"),
    ("robot.link_length", [0.0, 0.0, 0.9, 0.0, 1.0], "centre of percussion of body 'q3'"),
])
def test_a_cp_hinge_that_is_not_one_is_rejected_naming_the_field(field, value, needle):
    values = load_ros_parameters_file(str(CONFIG / "robots" / "xyrrr.yaml"))
    values[field] = value
    with pytest.raises(ParameterError) as error:
        robot_from_parameters(values)
    assert error.value.name == field
    assert needle in str(error.value)


def test_robot_files_are_found_through_the_ament_index_and_match_config_robots():
    from uam_common.robot_spec import robot_file, robots_dir
    assert robots_dir().endswith(os.path.join("share", "uam_common", "robots"))
    for path in ROBOT_FILES:
        installed = robot_file(os.path.basename(path)[:-5])
        with open(installed) as a, open(path) as b:
            assert a.read() == b.read(), f"{installed} differs from {path}: run make build"


def test_without_the_installed_workspace_a_robot_name_is_refused_naming_robot(monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", "/nonexistent")
    with pytest.raises(ParameterError) as error:
        load_robot("pr")
    assert error.value.name == "robot"
