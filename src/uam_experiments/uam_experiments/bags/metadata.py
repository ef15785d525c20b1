"""rosbag2's ``metadata.yaml``: the file that makes a directory a bag; no rclpy.

rosbag2 and ``rosbags`` open a bag directory through its ``metadata.yaml``
(version 9, ROS 2 Jazzy): storage plugin, storage files, topics with their
types, offered QoS and type hashes, message counts and time range.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import yaml
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import dump_qos_v9

METADATA_FILE = "metadata.yaml"
BAG_VERSION = 9  # rosbag2 metadata version of ROS 2 Jazzy
STORAGE_ID = "mcap"
SERIALIZATION_FORMAT = "cdr"

_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class BagError(RuntimeError):
    """A bag cannot be written or read; the message says why."""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag as ``metadata.yaml`` describes it.

    Attributes
    ----------
    name : str
        Topic name, e.g. ``"/joint_states"``.
    msgtype : str
        ``package/msg/Name``.
    offered_qos : tuple of rosbags.interfaces.Qos
        The publishers' offered QoS (``ros2 bag play`` offers the same).
    type_hash : str
        RIHS01 type description hash, ``"RIHS01_<64 hex digits>"``.
    """

    name: str
    msgtype: str
    offered_qos: tuple[Qos, ...]
    type_hash: str


def dump_qos_yaml(profiles: Sequence[Qos]) -> str:
    """Offered QoS profiles as the YAML text rosbag2 stores in an MCAP channel's metadata."""
    return yaml.dump(dump_qos_v9(list(profiles)), Dumper=_Dumper,
                     default_flow_style=False, sort_keys=False).strip()


def metadata_text(storage_file: str, topics: Sequence[TopicInfo], counts: Sequence[int],
                  start_ns: int, end_ns: int, custom_data: Mapping[str, str]) -> str:
    """The text of a ``metadata.yaml`` (rosbag2 version 9, MCAP storage, no compression).

    Parameters
    ----------
    storage_file : str
        Name of the MCAP file, relative to the bag directory.
    topics : sequence of TopicInfo
        Every topic of the bag.
    counts : sequence of int
        Messages per topic, in the order of `topics`.
    start_ns, end_ns : int
        Receive time of the first and last message, ns (ignored with no message).
    custom_data : mapping of str to str
        rosbag2's free key/value pairs.
    """
    total = int(sum(counts))
    start = int(start_ns) if total else 0
    duration = max(0, int(end_ns) - int(start_ns)) if total else 0
    info = {
        "version": BAG_VERSION,
        "storage_identifier": STORAGE_ID,
        "relative_file_paths": [storage_file],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.msgtype,
                                "serialization_format": SERIALIZATION_FORMAT,
                                "offered_qos_profiles": dump_qos_v9(list(t.offered_qos)),
                                "type_description_hash": t.type_hash},
             "message_count": int(count)}
            for t, count in zip(topics, counts)],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": storage_file, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": total}],
        "custom_data": dict(custom_data) or None,
        "ros_distro": "jazzy",
    }
    return yaml.dump({"rosbag2_bagfile_information": info}, Dumper=_Dumper,
                     default_flow_style=False, sort_keys=False, width=1000)


def write_metadata(bag: Path, text: str) -> None:
    """Replace ``bag/metadata.yaml`` by `text` atomically.

    A reader, or a SIGKILL, sees the old file or the new one, never a torn one.
    """
    target = Path(bag) / METADATA_FILE
    tmp = target.with_suffix(".yaml.tmp")
    tmp.write_text(text, "utf8")
    os.replace(tmp, target)


def load_metadata(bag: Path) -> dict | None:
    """The ``rosbag2_bagfile_information`` mapping of a bag, or None without metadata.yaml.

    Raises
    ------
    BagError
        The file exists but is no rosbag2 metadata.
    """
    path = Path(bag) / METADATA_FILE
    if not path.exists():
        return None
    try:
        document = yaml.load(path.read_text(), Loader=_Loader)
        return document["rosbag2_bagfile_information"]
    except Exception as error:
        raise BagError(f"{path}: not rosbag2 metadata ({error})") from error


def metadata_topics(metadata: dict | None) -> dict[str, str]:
    """``{topic: type}`` of every topic ``metadata.yaml`` lists (empty without one)."""
    return {entry["topic_metadata"]["name"]: entry["topic_metadata"]["type"]
            for entry in (metadata or {}).get("topics_with_message_count", [])}


def metadata_counts(metadata: dict | None) -> dict[str, int]:
    """``{topic: message_count}`` as ``metadata.yaml`` states them (empty without one)."""
    return {entry["topic_metadata"]["name"]: entry["message_count"]
            for entry in (metadata or {}).get("topics_with_message_count", [])}
