"""Physical description of a planar passive-joint robot (no rclpy).

A robot is a serial chain in a plane, with gravity ``robot.gravity`` in that plane (0 for
the paper's horizontal robots, along +x for the vertical two-link arms, along -y for the
vertical-plane XY chains). Each joint moves the body that follows it: ``slide_x`` /
``slide_y`` translate it along the x / y axis of the previous body (the world for the
first joint; after a hinge, along or across that link, as in Table I's R P robots),
``hinge`` rotates it about z relative to the previous body. Body ``i`` has mass
``link_mass[i]``, its centre of mass at ``link_com[i]`` along its own x axis, centroidal
inertia ``link_inertia[i]`` about z, and joint ``i+1`` sits at ``link_length[i]`` along
its x axis, or at body ``i``'s centre of percussion when ``hinged_at_cp[i+1]`` is true
(the CP-hinged chains of Sect. VI-A). Any such chain is valid: the paper's P_a R_u and
(XY)_a(RR)_u robots, the Pendubot and the Acrobot, the rest of Table I (R_u P_a,
(XY)_a R_u, (XY)_a (RRR)_u, ...), and the fully actuated variants of each.
:attr:`RobotSpec.structure` names the chain by its joints.

The files in ``config/robots`` (installed to ``share/uam_common/robots``) hold these values as a ROS 2 parameters file
(``robot.*`` under ``/**: ros__parameters``), so the nodes load them with
``--params-file`` and the tests validate them with :func:`robot_from_parameters`.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from ament_index_python.packages import get_package_share_directory

from uam_common.parameters import ParameterError, ParameterSpec, load_ros_parameters_file, \
    validate_parameters

JOINT_TYPES = ("slide_x", "slide_y", "hinge")

#: Names of the structures of the paper's printed examples and the two-link arms, keyed by
#: their joint types; any other chain is named by :func:`structure_name`.
STRUCTURES = {
    ("slide_x", "hinge"): "pr",
    ("slide_x", "slide_y", "hinge", "hinge"): "xyrr",
    ("hinge", "hinge"): "rr",
}

_LETTER = {"slide_x": "x", "slide_y": "y", "hinge": "r"}


def structure_name(joint_types) -> str:
    """The name of a chain: ``"pr"``, ``"xyrr"``, ``"rr"`` for the known ones, otherwise
    one letter per joint, ``x`` / ``y`` for the slides and ``r`` for a hinge (``"xyr"``,
    ``"xyrrr"``, ``"rx"`` for R P, ...)."""
    types = tuple(joint_types)
    return STRUCTURES.get(types) or "".join(_LETTER[t] for t in types)

ROBOT_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("robot.name", "str", None, "", "robot name (file stem)"),
    ParameterSpec("robot.joint_names", "str_list", None, "", "joint names, base to tip"),
    ParameterSpec("robot.joint_types", "str_list", None, "", "kind of each joint",
                  choices=JOINT_TYPES, length="robot.joint_names"),
    ParameterSpec("robot.actuated", "bool_list", None, "", "joint has an actuator",
                  length="robot.joint_names"),
    ParameterSpec("robot.link_mass", "float_list", None, "kg",
                  "mass of body i (joint i moves body i and every body after it)",
                  min=0.0, exclusive_min=True, length="robot.joint_names"),
    ParameterSpec("robot.link_com", "float_list", None, "m",
                  "joint i axis to the centre of mass of body i, along the body",
                  length="robot.joint_names"),
    ParameterSpec("robot.link_inertia", "float_list", None, "kg m^2",
                  "centroidal inertia of body i about z", min=0.0,
                  length="robot.joint_names"),
    ParameterSpec("robot.link_length", "float_list", None, "m",
                  "joint i to joint i+1 along body i", min=0.0, length="robot.joint_names"),
    ParameterSpec("robot.effort_limit", "float_list", None, "N or N m",
                  "actuator effort bound (0 on passive joints)", min=0.0,
                  length="robot.joint_names"),
    ParameterSpec("robot.position_min", "float_list", None, "m or rad", "lower joint limit",
                  length="robot.joint_names"),
    ParameterSpec("robot.position_max", "float_list", None, "m or rad", "upper joint limit",
                  length="robot.joint_names"),
    ParameterSpec("robot.viscous_friction", "float_list", None, "N s/m or N m s/rad",
                  "viscous friction coefficient b_i", min=0.0, length="robot.joint_names"),
    ParameterSpec("robot.gravity", "float_list", [0.0, 0.0], "m/s^2",
                  "gravity (x, y) in the plane of the chain (0: horizontal plane)"),
    ParameterSpec("robot.hinged_at_cp", "bool_list", [], "",
                  "joint i sits at the centre of percussion of body i-1 (a hinge after a "
                  "hinge): link_length[i-1] is then k_{i-1}, written as 0 or as its value; "
                  "empty: none"),
)

#: Relative tolerance of a written ``link_length`` that must equal a centre of percussion.
CP_TOLERANCE = 1e-9

#: Hinge limits at or beyond this magnitude mean "unlimited".
UNLIMITED = 1.0e8


def robots_dir() -> str:
    """Where the installed robot files are: ``share/uam_common/robots`` (ament index).

    The files are copied there by ``make build``: an edit of ``config/robots`` takes
    effect after the next build, as with any ROS package's share directory.

    Raises
    ------
    ParameterError
        Naming ``robot`` when uam_common is not installed in the sourced workspace.
    """
    try:
        return os.path.join(get_package_share_directory("uam_common"), "robots")
    except (LookupError, OSError) as error:
        raise ParameterError("robot", "cannot find the installed robot files (is the "
                                      f"workspace's install/setup.bash sourced?): {error}")


@dataclass(frozen=True)
class RobotSpec:
    """A validated robot; arrays have one entry per joint, base to tip."""

    name: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    actuated: np.ndarray          # (n,) bool
    link_mass: np.ndarray         # (n,) kg
    link_com: np.ndarray          # (n,) m
    link_inertia: np.ndarray      # (n,) kg m^2
    link_length: np.ndarray       # (n,) m
    effort_limit: np.ndarray      # (n,) N or N m
    position_min: np.ndarray      # (n,) m or rad
    position_max: np.ndarray      # (n,) m or rad
    viscous_friction: np.ndarray  # (n,) N s/m or N m s/rad
    gravity: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))  # (2,) m/s^2

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def structure(self) -> str:
        """The chain's name, e.g. ``"pr"``, ``"xyrr"``, ``"rr"``, ``"xyrrr"`` (see
        :func:`structure_name`)."""
        return structure_name(self.joint_types)

    @property
    def actuated_indices(self) -> np.ndarray:
        return np.flatnonzero(self.actuated)

    @property
    def passive_indices(self) -> np.ndarray:
        return np.flatnonzero(~self.actuated)

    def index(self, joint_name: str) -> int:
        """Position of a joint in every per-joint array; ``KeyError`` if unknown."""
        try:
            return self.joint_names.index(joint_name)
        except ValueError:
            raise KeyError(f"unknown joint '{joint_name}'; known: {list(self.joint_names)}")

    def __post_init__(self) -> None:
        # Frozen all the way down: a spec shared by a sim and a controller must not change.
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value = value.copy()
                value.setflags(write=False)
                object.__setattr__(self, f.name, value)

    def with_changes(self, **changes: Any) -> "RobotSpec":
        """A copy with some fields replaced (its arrays are read-only copies)."""
        return dataclasses.replace(self, **changes)

    def with_passive(self, joint_names) -> "RobotSpec":
        """The same robot with the given joints' actuators removed (a fault)."""
        actuated = self.actuated.copy()
        limits = self.effort_limit.copy()
        for name in joint_names:
            i = self.index(name)
            actuated[i] = False
            limits[i] = 0.0
        return self.with_changes(actuated=actuated, effort_limit=limits)

    # Paper constants, derived (never stored) so that they cannot disagree.
    def centre_of_percussion(self, i: int) -> float:
        """k_i = (I_i + m_i d_i^2)/(m_i d_i) of hinge body ``i`` in m."""
        m, d, inertia = self.link_mass[i], self.link_com[i], self.link_inertia[i]
        return float((inertia + m * d * d) / (m * d))


