"""Start the uam stack with a full ROS 2 install: ros2 launch uam_experiments uam.launch.py robot:=pr

Starts the simulator and the controller, supervisor_node and (with record:=true)
recorder_node, the same executables the experiment runner starts (which does not use
launch). ``layout`` says how the simulator and the controller run:

* ``composed``: ``control_loop``, both in one process, the command of each state asked
  for on the simulator's loop thread (ros2_control's layout). Realtime only. It keeps
  1 kHz on a 2-core machine (100 % of the periods on time in the README's benchmark,
  against 47 % with the two apart): use it to run the stack in realtime.
* ``separate``: ``sim_node`` and ``controller_node`` as processes of their own, the
  state -> command round trip through DDS. For lockstep, and to run, restart or replace
  one of the two alone.
* ``auto`` (default): ``composed`` in realtime, ``separate`` in lockstep.

The processes are described as plain data by :func:`stack` (no launch import), so that
what is started can be checked without a ROS 2 install; ``generate_launch_description``
turns that into launch_ros ``Node`` actions once the arguments are known.
"""

import math

MODES = ("realtime", "lockstep")
LAYOUTS = ("auto", "composed", "separate")
ARGUMENTS = (
    # name, default, description
    ("robot", "pr", "pr, pr_full, xyrr, xyrr_full, pendubot, acrobot or rr_full "
                    "(or a robot file)"),
    ("mode", "realtime", "realtime or lockstep"),
    ("layout", "auto", "composed (control_loop: simulator and controller in one process, "
                       "realtime only), separate (sim_node and controller_node apart) or "
                       "auto: composed in realtime, separate in lockstep"),
    ("realtime_priority", "50", "SCHED_FIFO priority of the simulator and the controller "
                                "(0: normal scheduler)"),
    ("initial_position", "", "the simulator's start, robot order, e.g. '[1.0, -0.785]' "
                             "(empty: zeros; a pr robot at rest with q2 = 0 cannot be "
                             "steered, and a goal from there is refused saying so)"),
    ("record", "false", "also start recorder_node"),
    ("bag", "", "recorder output directory (empty: ./bag_<time>)"),
)


def resolve_layout(mode: str, layout: str) -> str:
    """``auto`` -> composed in realtime, separate in lockstep; refuse what cannot run."""
    if mode not in MODES:
        raise ValueError(f"launch argument 'mode': {mode!r} is not one of {MODES}")
    if layout not in LAYOUTS:
        raise ValueError(f"launch argument 'layout': {layout!r} is not one of {LAYOUTS}")
    if layout == "auto":
        return "composed" if mode == "realtime" else "separate"
    if layout == "composed" and mode != "realtime":
        raise ValueError("launch argument 'layout': composed runs in realtime only "
                         "(use layout:=separate or mode:=realtime)")
    return layout


def stack(robot: str = "pr", mode: str = "realtime", layout: str = "auto",
          realtime_priority: int = 50, record: bool = False, bag: str = "",
          initial_position=()) -> list[dict]:
    """The processes to start, as data.

    Returns
    -------
    list of dict
        One per process: ``package``, ``executable``, ``nodes`` (``{node name:
        parameters}``: one node, or two for control_loop).
    """
    layout = resolve_layout(mode, layout)
    realtime = mode == "realtime"
    sim = {"robot": robot, "mode": mode, "realtime_priority": int(realtime_priority)}
    if initial_position:
        sim["initial_position"] = [float(v) for v in initial_position]
    # realtime: a new law is built while the old one keeps answering
    controller = {"robot": robot, "realtime_priority": int(realtime_priority),
                  "build_laws_in_background": realtime, "use_sim_time": True}
    supervisor = {"robot": robot, "use_sim_time": True}
    if layout == "composed" or not realtime:
        # Every command answers the state it was computed for: the supervisor pairs them
        # exactly (as the experiment runner starts it).
        supervisor.update({"fault_detection.command_lag": 0,
                           "fault_detection.pairing_margin": 0.0})
    if layout == "composed":
        processes = [{"package": "uam_experiments", "executable": "control_loop",
                      "nodes": {"sim_node": sim, "controller_node": controller}}]
    else:
        processes = [{"package": "uam_sim", "executable": "sim_node",
                      "nodes": {"sim_node": sim}},
                     {"package": "uam_control", "executable": "controller_node",
                      "nodes": {"controller_node": controller}}]
    processes.append({"package": "uam_control", "executable": "supervisor_node",
                      "nodes": {"supervisor_node": supervisor}})
    if record:
        processes.append({"package": "uam_experiments", "executable": "recorder_node",
                          "nodes": {"recorder_node": {"output_dir": bag,
                                                      "use_sim_time": True}}})
    return processes


def ros_arguments(process: dict) -> list[str]:
    """``-p node:name:=value`` for every parameter of a process that hosts several
    nodes (a parameters dict would reach every node of the process, and a node name
    would rename them all)."""
    args = []
    for node, parameters in process["nodes"].items():
        for name, value in parameters.items():
            text = ("true" if value else "false") if isinstance(value, bool) else str(value)
            args += ["-p", f"{node}:{name}:={text}"]
    return args


def parse_position(text: str) -> list[float]:
    """``'[1.0, -0.785]'`` or ``'1.0,-0.785'`` -> floats; ``''`` -> []."""
    body = text.strip().removeprefix("[").removesuffix("]").strip()
    if not body:
        return []
    try:
        values = [float(v) for v in body.split(",")]
    except ValueError:
        raise ValueError(f"launch argument 'initial_position': {text!r} is not a list of "
                         f"numbers such as '[1.0, -0.785]'") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"launch argument 'initial_position': {text!r} must be finite")
    return values


def _truthy(text: str) -> bool:
    if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
        raise ValueError(f"launch argument 'record': {text!r} is not true or false")
    return text.lower() in ("true", "1", "yes")


def _nodes(context, *_):
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    value = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    processes = stack(robot=value["robot"], mode=value["mode"], layout=value["layout"],
                      realtime_priority=int(value["realtime_priority"]),
                      record=_truthy(value["record"]), bag=value["bag"],
                      initial_position=parse_position(value["initial_position"]))
    actions = []
    for process in processes:
        if len(process["nodes"]) == 1:
            (name, parameters), = process["nodes"].items()
            actions.append(Node(package=process["package"], executable=process["executable"],
                                name=name, output="screen", parameters=[parameters]))
        else:
            actions.append(Node(package=process["package"], executable=process["executable"],
                                output="screen", ros_arguments=ros_arguments(process)))
    return actions


def generate_launch_description():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=description)
         for name, default, description in ARGUMENTS]
        + [OpaqueFunction(function=_nodes)])
