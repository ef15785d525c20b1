"""Experiment files (config/experiments/*.yaml) and their one validator (no rclpy).

An experiment file has an ``experiment`` section (robot, time mode, start,
goal, injected faults, duration, figures, pass criteria) and optional
sections named after the nodes (``sim_node``, ``controller_node``,
``supervisor_node``, ``recorder_node``) in the ROS 2 params format
(``ros__parameters``), validated against those nodes' own declarations. The
runner writes each node's section to a params file and starts the node with
it, so what the tests validate is exactly what the nodes get.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Mapping

import yaml

from uam_control.controller.controller_parameters import CONTROLLER_PARAMETERS
from uam_control.supervisor.supervisor_parameters import SUPERVISOR_PARAMETERS
from uam_common.parameters import ParameterError, ParameterSpec, flatten, validate_parameters
from uam_common.robot_spec import RobotSpec, load_robot
from uam_sim.sim_parameters import SIM_PARAMETERS

FAULT_KINDS = ("torque_loss", "partial", "stuck")
LAYOUTS = ("auto", "composed", "separate")


def resolve_layout(mode: str, layout: str = "auto") -> str:
    """The process layout an experiment runs in.

    ``auto`` is ``composed`` in realtime (the one that keeps 1 kHz on a 2-core machine:
    no DDS round trip in the control path) and ``separate`` in lockstep (control_loop is
    realtime only; lockstep pairs every state with its command anyway).
    """
    if layout == "auto":
        return "composed" if mode == "realtime" else "separate"
    return layout

EXPERIMENT_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("experiment.name", "str", None, "", "experiment name (the file stem)"),
    ParameterSpec("experiment.description", "str", "", "", "what the experiment shows"),
    ParameterSpec("experiment.paper_figures", "str", "", "", "the paper's figures it reproduces"),
    ParameterSpec("experiment.robot", "str", None, "", "robot name in config/robots"),
    ParameterSpec("experiment.mode", "str", "lockstep", "", "sim time mode",
                  choices=("realtime", "lockstep")),
    ParameterSpec("experiment.layout", "str", "auto", "",
                  "composed (realtime only): control_loop, sim_node and controller_node "
                  "in one process, each command asked for on the simulator's loop thread; "
                  "separate: sim_node and controller_node as processes of their own; "
                  "auto: composed in realtime, separate in lockstep",
                  choices=LAYOUTS),
    ParameterSpec("experiment.duration", "float", None, "s",
                  "longest sim time the experiment may take", min=0.0, exclusive_min=True),
    ParameterSpec("experiment.run_until", "float", 0.0, "s",
                  "after the goal ends, keep the run (and the recording) going until this "
                  "sim time (a leaderboard scores a fixed 10 s); 0: 0.5 s after the goal",
                  min=0.0),
    ParameterSpec("experiment.wall_timeout", "float", 900.0, "s",
                  "longest wall time before the runner gives up", min=1.0),
    ParameterSpec("experiment.start.position", "float_list", None, "m or rad",
                  "initial joint positions, robot order"),
    ParameterSpec("experiment.start.velocity", "float_list", [], "m/s or rad/s",
                  "initial joint velocities (empty: rest)"),
    ParameterSpec("experiment.goal.action", "str", None, "", "which action to send",
                  choices=("regulate", "track")),
    ParameterSpec("experiment.goal.positions", "float_list", None, "m or rad",
                  "goal joint positions, robot order"),
    ParameterSpec("experiment.goal.duration", "float", 0.0, "s", "motion time T (track)",
                  min=0.0),
    ParameterSpec("experiment.goal.position_tolerance", "float", 0.0, "m or rad",
                  "0: supervisor default", min=0.0),
    ParameterSpec("experiment.goal.velocity_tolerance", "float", 0.0, "m/s or rad/s",
                  "0: supervisor default", min=0.0),
    ParameterSpec("experiment.goal.timeout", "float", 0.0, "s", "0: supervisor default",
                  min=0.0),
    ParameterSpec("experiment.goal.open_loop", "bool", False, "", "track open loop"),
    ParameterSpec("experiment.goal.compensator_start", "float_list", [], "m/s^2, ...",
                  "DFL (xi1, xi1', xi1'', xi1''') at t = 0 (empty: default)"),
    ParameterSpec("experiment.goal.compensator_end", "float_list", [], "m/s^2, ...",
                  "DFL end values at t = T (empty: default)"),
    ParameterSpec("experiment.goal.plan_start", "float_list", [], "m or rad",
                  "track: rest configuration the plan starts from (empty: the start)"),
    ParameterSpec("experiment.faults.joints", "str_list", [], "", "joints whose actuator fails"),
    ParameterSpec("experiment.faults.kinds", "str_list", [], "", "kind of each fault",
                  choices=FAULT_KINDS, length="experiment.faults.joints"),
    ParameterSpec("experiment.faults.at_times", "float_list", [], "s",
                  "sim time of each onset (the goal starts at t = 0)", min=0.0,
                  length="experiment.faults.joints"),
    ParameterSpec("experiment.faults.fractions", "float_list", [], "",
                  "delivered fraction of each partial fault (0 for the others)", min=0.0,
                  max=0.999999, length="experiment.faults.joints"),
    ParameterSpec("experiment.figures", "str", None, "", "which figure set to draw",
                  choices=("pr", "xyrr", "gravity", "chain")),
    ParameterSpec("experiment.criteria.final_position_error_max", "float", 1e-3, "m or rad",
                  "largest final |goal - q| per joint (hinges modulo 2 pi)", min=0.0),
    ParameterSpec("experiment.criteria.final_velocity_max", "float", 1e-3, "m/s or rad/s",
                  "largest final |qdot| per joint", min=0.0),
    ParameterSpec("experiment.criteria.phases_in_order", "str_list", [], "",
                  "law phases that must appear, in this order"),
    ParameterSpec("experiment.criteria.require_realignment", "bool", False, "",
                  "a re-alignment must happen between contractions"),
    ParameterSpec("experiment.criteria.expected_faults", "str_list", [], "",
                  "joints that must be detected and isolated (and no other)"),
    ParameterSpec("experiment.criteria.fault_detection_delay_max", "float", 0.05, "s",
                  "largest detection time - onset time", min=0.0),
    ParameterSpec("experiment.criteria.goal_must_succeed", "bool", True, "",
                  "the action must end with success"),
    ParameterSpec("experiment.criteria.leaderboard_score_min", "float", 0.0, "",
                  "gravity arms: the RealAI Gym score (v2) of the run's first 10 s must "
                  "exceed this (0: not checked)", min=0.0, max=1.0),
    ParameterSpec("experiment.criteria.output_error_at_end_max", "float", 0.0, "m",
                  "track: largest |z_d - z| of CP4 at T (0: not checked)", min=0.0),
)

NODE_SECTIONS = {"sim_node": SIM_PARAMETERS, "controller_node": CONTROLLER_PARAMETERS,
                 "supervisor_node": SUPERVISOR_PARAMETERS}
#: Set by the runner from the experiment section; a node section must not set them.
RUNNER_OWNED = {"sim_node": ("robot", "mode", "initial_position", "initial_velocity"),
                "controller_node": ("robot",), "supervisor_node": ("robot",)}


@dataclass(frozen=True)
class Experiment:
    """A validated experiment.

    Attributes
    ----------
    values : dict
        Flat ``experiment.*`` values.
    nodes : dict
        ``{node_name: {parameter: value}}`` as given in the file (validated).
    robot : RobotSpec
    path : str
    """

    values: dict
    nodes: dict
    robot: RobotSpec
    path: str

    def __getitem__(self, key: str):
        return self.values[f"experiment.{key}"]

    @property
    def name(self) -> str:
        return self["name"]

    @property
    def faults(self) -> list[dict]:
        return [dict(joint=j, kind=k, at_time=t, fraction=f) for j, k, t, f in zip(
            self["faults.joints"], self["faults.kinds"], self["faults.at_times"],
            self["faults.fractions"] or [0.0] * len(self["faults.joints"]))]


def experiment_from_document(document: Mapping[str, Any], path: str = "") -> Experiment:
    """Validate a parsed experiment file.

    Raises
    ------
    ParameterError
        Naming the offending field (``experiment.goal.positions``,
        ``sim_node.friction``, ...).
    """
    if not isinstance(document, Mapping) or "experiment" not in document:
        raise ParameterError("experiment", "the file has no 'experiment' section")
    unknown = set(document) - {"experiment", "recorder_node", *NODE_SECTIONS}
    if unknown:
        raise ParameterError(sorted(unknown)[0], "unknown section; known: experiment, "
                                                 + ", ".join(NODE_SECTIONS))
    values = validate_parameters(EXPERIMENT_PARAMETERS,
                                 flatten({"experiment": document["experiment"]}))
    try:
        robot = load_robot(values["experiment.robot"])
    except ParameterError as error:
        raise ParameterError("experiment.robot", error.reason) from error
    n = robot.n
    for key in ("start.position", "goal.positions"):
        if len(values[f"experiment.{key}"]) != n:
            raise ParameterError(f"experiment.{key}",
                                 f"expected {n} values (joints {list(robot.joint_names)})")
    if values["experiment.start.velocity"] and len(values["experiment.start.velocity"]) != n:
        raise ParameterError("experiment.start.velocity", f"expected 0 or {n} values")
    for i, name in enumerate(robot.joint_names):
        for key in ("start.position", "goal.positions"):
            v = values[f"experiment.{key}"][i]
            if not robot.position_min[i] <= v <= robot.position_max[i]:
                raise ParameterError(f"experiment.{key}", f"joint '{name}' value {v} is "
                                                          f"outside its range")
    values["experiment.layout"] = resolve_layout(values["experiment.mode"],
                                                 values["experiment.layout"])
    if values["experiment.layout"] == "composed" and values["experiment.mode"] != "realtime":
        raise ParameterError("experiment.layout", "composed runs in realtime only "
                                                  "(lockstep pairs every state already)")
    if values["experiment.goal.action"] == "track" and values["experiment.goal.duration"] <= 0:
        raise ParameterError("experiment.goal.duration", "a track goal needs a duration > 0")
    for k, joint in enumerate(values["experiment.faults.joints"]):
        if joint not in robot.joint_names:
            raise ParameterError(f"experiment.faults.joints[{k}]", f"unknown joint '{joint}'")
        if not robot.actuated[robot.index(joint)]:
            raise ParameterError(f"experiment.faults.joints[{k}]",
                                 f"joint '{joint}' has no actuator to fail")
    if values["experiment.faults.fractions"] == [] and values["experiment.faults.joints"]:
        values["experiment.faults.fractions"] = [0.0] * len(values["experiment.faults.joints"])
    for k, joint in enumerate(values["experiment.criteria.expected_faults"]):
        if joint not in robot.joint_names:
            raise ParameterError(f"experiment.criteria.expected_faults[{k}]",
                                 f"unknown joint '{joint}'")
    nodes = {}
    for section, specs in NODE_SECTIONS.items():
        block = document.get(section) or {}
        params = flatten(block.get("ros__parameters", {})) if isinstance(block, Mapping) else {}
        for owned in RUNNER_OWNED[section]:
            if owned in params:
                raise ParameterError(f"{section}.{owned}",
                                     "is set by the runner from the experiment section")
        try:
            validate_parameters(specs, params)
        except ParameterError as error:
            raise ParameterError(f"{section}.{error.name}", error.reason) from error
        nodes[section] = params
    recorder = document.get("recorder_node") or {}
    nodes["recorder_node"] = flatten(recorder.get("ros__parameters", {})) if recorder else {}
    return Experiment(values, nodes, robot, path)


def read_yaml_file(path: str, field: str, what: str):
    """The parsed YAML file at ``path``; ParameterError naming ``field`` when there is no
    such file (``what``: "experiment", "sweep"...) or it is not YAML."""
    if not os.path.isfile(path):
        raise ParameterError(field, f"no {what} file '{path}'")
    with open(path, encoding="utf-8") as stream:
        try:
            return yaml.safe_load(stream)
        except yaml.YAMLError as error:
            raise ParameterError(field, f"{path} is not valid YAML: {error}") from error


def load_experiment(path: str) -> Experiment:
    """Read and validate ``config/experiments/NAME.yaml``."""
    document = read_yaml_file(path, "config", "experiment")
    experiment = experiment_from_document(document, path)
    stem = os.path.splitext(os.path.basename(path))[0]
    if experiment.name != stem:
        raise ParameterError("experiment.name", f"'{experiment.name}' differs from the file "
                                                f"name '{stem}'")
    return experiment


def is_finite_list(values) -> bool:
    return all(math.isfinite(v) for v in values)
