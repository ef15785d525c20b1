"""recorder_node: records the stack's topics into a rosbag2 bag (MCAP storage).

Design
------
* One raw subscription per topic (``raw=True``): the executor hands over the
  serialized CDR bytes, nothing is deserialized. QoS: reliable, KEEP_LAST
  ``subscription_depth`` (1000), volatile, except ``/controller/command`` and
  ``/planned_trajectory``, which the stack latches: those are transient local,
  so the last message published before the recorder started is recorded too.
* The callback only stamps the message and puts ``(topic, stamp, bytes)`` on a
  queue; a writer thread drains it into :class:`uam_control.bag_io.BagWriter`,
  so the executor never waits for the disk. A full queue (``max_queue``)
  drops and counts; DDS-level losses are counted from the message-lost event.
* Receive timestamps: ``stamp_source=node_clock`` (default) uses the node's
  clock, as ``ros2 bag record`` does: sim time under ``use_sim_time`` (so the
  bag lines up with ``/clock`` and the header stamps; messages received before
  the first ``/clock`` are stamped 0), system time otherwise.
  ``stamp_source=system`` always uses the wall clock (monotone in real time,
  independent of sim resets).
* SIGKILL: the writer thread closes the MCAP chunk, flushes it to the kernel
  and rewrites ``metadata.yaml`` every ``flush_period`` (0.5 s, steady clock);
  definitions are on disk from the start. A killed recorder loses at most the
  last period; :func:`uam_control.bag_io.read_messages` reads the rest.
* SIGINT/SIGTERM: the queue is drained, the MCAP summary and footer and the
  final ``metadata.yaml`` are written, exit 0.
* ``/diagnostics`` every ``diagnostics_period`` (steady clock): messages per
  topic, queue depth, dropped and lost counts, bytes, bag path.
"""

from __future__ import annotations

import importlib
import queue
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from uam_control.bag_io import BagError, BagWriter, make_typestore, offered_qos
from uam_control.recorder_parameters import (RECORDER_PARAMETERS, TopicSpec,
                                             resolve_output_dir, select_topics)
from uam_sim.node_main import StartupError, run_node
from uam_sim.parameters import ParameterError
from uam_sim.ros_diagnostics import ERROR, OK, WARN, diagnostic_array
from uam_sim.ros_parameters import declare_parameters

DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
_STOP = object()
#: Messages the writer thread writes between two looks at the flush clock.
_BATCH = 2000


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Name``."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def subscription_qos(topic: TopicSpec, depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if topic.transient_local
                                  else DurabilityPolicy.VOLATILE))


