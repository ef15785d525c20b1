"""recorder_node: records the stack's topics into a rosbag2 bag (MCAP storage).

Design
------
* Raw subscriptions: the serialized CDR bytes go to the bag, nothing is
  deserialized. QoS: reliable, KEEP_LAST ``subscription_depth`` (1000),
  volatile, except ``/controller/command`` and ``/planned_trajectory``, which
  the stack latches: those are transient local, so the last message published
  before the recorder started is recorded too.
* Intake (``intake=poll``, default): an intake thread takes every available
  message from every subscription each ``poll_period`` (2 ms) with rclpy's
  subscription handle, bypassing the executor, whose per-message overhead
  (a wait set rebuilt for every wake-up) costs most of a core at 4 kHz of
  messages; the executor keeps the timer, the parameter services and the QoS
  events (incompatible QoS, message lost). ``intake=executor`` uses ordinary
  rclpy callbacks instead.
* Timestamps (the bag's receive time): ``stamp_source=node_clock`` (default)
  is the recorder's clock at reception, as ``ros2 bag record`` writes: under
  ``use_sim_time`` the sim time of the last ``/clock`` message received before
  the message (ordered by DDS reception timestamps, so exact however late the
  intake runs; ``intake=executor``: the node clock in the callback), else the
  DDS reception time (system clock). Messages received before the first
  ``/clock`` are stamped 0, as with rosbag2. ``stamp_source=system``: the DDS
  reception time, always (monotone in real time, independent of sim resets).
* Writing: the intake puts ``(topic, stamp, bytes)`` on a queue; a writer
  thread drains it into :class:`uam_experiments.bags.BagWriter`, so neither the
  intake nor the executor waits for the disk. A full queue (``max_queue``)
  drops and counts; DDS-level losses are counted from the message-lost event.
* SIGKILL: the writer thread ends the open MCAP chunk, flushes it to the kernel
  and rewrites ``metadata.yaml`` every ``flush_period`` (0.5 s, steady clock);
  the topics are in ``metadata.yaml`` from the start, the message definitions
  in the first chunk. A killed recorder loses at most about the last period
  (or one chunk, see :data:`uam_experiments.bags.writer.CHUNK_SIZE`);
  :func:`uam_experiments.bags.read_messages` reads the rest.
* SIGINT/SIGTERM: a last take, the queue drained, the MCAP summary and footer
  and the final ``metadata.yaml`` written, exit 0.
* ``/diagnostics`` every ``diagnostics_period`` (steady clock): messages per
  topic, queue depth, dropped and lost counts, bytes, bag path.
"""

from __future__ import annotations

import importlib
import queue
import struct
import sys
import threading
import time
from operator import itemgetter

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from uam_common.parameters import ParameterError
from uam_common.ros.diagnostics import ERROR, OK, WARN, diagnostic_array
from uam_common.ros.message_info import subscribe_with_info
from uam_common.ros.node_main import StartupError, run_node
from uam_common.ros.parameters import declare_parameters
from uam_common.ros.polled_subscription import polled_subscription
from uam_experiments.bags import BagError, BagWriter, make_typestore, offered_qos
from uam_experiments.recorder_parameters import (RECORDER_PARAMETERS, TOPICS_BY_NAME, TopicSpec,
                                                 resolve_output_dir, select_topics)

DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
_STOP = object()
#: Messages the writer thread writes between two looks at the flush clock.
_BATCH = 2000


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Name``."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def clock_nanoseconds(data: bytes) -> int:
    """The time in a serialized rosgraph_msgs/Clock (CDR: int32 sec, uint32 nanosec)."""
    sec, nanosec = struct.unpack_from("<iI" if data[1] else ">iI", data, 4)
    return sec * 1_000_000_000 + nanosec


def incompatibility(topic: TopicSpec, publisher_qos) -> str | None:
    """Why a publisher's QoS cannot match the recorder's subscription, or None."""
    if publisher_qos.reliability == ReliabilityPolicy.BEST_EFFORT:
        return "it is best effort, the recorder subscribes reliable"
    if topic.transient_local and publisher_qos.durability == DurabilityPolicy.VOLATILE:
        return "it is volatile, the recorder subscribes transient local"
    return None


def subscription_qos(topic: TopicSpec, depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if topic.transient_local
                                  else DurabilityPolicy.VOLATILE))


#: What the graph says of a publisher whose node discovery has not named yet.
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"


