"""The launch file starts the layout that holds the rate: control_loop in realtime, the
two processes apart with layout:=separate or in lockstep.

The PyPI ROS wheels have no launch/launch_ros: the file's logic (:func:`stack`, what it
starts with which parameters) is tested without them, and the launch actions built from
it only where launch_ros is installed.
"""

from __future__ import annotations

import importlib.util

import pytest

from conftest import INSTALL

LAUNCH_FILE = INSTALL / "uam_experiments" / "share" / "uam_experiments" / "launch" / "uam.launch.py"


@pytest.fixture(scope="module")
def launch_file():
    spec = importlib.util.spec_from_file_location("uam_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def executables(processes):
    return [p["executable"] for p in processes]


def test_realtime_by_default_starts_control_loop_with_both_nodes_in_it(launch_file):
    processes = launch_file.stack(robot="pr")
    assert executables(processes) == ["control_loop", "supervisor_node"]
    loop = processes[0]
    assert loop["package"] == "uam_experiments"
    assert loop["nodes"]["sim_node"] == {"robot": "pr", "mode": "realtime",
                                         "realtime_priority": 50}
    assert loop["nodes"]["controller_node"]["realtime_priority"] == 50
    # every command answers its own state: the supervisor pairs exactly
    supervisor = processes[1]["nodes"]["supervisor_node"]
    assert supervisor["fault_detection.command_lag"] == 0
    assert supervisor["fault_detection.pairing_margin"] == 0.0


def test_control_loop_gets_each_parameter_by_node_name(launch_file):
    loop = launch_file.stack(robot="xyrr", realtime_priority=40)[0]
    args = launch_file.ros_arguments(loop)
    pairs = [args[i + 1] for i in range(0, len(args), 2)]
    assert set(args[0::2]) == {"-p"}
    assert {"sim_node:robot:=xyrr", "sim_node:mode:=realtime",
            "sim_node:realtime_priority:=40", "controller_node:robot:=xyrr",
            "controller_node:realtime_priority:=40",
            "controller_node:build_laws_in_background:=true",
            "controller_node:use_sim_time:=true"} == set(pairs)


def test_layout_separate_starts_sim_node_and_controller_node_apart(launch_file):
    processes = launch_file.stack(robot="pr_full", layout="separate")
    assert executables(processes) == ["sim_node", "controller_node", "supervisor_node"]
    assert [list(p["nodes"]) for p in processes] == [["sim_node"], ["controller_node"],
                                                      ["supervisor_node"]]
    assert processes[0]["package"] == "uam_sim"
    # through DDS the supervisor replays the round trip (its own defaults)
    assert "fault_detection.command_lag" not in processes[2]["nodes"]["supervisor_node"]


def test_lockstep_starts_the_two_apart_and_refuses_composed(launch_file):
    processes = launch_file.stack(mode="lockstep")
    assert executables(processes) == ["sim_node", "controller_node", "supervisor_node"]
    assert processes[1]["nodes"]["controller_node"]["build_laws_in_background"] is False
    assert processes[2]["nodes"]["supervisor_node"]["fault_detection.command_lag"] == 0
    with pytest.raises(ValueError, match="composed runs in realtime only"):
        launch_file.stack(mode="lockstep", layout="composed")
    with pytest.raises(ValueError, match="'layout'"):
        launch_file.stack(layout="shared")


def test_record_adds_the_recorder_with_its_bag(launch_file):
    processes = launch_file.stack(record=True, bag="/tmp/bag")
    assert executables(processes)[-1] == "recorder_node"
    assert processes[-1]["nodes"]["recorder_node"] == {"output_dir": "/tmp/bag",
                                                       "use_sim_time": True}


@pytest.mark.parametrize("layout", ["composed", "separate"])
def test_every_parameter_the_launch_file_sets_is_one_its_node_declares(launch_file, layout):
    from uam_control.controller.controller_parameters import CONTROLLER_PARAMETERS
    from uam_experiments.recorder_parameters import RECORDER_PARAMETERS
    from uam_control.supervisor.supervisor_parameters import SUPERVISOR_PARAMETERS
    from uam_common.parameters import validate_parameters
    from uam_sim.sim_parameters import SIM_PARAMETERS

    specs = {"sim_node": SIM_PARAMETERS, "controller_node": CONTROLLER_PARAMETERS,
             "supervisor_node": SUPERVISOR_PARAMETERS, "recorder_node": RECORDER_PARAMETERS}
    for process in launch_file.stack(robot="pr", layout=layout, record=True, bag="b",
                                     initial_position=[1.0, -0.785]):
        for node, parameters in process["nodes"].items():
            # use_sim_time is rclpy's own parameter
            ours = {k: v for k, v in parameters.items() if k != "use_sim_time"}
            validate_parameters(specs[node], ours)


def test_the_launch_file_and_the_experiment_runner_choose_the_same_layout(launch_file):
    from uam_experiments.experiment_config import resolve_layout
    for mode in ("realtime", "lockstep"):
        for layout in ("auto", "separate") + (("composed",) if mode == "realtime" else ()):
            assert launch_file.resolve_layout(mode, layout) == resolve_layout(mode, layout)
    assert launch_file.resolve_layout("realtime", "auto") == "composed"


@pytest.mark.parametrize("layout,expected", [
    ("auto", ["control_loop", "supervisor_node"]),
    ("separate", ["sim_node", "controller_node", "supervisor_node"])])
def test_the_launch_description_builds_a_node_action_per_process(launch_file, layout,
                                                                  expected):
    pytest.importorskip("launch_ros", reason="launch and launch_ros are not installed "
                                             "(the PyPI ROS wheels have none)")
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    description = launch_file.generate_launch_description()
    declared = [e for e in description.entities if isinstance(e, DeclareLaunchArgument)]
    assert {d.name for d in declared} >= {"robot", "mode", "layout", "realtime_priority"}
    context = LaunchContext()
    for argument in declared:
        argument.visit(context)
    context.launch_configurations["layout"] = layout
    opaque = next(e for e in description.entities if isinstance(e, OpaqueFunction))
    nodes = opaque.execute(context)
    assert [n.node_executable for n in nodes] == expected


@pytest.mark.parametrize("layout", ["composed", "separate"])
def test_initial_position_is_the_simulators_start(launch_file, layout):
    start = launch_file.parse_position("[1.0, -0.785]")
    assert start == [1.0, -0.785] and launch_file.parse_position("1.0,-0.785") == start
    (sim,) = [p["nodes"]["sim_node"] for p in launch_file.stack(layout=layout,
                                                                 initial_position=start)
              if "sim_node" in p["nodes"]]
    assert sim["initial_position"] == start
    assert "initial_position" not in launch_file.stack()[0]["nodes"]["sim_node"]
    assert launch_file.parse_position("") == []


@pytest.mark.parametrize("text", ["[1.0, x]", "[nan, 0]", "1;2"])
def test_a_bad_initial_position_is_refused_naming_the_argument(launch_file, text):
    with pytest.raises(ValueError, match="initial_position"):
        launch_file.parse_position(text)