def robot_from_parameters(values: Mapping[str, Any]) -> RobotSpec:
    """Validate flat ``robot.*`` parameters and build a :class:`RobotSpec`.

    Raises
    ------
    ParameterError
        Naming the field that is wrong: a type, a length, a range, a passive joint with
        an effort limit, an empty range, a CP hinge whose link length is not the CP.
    """
    robot_values = {k: v for k, v in values.items() if k.startswith("robot.")}
    p = validate_parameters(ROBOT_PARAMETERS, robot_values)
    types = tuple(p["robot.joint_types"])
    names = tuple(p["robot.joint_names"])
    if len(set(names)) != len(names):
        raise ParameterError("robot.joint_names", f"names must be unique, got {list(names)}")
    actuated = np.array(p["robot.actuated"], dtype=bool)
    limit = np.array(p["robot.effort_limit"], dtype=float)
    for i, name in enumerate(names):
        if not actuated[i] and limit[i] != 0.0:
            raise ParameterError("robot.effort_limit",
                                 f"passive joint '{name}' must have limit 0, got {limit[i]}")
        if actuated[i] and limit[i] <= 0.0:
            raise ParameterError("robot.effort_limit",
                                 f"actuated joint '{name}' needs a limit > 0")
    lo = np.array(p["robot.position_min"], dtype=float)
    hi = np.array(p["robot.position_max"], dtype=float)
    if np.any(lo >= hi):
        raise ParameterError("robot.position_min", "must be below robot.position_max")
    gravity = np.array(p["robot.gravity"], dtype=float)
    if gravity.shape != (2,):
        raise ParameterError("robot.gravity", f"expected 2 values (x, y in m/s^2), got "
                                              f"{gravity.tolist()}")
    com = np.array(p["robot.link_com"], dtype=float)
    for i, kind in enumerate(types):
        if kind == "hinge" and com[i] <= 0.0:
            raise ParameterError("robot.link_com",
                                 f"hinge body '{names[i]}' needs its centre of mass off the "
                                 f"axis (d > 0), got {com[i]}")
    mass = np.array(p["robot.link_mass"], dtype=float)
    inertia = np.array(p["robot.link_inertia"], dtype=float)
    length = _lengths_with_cp_hinges(p, names, types, mass, com, inertia)
    return RobotSpec(
        name=p["robot.name"], joint_names=names, joint_types=types, actuated=actuated,
        link_mass=mass, link_com=com, link_inertia=inertia,
        link_length=length, effort_limit=limit,
        position_min=lo, position_max=hi,
        viscous_friction=np.array(p["robot.viscous_friction"], dtype=float),
        gravity=gravity)


