"""Helpers for tests that talk to running nodes (test side of the ROS graph)."""

from __future__ import annotations

import time

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def effort_command(stamp, names, efforts) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.effort = [float(e) for e in efforts]
    return msg


class StateLog:
    """Collects /joint_states messages as arrays."""

    def __init__(self):
        self.msgs = []
        self.received = []  # steady receive time of each message, s

    def __call__(self, msg):
        self.msgs.append(msg)
        self.received.append(time.monotonic())

    def longest_silence(self, after: float) -> float:
        """Longest gap between two receptions later than ``after`` (steady s)."""
        r = np.array([t for t in self.received if t >= after])
        return float(np.max(np.diff(r))) if len(r) > 1 else 0.0

    @property
    def times(self):
        return np.array([seconds(m.header.stamp) for m in self.msgs])

    @property
    def positions(self):
        return np.array([list(m.position) for m in self.msgs])

    @property
    def velocities(self):
        return np.array([list(m.velocity) for m in self.msgs])

    @property
    def efforts(self):
        return np.array([list(m.effort) for m in self.msgs])


def diagnostic_values(msg) -> dict:
    return {kv.key: kv.value for status in msg.status for kv in status.values}