class RecorderNode(Node):
    def __init__(self):
        super().__init__("recorder_node")
        p = declare_parameters(self, RECORDER_PARAMETERS)
        try:
            topics = select_topics(p["topics"])
            path = resolve_output_dir(p["output_dir"])
            classes = [message_class(t.type) for t in topics]
            bag = BagWriter(path, make_typestore(),
                            custom_data={"recorder": "uam_control/recorder_node",
                                         "stamp_source": p["stamp_source"]})
            for t in topics:
                bag.add_topic(t.name, t.type, [offered_qos(t.depth, t.transient_local)])
        except ParameterError as error:
            raise StartupError(self.get_name(), str(error)) from error
        except (BagError, ImportError, AttributeError) as error:
            raise StartupError(self.get_name(), f"parameter 'topics': {error}") from error
        try:
            bag.open()
        except (BagError, OSError) as error:
            raise StartupError(self.get_name(), f"parameter 'output_dir': {error}") from error
        self.bag = bag
        self.params = p
        self.topics = topics
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._max_queue = p["max_queue"]
        self._queue_max_seen = 0
        self.dropped = [0] * len(topics)
        self.lost = [0] * len(topics)
        self._failure: str | None = None
        self._closing = False
        self._closed = False
        if p["stamp_source"] == "system":
            self._stamp = time.time_ns
        else:
            clock = self.get_clock()
            self._stamp = lambda: clock.now().nanoseconds

        self._thread = threading.Thread(target=self._run_writer, name="bag_writer", daemon=True)
        self._thread.start()
        for index, (topic, cls) in enumerate(zip(topics, classes)):
            events = SubscriptionEventCallbacks(
                incompatible_qos=self._on_incompatible(topic),
                message_lost=self._on_lost(index))
            self.create_subscription(cls, topic.name, self._on_message(index),
                                     subscription_qos(topic, p["subscription_depth"]),
                                     event_callbacks=events, raw=True)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p["diagnostics_period"], self._on_diagnostics, clock=self._steady)
        self.get_logger().info(
            f"recorder_node is up: recording {len(topics)} topic(s) "
            f"({', '.join(t.name for t in topics)}) to {path} (MCAP, flush every "
            f"{p['flush_period']:g} s, receive stamps from {p['stamp_source']})")

    # ------------------------------------------------------------ executor side
    def _on_message(self, index: int):
        put, size, stamp = self._queue.put, self._queue.qsize, self._stamp
        limit, dropped = self._max_queue, self.dropped

        def on_message(data: bytes) -> None:
            if size() >= limit or self._closing:
                dropped[index] += 1
                return
            put((index, stamp(), data))
        return on_message

    def _on_lost(self, index: int):
        def on_lost(status) -> None:
            self.lost[index] += status.total_count_change
            self.get_logger().warn(
                f"{self.topics[index].name}: DDS reports {status.total_count_change} "
                "message(s) lost before the recorder took them", throttle_duration_sec=1.0)
        return on_lost

    def _on_incompatible(self, topic: TopicSpec):
        def on_incompatible(status) -> None:
            self.get_logger().error(
                f"{topic.name}: a publisher's QoS is incompatible with the recorder's "
                f"(reliable{', transient local' if topic.transient_local else ''}); its "
                f"messages are not recorded (last policy kind {status.last_policy_kind})")
        return on_incompatible

    def _on_diagnostics(self) -> None:
        bag = self.bag
        depth = self._queue.qsize()
        self._queue_max_seen = max(self._queue_max_seen, depth)
        dropped, lost = sum(self.dropped), sum(self.lost)
        if self._failure:
            level, message = ERROR, f"writing failed: {self._failure}"
        elif dropped or lost:
            level, message = WARN, f"recording; {dropped} dropped, {lost} lost"
        else:
            level, message = OK, "recording"
        values = {"bag_path": str(bag.path), "storage_file": bag.storage_path.name,
                  "messages_written": bag.message_count,
                  "messages_on_disk": sum(bag.flushed_counts),
                  "queue_depth": depth, "queue_depth_max": self._queue_max_seen,
                  "dropped": dropped, "lost": lost,
                  "payload_bytes": bag.payload_bytes, "file_bytes": bag.bytes_on_disk,
                  "flushes": bag.flushes, "stamp_source": self.params["stamp_source"]}
        for i, topic in enumerate(self.topics):
            values[f"written {topic.name}"] = bag.counts[i]
        for i, topic in enumerate(self.topics):
            if self.dropped[i] or self.lost[i]:
                values[f"dropped {topic.name}"] = self.dropped[i]
                values[f"lost {topic.name}"] = self.lost[i]
        self.diag_pub.publish(diagnostic_array(self.get_clock().now().to_msg(),
                                               "uam_control: recorder_node", str(bag.path),
                                               level, message, values))

    # ------------------------------------------------------------ writer thread
    def _run_writer(self) -> None:
        q, bag = self._queue, self.bag
        period = self.params["flush_period"]
        next_flush = time.monotonic() + period
        stop = False
        while not stop:
            try:
                item = q.get(timeout=max(0.0, next_flush - time.monotonic()))
            except queue.Empty:
                item = None
            written = 0
            while item is not None:
                if item is _STOP:
                    stop = True
                    break
                self._write(*item)
                written += 1
                if written >= _BATCH:
                    self._queue_max_seen = max(self._queue_max_seen, q.qsize())
                    if time.monotonic() >= next_flush:
                        break
                try:
                    item = q.get_nowait()
                except queue.Empty:
                    item = None
            if stop or time.monotonic() >= next_flush:
                self._flush()
                next_flush = max(next_flush + period, time.monotonic() + 0.5 * period)

    def _write(self, index: int, stamp: int, data: bytes) -> None:
        if self._failure:
            self.dropped[index] += 1
            return
        try:
            self.bag.write(index, stamp, data)
        except Exception as error:  # noqa: BLE001 - a full disk must not kill the node
            self._fail(error)
            self.dropped[index] += 1

    def _flush(self) -> None:
        if self._failure:
            return
        try:
            self.bag.flush()
        except Exception as error:  # noqa: BLE001
            self._fail(error)

    def _fail(self, error: Exception) -> None:
        self._failure = f"{type(error).__name__}: {error}"
        self.get_logger().error(f"cannot write {self.bag.path}: {self._failure}; "
                                "further messages are dropped")

    # ------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Drain the queue, write summary, footer and final metadata.yaml (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._closing = True
        self._queue.put(_STOP)
        self._thread.join(timeout=10.0)
        bag = self.bag
        if self._thread.is_alive() or self._failure:
            bag.abort()
            summary = f"bag {bag.path} left without footer ({self._failure or 'writer stuck'})"
            _log(self, "error", summary)
            return
        try:
            bag.close()
        except Exception as error:  # noqa: BLE001
            _log(self, "error", f"cannot close {bag.path}: {error}")
            return
        counts = ", ".join(f"{t.name}: {bag.counts[i]}" for i, t in enumerate(self.topics))
        dropped, lost = sum(self.dropped), sum(self.lost)
        _log(self, "info", f"closed {bag.path}: {bag.message_count} messages ({counts}); "
                           f"{dropped} dropped, {lost} lost")


def _log(node: Node, level: str, text: str) -> None:
    """Log through rclpy, or to stderr once the context is shut down (SIGINT): rclpy
    would still print but complain that /rosout cannot be published."""
    if node.context.ok():
        getattr(node.get_logger(), level)(text)
    else:
        print(f"[{level.upper()}] [{time.time():.9f}] [{node.get_name()}]: {text}",
              file=sys.stderr, flush=True)


def main(args=None):
    sys.exit(run_node(RecorderNode, args))


if __name__ == "__main__":
    main()
