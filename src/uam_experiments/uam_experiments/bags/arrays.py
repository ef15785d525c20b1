"""Recorded messages as numpy arrays, for analysis and figures."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from uam_experiments.bags.metadata import BagError
from uam_experiments.bags.reader import read_bag

__all__ = ["JointStateArrays", "joint_state_arrays", "stamp_seconds"]


def stamp_seconds(stamp) -> float:
    """builtin_interfaces/Time (rosbags or rclpy) in s."""
    return stamp.sec + stamp.nanosec * 1e-9


@dataclass
class JointStateArrays:
    """sensor_msgs/JointState messages as arrays, one row per message.

    Columns follow ``names``: every joint name seen, in first-seen order; a
    message without a joint (an effort command naming a subset) or without a
    field (no positions in a command) has NaN there.

    Attributes
    ----------
    receive_times : ndarray, shape (m,)
        Bag timestamps (receive time), s.
    stamps : ndarray, shape (m,)
        ``header.stamp``, s.
    names : tuple of str, length n
        Joint names, the columns.
    positions : ndarray, shape (m, n)
        m or rad, by joint kind.
    velocities : ndarray, shape (m, n)
        m/s or rad/s.
    efforts : ndarray, shape (m, n)
        N or N m.
    """

    receive_times: np.ndarray
    stamps: np.ndarray
    names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray

    def __len__(self) -> int:
        return len(self.receive_times)

    def column(self, name: str) -> int:
        """Column index of joint `name`."""
        return self.names.index(name)


def joint_state_arrays(source, topic: str = "/joint_states") -> JointStateArrays:
    """Arrays of a JointState topic.

    Parameters
    ----------
    source : path or sequence
        A bag directory (its `topic` is read), or a list of ``(receive_time_ns,
        msg)`` as :func:`uam_experiments.bags.reader.read_bag` returns (rosbags
        or rclpy messages).
    topic : str
        The topic read from a bag directory.

    Raises
    ------
    BagError
        A message with a field of values whose length differs from its names'.
    """
    if isinstance(source, (str, os.PathLike)):
        records = read_bag(source, [topic]).get(topic, [])
    else:
        records = list(source)
    names: list[str] = []
    index: dict[str, int] = {}
    for _, msg in records:
        for name in msg.name:
            if name not in index:
                index[name] = len(names)
                names.append(name)
    m, n = len(records), len(names)
    arrays = {key: np.full((m, n), np.nan) for key in ("position", "velocity", "effort")}
    receive = np.empty(m)
    stamps = np.empty(m)
    for row, (t_ns, msg) in enumerate(records):
        receive[row] = t_ns * 1e-9
        stamps[row] = stamp_seconds(msg.header.stamp)
        cols = [index[name] for name in msg.name]
        for key, target in arrays.items():
            values = np.asarray(getattr(msg, key), dtype=float)
            if len(values) == len(cols):
                target[row, cols] = values
            elif len(values):
                raise BagError(f"{topic}: message {row} has {len(cols)} names but "
                               f"{len(values)} {key} values")
    return JointStateArrays(receive, stamps, tuple(names), arrays["position"],
                            arrays["velocity"], arrays["effort"])
