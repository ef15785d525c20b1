"""Helpers for tests that talk to running nodes (test side of the ROS graph)."""

from __future__ import annotations

import time

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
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


class SimProgress:
    """How far the simulator has gone, from ``/clock``: call it for a count that grows
    with every new sim time seen.

    A lockstep run goes at the machine's pace, so a test waits while this grows
    (:func:`wait_progressing`) rather than for a fixed wall time. A count of changes of
    the stamp, not the stamp itself: a ``/sim/reset`` that sets the sim time back is
    still progress, and a lockstep simulator re-publishing the state it waits on (same
    stamp) is not.

    Parameters
    ----------
    node : rclpy.node.Node
        The test's node; ``/clock`` is subscribed to on it.

    Attributes
    ----------
    time : float or None
        The newest sim time seen, s (None before any).
    elapsed : float
        s of sim time seen going forward, summed across resets.
    """

    def __init__(self, node):
        self.time: float | None = None
        self.changes = 0
        self.elapsed = 0.0
        node.create_subscription(Clock, "/clock", self._on_clock, RELIABLE)

    def _on_clock(self, msg) -> None:
        t = seconds(msg.clock)
        if t != self.time:
            if self.time is not None and t > self.time:
                self.elapsed += t - self.time
            self.changes += 1
            self.time = t

    def after(self, sim_seconds: float):
        """``() -> bool``: true once ``sim_seconds`` more of sim time have been seen go by
        (a ``past`` for :func:`wait_progressing`, so that an event that never comes fails
        the wait instead of waiting while the run goes on forever)."""
        mark = self.elapsed + sim_seconds
        return lambda: self.elapsed > mark

    def __call__(self) -> int:
        return self.changes


def wait_progressing(spin_until, predicate, progress, what: str, stall: float = 30.0,
                     past=None, timeout: float = float("inf")) -> None:
    """Spin until ``predicate()`` holds, for as long as the run makes progress.

    Nothing here depends on the machine's speed: only a run whose ``progress()`` stood
    still for ``stall`` s of wall time has failed, or one that went past the point by
    which ``predicate`` had to hold (``past()`` true) and then did not bring it within
    another ``stall`` s (the time for a message already sent to arrive).

    Parameters
    ----------
    spin_until : callable
        ``spin_until(predicate, timeout) -> bool``, the ``ros_node`` fixture's.
    predicate : callable
        ``() -> bool``: what is waited for.
    progress : callable
        ``() -> comparable``: grows while the run advances (a sim time, a
        :class:`SimProgress` count).
    what : str
        What is waited for, for the failure message.
    stall : float
        s of wall time without progress that fail the wait.
    past : callable, optional
        ``() -> bool``: true once the run has gone past the point by which ``predicate``
        must hold (so that a missing event is a failure, not a slow machine).
    timeout : float
        s of wall time in all: a guard against a run that advances forever, not a
        bound on the machine's pace.

    Raises
    ------
    AssertionError
        Naming ``what`` and why the wait ended without it.
    """
    start = time.monotonic()
    seen, advanced = progress(), start
    while not predicate():
        if past is not None and past():
            assert spin_until(predicate, stall), \
                f"{what}: not done, and the run went past the point where it was due " \
                f"({progress()})"
            return
        spin_until(lambda: predicate() or (past is not None and past()), min(1.0, stall))
        now = time.monotonic()
        if progress() > seen:
            seen, advanced = progress(), now
        assert now - advanced < stall, f"{what}: not done, and no progress for {stall} s " \
                                       f"of wall time ({seen})"
        assert now - start < timeout, f"{what}: not done after {timeout} s ({seen})"
