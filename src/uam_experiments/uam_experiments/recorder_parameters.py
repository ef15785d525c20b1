"""Parameters and topic table of ``recorder_node``, declared once (no rclpy).

The topic table is the stack's contract (DESIGN.md): every topic the recorder
knows, its type, and the QoS its publishers offer. The recorder subscribes
with a compatible profile (reliable, deep; transient local where the
publisher latches, so the last latched message is recorded too) and writes
the offered profile into the bag's metadata, where ``ros2 bag play`` reads it.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from uam_common.parameters import ParameterError, ParameterSpec


@dataclass(frozen=True)
class TopicSpec:
    """One recordable topic: type and the QoS its publishers offer."""

    name: str
    type: str                  # e.g. "sensor_msgs/msg/JointState"
    depth: int                 # publisher history depth (KEEP_LAST)
    transient_local: bool = False


#: Every topic of the stack the recorder knows, in recording order.
TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec("/joint_states", "sensor_msgs/msg/JointState", 100),
    TopicSpec("/effort_command", "sensor_msgs/msg/JointState", 10),
    TopicSpec("/clock", "rosgraph_msgs/msg/Clock", 10),
    TopicSpec("/controller/status", "uam_msgs/msg/ControllerStatus", 10),
    TopicSpec("/controller/command", "uam_msgs/msg/ControllerCommand", 1, transient_local=True),
    TopicSpec("/supervisor/state", "uam_msgs/msg/SupervisorState", 10),
    TopicSpec("/faults", "uam_msgs/msg/ActuatorFault", 10),
    TopicSpec("/planned_trajectory", "trajectory_msgs/msg/JointTrajectory", 1,
              transient_local=True),
    TopicSpec("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", 10),
)
TOPICS_BY_NAME = {t.name: t for t in TOPICS}

STAMP_SOURCES = ("node_clock", "system")

RECORDER_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("output_dir", "str", "", "",
                  "bag directory to create (empty: ./bag_<YYYY_MM_DD-HH_MM_SS>); an existing "
                  "non-empty directory is refused"),
    ParameterSpec("topics", "str_list", [t.name for t in TOPICS], "",
                  "topics to record, a subset of the stack's topics",
                  choices=tuple(t.name for t in TOPICS)),
    ParameterSpec("stamp_source", "str", "node_clock", "",
                  "receive timestamp written to the bag: node_clock (the recorder's clock at "
                  "reception, as rosbag2 does: under use_sim_time the sim time of the last "
                  "/clock received before the message, else the DDS reception time) or "
                  "system (the DDS reception time, wall clock, always)",
                  choices=STAMP_SOURCES),
    ParameterSpec("intake", "str", "poll", "",
                  "poll: a thread takes the serialized messages from the subscriptions every "
                  "poll_period, bypassing the executor (light at kHz rates); executor: rclpy "
                  "callbacks (the standard path, several times the CPU)",
                  choices=("poll", "executor")),
    ParameterSpec("poll_period", "float", 0.002, "s",
                  "intake=poll: wall time between two takes from every subscription",
                  min=0.0001, max=0.1),
    ParameterSpec("flush_period", "float", 0.5, "s",
                  "steady-clock period at which the open MCAP chunk is closed and written "
                  "and metadata.yaml is rewritten (bounds what a SIGKILL loses)",
                  min=0.02, max=10.0),
    ParameterSpec("subscription_depth", "int", 1000, "",
                  "history depth of every recording subscription", min=10, max=100000),
    ParameterSpec("max_queue", "int", 200000, "",
                  "messages held between the executor and the writer thread before new ones "
                  "are dropped (and counted)", min=100, max=10000000),
    ParameterSpec("diagnostics_period", "float", 1.0, "s", "period of /diagnostics (steady clock)",
                  min=0.05, max=60.0),
)


def select_topics(names: Sequence[str]) -> tuple[TopicSpec, ...]:
    """The TopicSpecs of `names` (the ``topics`` parameter), in the given order.

    Raises
    ------
    ParameterError
        Naming ``topics`` for an empty list, a duplicate or an unknown topic.
    """
    if not names:
        raise ParameterError("topics", "must name at least one topic")
    seen: set[str] = set()
    out = []
    for i, name in enumerate(names):
        if name not in TOPICS_BY_NAME:
            raise ParameterError("topics", f"element {i}: unknown topic {name!r}; known: "
                                           f"{[t.name for t in TOPICS]}")
        if name in seen:
            raise ParameterError("topics", f"element {i}: {name!r} is listed twice")
        seen.add(name)
        out.append(TOPICS_BY_NAME[name])
    return tuple(out)


def default_bag_name(now: float | None = None) -> str:
    """``bag_YYYY_MM_DD-HH_MM_SS`` in local time (rosbag2's default, with our prefix)."""
    return time.strftime("bag_%Y_%m_%d-%H_%M_%S", time.localtime(now))


def resolve_output_dir(value: str, now: float | None = None) -> Path:
    """The absolute bag directory for the ``output_dir`` parameter.

    An existing empty directory is accepted (it is used); anything else that
    exists is refused, so a bag is never overwritten or mixed into another.

    Raises
    ------
    ParameterError
        Naming ``output_dir``.
    """
    path = Path(value if value else default_bag_name(now)).expanduser()
    path = Path(os.path.abspath(path))
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise ParameterError("output_dir", f"{path} exists and is not a directory")
        if any(path.iterdir()):
            raise ParameterError("output_dir",
                                 f"{path} exists and is not empty; refusing to overwrite a bag "
                                 "(choose a new directory or remove it)")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        raise ParameterError("output_dir", f"cannot create {path}: {parent} is not writable")
    return path
