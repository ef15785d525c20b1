"""Every experiment file validates; bad fields are refused by name."""

import copy
import glob
import os
from pathlib import Path

import pytest
import yaml

from uam_experiments.experiment_config import experiment_from_document, load_experiment
from uam_common.parameters import ParameterError

from conftest import CONFIG

FILES = sorted(glob.glob(str(CONFIG / "experiments" / "*.yaml")))
REQUIRED = {"pr_setpoint", "pr_setpoint_friction", "xyrr_dfl", "xyrr_tracking", "pr_fault",
            "xyrr_fault"}


def test_the_six_experiments_of_the_issue_exist():
    assert REQUIRED <= {os.path.basename(f)[:-5] for f in FILES}


@pytest.mark.parametrize("path", FILES, ids=os.path.basename)
def test_experiment_file_validates_with_its_node_sections(path):
    experiment = load_experiment(path)
    assert experiment.robot.n == len(experiment["start.position"])
    for fault in experiment.faults:
        assert experiment.robot.actuated[experiment.robot.index(fault["joint"])]


def document(name="pr_fault"):
    with open(CONFIG / "experiments" / f"{name}.yaml") as stream:
        return yaml.safe_load(stream)


@pytest.mark.parametrize("path,value,field", [
    (("experiment", "goal", "positions"), [0.0], "experiment.goal.positions"),
    (("experiment", "goal", "positions"), [float("nan"), 0.0], "experiment.goal.positions"),
    (("experiment", "goal", "action"), "wander", "experiment.goal.action"),
    (("experiment", "duration"), -1.0, "experiment.duration"),
    (("experiment", "faults", "joints"), ["q7"], "experiment.faults.joints[0]"),
    (("experiment", "faults", "kinds"), ["melted"], "experiment.faults.kinds"),
    (("experiment", "robot"), "nope", "experiment.robot"),
    (("experiment", "layout"), "composed", "experiment.layout"),   # pr_fault is lockstep
    (("experiment", "layout"), "shared", "experiment.layout"),
    (("sim_node", "ros__parameters", "friction"), [float("inf"), 0.0], "sim_node.friction"),
    (("sim_node", "ros__parameters", "mode"), "lockstep", "sim_node.mode"),
    (("controller_node", "ros__parameters", "steering.eta2"), 1.5,
     "controller_node.steering.eta2"),
    (("supervisor_node", "ros__parameters", "bogus"), 1.0, "supervisor_node.bogus"),
])
def test_bad_field_is_refused_by_name(path, value, field):
    doc = copy.deepcopy(document())
    node = doc
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value
    with pytest.raises(ParameterError) as error:
        experiment_from_document(doc)
    assert error.value.name == field, error.value


def test_a_composed_realtime_experiment_pairs_exactly_with_the_loop_under_fifo():
    from uam_experiments.experiment_runner import node_parameters
    params = node_parameters(load_experiment(str(CONFIG / "experiments" /
                                                 "pr_fault_realtime.yaml")), Path("bag"))
    assert params["supervisor_node"]["fault_detection.command_lag"] == 0
    assert params["supervisor_node"]["fault_detection.pairing_margin"] == 0.0
    assert params["sim_node"]["realtime_priority"] == 50
    assert params["controller_node"]["realtime_priority"] == 50


@pytest.mark.parametrize("mode,layout,expected", [
    ("realtime", None, "composed"), ("realtime", "auto", "composed"),
    ("realtime", "separate", "separate"), ("realtime", "composed", "composed"),
    ("lockstep", None, "separate"), ("lockstep", "separate", "separate")])
def test_realtime_runs_composed_unless_the_file_asks_for_separate(mode, layout, expected):
    doc = copy.deepcopy(document("pr_fault_realtime"))
    doc["experiment"]["mode"] = mode
    doc["experiment"].pop("layout", None)
    if layout is not None:
        doc["experiment"]["layout"] = layout
    assert experiment_from_document(doc)["layout"] == expected


def test_a_realtime_experiment_without_a_layout_pairs_exactly_through_control_loop(tmp_path):
    from uam_experiments.experiment_runner import node_parameters
    doc = copy.deepcopy(document("pr_fault_realtime"))
    doc["experiment"].pop("layout")
    params = node_parameters(experiment_from_document(doc), tmp_path / "bag")
    assert params["supervisor_node"]["fault_detection.command_lag"] == 0


def test_a_fault_on_a_passive_joint_is_refused():
    doc = copy.deepcopy(document("pr_fault"))
    doc["experiment"]["robot"] = "pr"
    with pytest.raises(ParameterError) as error:
        experiment_from_document(doc)
    assert "no actuator" in str(error.value)


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(CONFIG, "experiments", "*.yaml"))))
def test_the_supervisor_replays_the_watchdog_and_staleness_the_simulator_runs_with(path,
                                                                                   tmp_path):
    from uam_experiments.experiment_runner import node_parameters
    from uam_control.supervisor.supervisor_parameters import SUPERVISOR_PARAMETERS
    from uam_common.parameters import defaults
    from uam_sim.sim_parameters import SIM_PARAMETERS

    nodes = node_parameters(load_experiment(path), tmp_path / "bag")
    sim = dict(defaults(SIM_PARAMETERS), **nodes["sim_node"])
    supervisor = dict(defaults(SUPERVISOR_PARAMETERS), **nodes["supervisor_node"])
    assert supervisor["fault_detection.sim_command_timeout"] == sim["command_timeout"]
    assert supervisor["fault_detection.sim_max_command_age"] == sim["max_command_age"]