def _lengths_with_cp_hinges(p, names, types, mass, com, inertia) -> np.ndarray:
    """``link_length`` with each CP hinge's entry set to the previous body's k (m)."""
    length = np.array(p["robot.link_length"], dtype=float)
    at_cp = list(p["robot.hinged_at_cp"])
    if not at_cp:
        return length
    if len(at_cp) != len(names):
        raise ParameterError("robot.hinged_at_cp", f"expected {len(names)} values (one per "
                                                   f"joint) or none, got {len(at_cp)}")
    for i, flag in enumerate(at_cp):
        if not flag:
            continue
        if i == 0 or types[i] != "hinge" or types[i - 1] != "hinge":
            raise ParameterError("robot.hinged_at_cp",
                                 f"joint '{names[i]}' can sit at a centre of percussion only "
                                 f"as a hinge on a hinge body")
        k = (inertia[i - 1] + mass[i - 1] * com[i - 1] ** 2) / (mass[i - 1] * com[i - 1])
        written = length[i - 1]
        if written != 0.0 and abs(written - k) > CP_TOLERANCE * k:
            raise ParameterError("robot.link_length",
                                 f"'{names[i]}' is hinged at the centre of percussion of body "
                                 f"'{names[i - 1]}', k = {k:.12g} m, but link_length is "
                                 f"{written:.12g} m (write 0 or k)")
        length[i - 1] = k
    return length


def robot_file(name_or_path: str) -> str:
    """Path of a robot file from a name (``"pr"``) or a path."""
    if os.sep in name_or_path or name_or_path.endswith(".yaml"):
        path = name_or_path
    else:
        path = os.path.join(robots_dir(), f"{name_or_path}.yaml")
    if not os.path.isfile(path):
        raise ParameterError("robot", f"no robot file '{path}'")
    return path


def load_robot(name_or_path: str) -> RobotSpec:
    """Load and validate the robot ``NAME`` (``config/robots/NAME.yaml``, installed) or a path."""
    return robot_from_parameters(load_ros_parameters_file(robot_file(name_or_path)))