class RecorderNode(Node):
    def __init__(self):
        super().__init__("recorder_node")
        p = declare_parameters(self, RECORDER_PARAMETERS)
        try:
            topics = select_topics(p["topics"])
            path = resolve_output_dir(p["output_dir"])
            classes = [message_class(t.type) for t in topics]
            bag = BagWriter(path, make_typestore(),
                            custom_data={"recorder": "uam_experiments/recorder_node",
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
        self._sim_time = (p["stamp_source"] == "node_clock"
                          and bool(self.get_parameter("use_sim_time").value))
        self._intake_stop = threading.Event()
        self._polled: list[tuple[int | None, Subscription]] = []  # (topic index, sub)
        self._clock_index: int | None = None  # index in self._polled of the /clock sub
        self._sim_ns = 0  # intake=poll, sim time: the last /clock received

        self._thread = threading.Thread(target=self._run_writer, name="bag_writer", daemon=True)
        self._thread.start()
        subscribe = [(i, t, c) for i, (t, c) in enumerate(zip(topics, classes))]
        if self._sim_time and p["intake"] == "poll" and "/clock" not in [t.name for t in topics]:
            clock = TOPICS_BY_NAME["/clock"]  # for the stamps only, not recorded
            subscribe.append((None, clock, message_class(clock.type)))
        self._executor_subscriptions: list = []
        for index, topic, cls in subscribe:
            qos = subscription_qos(topic, p["subscription_depth"])
            if p["intake"] == "poll":
                if topic.name == "/clock":
                    self._clock_index = len(self._polled)
                self._polled.append((index, polled_subscription(self, cls, topic.name, qos)))
            else:
                events = SubscriptionEventCallbacks(
                    incompatible_qos=self._on_incompatible(topic),
                    message_lost=self._on_lost(index))
                self._executor_subscriptions.append((index, subscribe_with_info(
                    self, cls, topic.name, self._on_message(index), qos,
                    event_callbacks=events, raw=True)))
        self._reported_incompatible: set = set()
        self._intake = None
        if self._polled:
            self._intake = threading.Thread(target=self._run_intake, name="intake",
                                            daemon=True)
            self._intake.start()
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p["diagnostics_period"], self._on_diagnostics, clock=self._steady)
        self.get_logger().info(
            f"recorder_node is up: recording {len(topics)} topic(s) "
            f"({', '.join(t.name for t in topics)}) to {path} (MCAP, flush every "
            f"{p['flush_period']:g} s, {p['intake']} intake, receive stamps: "
            f"{'sim time' if self._sim_time else 'DDS reception time'})")

    # ------------------------------------------------------------ executor side
    def _on_message(self, index: int):
        """intake=executor: the rclpy callback of topic `index`."""
        put, size = self._queue.put, self._queue.qsize
        limit, dropped = self._max_queue, self.dropped
        clock = self.get_clock()
        sim_time = self._sim_time

        def on_message(data: bytes, info) -> None:
            if size() >= limit or self._closing:
                dropped[index] += 1
                return
            stamp = clock.now().nanoseconds if sim_time else info["received_timestamp"]
            put((index, stamp, data))
        return on_message

    # ------------------------------------------------------------ intake thread
    def _run_intake(self) -> None:
        try:
            self._take_until_stopped()
        except Exception as error:  # noqa: BLE001 - report, never die silently
            if self._intake_stop.is_set() or not self.context.ok():
                return  # shutting down
            self._failure = f"intake stopped: {type(error).__name__}: {error}"
            _log(self, "error", self._failure)

    def _take_until_stopped(self) -> None:
        """intake=poll: take everything every poll_period, in DDS reception order."""
        polled, clock_index = self._polled, self._clock_index
        put, size = self._queue.put, self._queue.qsize
        limit, dropped = self._max_queue, self.dropped
        period, stop = self.params["poll_period"], self._intake_stop
        sim_time = self._sim_time
        by_reception = itemgetter(0)
        lost = self.lost
        # Loss detection: while a topic has exactly one matched publisher, a jump in
        # its publication sequence numbers is a message DDS did not deliver.
        last_sequence: list = [None] * len(polled)
        while True:
            last_pass = stop.is_set()
            batch = []
            for k, (index, sub) in enumerate(polled):
                handle = sub.handle
                with handle:
                    if handle.get_publisher_count() != 1:
                        last_sequence[k] = None
                        single = False
                    else:
                        single = index is not None
                    while True:
                        taken = handle.take_message(sub.msg_type, True)
                        if taken is None:
                            break
                        info = taken[1]
                        batch.append((info["received_timestamp"], k, taken[0]))
                        if single:
                            sequence = info["publication_sequence_number"]
                            previous, last_sequence[k] = last_sequence[k], sequence
                            if (previous is not None and sequence is not None
                                    and sequence > previous + 1):
                                lost[index] += sequence - previous - 1
            if batch:
                batch.sort(key=by_reception)  # stable: per-topic order is kept
                for received, k, data in batch:
                    if k == clock_index and sim_time:
                        self._sim_ns = clock_nanoseconds(data)
                    index = polled[k][0]
                    if index is None:
                        continue
                    if size() >= limit:
                        dropped[index] += 1
                        continue
                    put((index, self._sim_ns if sim_time else received, data))
            if last_pass:
                return
            stop.wait(period)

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

    def _matched_subscriptions(self):
        """``(topic index, subscription)`` of every recorded topic."""
        if self._polled:
            return [(index, sub) for index, sub in self._polled if index is not None]
        return list(self._executor_subscriptions)

    def _check_publishers(self) -> None:
        """intake=poll, at each diagnostics tick: QoS compatibility and publisher counts."""
        for _, sub in self._polled:
            topic = TOPICS_BY_NAME[sub.topic]
            for info in self.get_publishers_info_by_topic(sub.topic):
                if info.node_name == UNKNOWN_NODE_NAME:
                    continue   # discovery has not told the node's name yet: a later tick
                reason = incompatibility(topic, info.qos_profile)
                key = (sub.topic, info.node_namespace, info.node_name, reason)
                if reason and key not in self._reported_incompatible:
                    self._reported_incompatible.add(key)
                    _log(self, "error", f"{sub.topic}: the publisher of node "
                                        f"'{info.node_namespace.rstrip('/')}/{info.node_name}' "
                                        f"cannot be recorded: {reason}")

    def _on_diagnostics(self) -> None:
        if self._polled:
            self._check_publishers()
        bag = self.bag
        depth = self._queue.qsize()
        self._queue_max_seen = max(self._queue_max_seen, depth)
        dropped, lost = sum(self.dropped), sum(self.lost)
        if self._failure:
            level, message = ERROR, f"writing failed: {self._failure}"
        elif self._reported_incompatible:
            level, message = WARN, (f"recording; {len(self._reported_incompatible)} "
                                    "publisher(s) with incompatible QoS not recorded")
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
                  "flushes": bag.flushes, "stamp_source": self.params["stamp_source"],
                  "intake": self.params["intake"],
                  "incompatible_publishers": len(self._reported_incompatible)}
        for i, topic in enumerate(self.topics):
            values[f"written {topic.name}"] = bag.counts[i]
        # Matched publishers per topic (what this node's DDS reader sees, not the graph):
        # an experiment starts its goal only once every topic has one, so that nothing
        # published at the start is lost to a late discovery.
        for index, sub in self._matched_subscriptions():
            with sub.handle:
                values[f"publishers {self.topics[index].name}"] = \
                    sub.handle.get_publisher_count()
        for i, topic in enumerate(self.topics):
            if self.dropped[i] or self.lost[i]:
                values[f"dropped {topic.name}"] = self.dropped[i]
                values[f"lost {topic.name}"] = self.lost[i]
        self.diag_pub.publish(diagnostic_array(self.get_clock().now().to_msg(),
                                               "uam_experiments: recorder_node", str(bag.path),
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
        self._intake_stop.set()
        if self._intake is not None:
            self._intake.join(timeout=5.0)  # after a last take of what DDS holds
        for _, subscription in self._polled:
            subscription.destroy()
        self._polled = []
        self._queue.put(_STOP)
        self._thread.join(timeout=5.0)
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
        # One call site per severity: rclpy refuses a change of severity at one call site
        # ("Logger severity cannot be changed between calls").
        logger = node.get_logger()
        if level == "error":
            logger.error(text)
        elif level == "warn":
            logger.warn(text)
        else:
            logger.info(text)
    else:
        print(f"[{level.upper()}] [{time.time():.9f}] [{node.get_name()}]: {text}",
              file=sys.stderr, flush=True)


def main(args=None):
    sys.exit(run_node(RecorderNode, args))


if __name__ == "__main__":
    main()
