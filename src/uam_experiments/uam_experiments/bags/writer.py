"""Write a rosbag2 bag (MCAP storage) that stays readable when its writer is killed.

A rosbag2 directory ``<bag>/metadata.yaml`` + ``<bag>/<bag>.mcap`` (metadata
version 9, ROS 2 Jazzy), written with the ``mcap`` package's public writer:

* messages go into MCAP chunks (no compression), each ended once it holds
  ``chunk_size`` bytes; :meth:`BagWriter.flush` ends the open chunk, hands
  the bytes to the kernel (they survive a SIGKILL, not a power cut: no
  fsync) and atomically rewrites ``metadata.yaml`` with the counts on disk.
  The schema and channel records (the message definitions, custom
  ``uam_msgs`` included) travel in the first chunk, so every message on disk
  has its definition before it; the topics are in ``metadata.yaml`` from
  :meth:`BagWriter.open` on;
* :meth:`BagWriter.close` writes the MCAP summary (schemas, channels,
  statistics, chunk and message indexes, which ``rosbags`` and rosbag2 read),
  the footer and the final ``metadata.yaml``.

Chunks rather than bare message records: receive times of different topics
need not be written in order, and ``rosbags`` reads a file without chunk
indexes only if they are ("Unindexed MCAP messages are not in timestamp
order"); with them it merges the chunks by time.

So a killed writer leaves a valid ``metadata.yaml`` (counts as of the last
flush) and an MCAP file whose every complete chunk is readable
(:func:`uam_experiments.bags.recovery.scan_mcap`): it loses at most what was
written since the last flush, or one chunk.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping, Sequence

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

from uam_experiments.bags.metadata import (SERIALIZATION_FORMAT, BagError, TopicInfo,
                                           dump_qos_yaml, metadata_text, write_metadata)
from uam_experiments.bags.typestore import make_typestore, stored_definition

#: Upper bound of a chunk's uncompressed size, bytes: what a SIGKILL may lose
#: besides the messages written since the last flush. rosbag2's default is 768 KiB;
#: smaller chunks lose less and cost an index entry each.
CHUNK_SIZE = 256 * 1024

__all__ = ["BagWriter", "CHUNK_SIZE", "offered_qos"]


def offered_qos(depth: int, transient_local: bool = False, reliable: bool = True) -> Qos:
    """A publisher's offered QoS as rosbag2 writes it into metadata.yaml.

    Parameters
    ----------
    depth : int
        KEEP_LAST history depth, messages.
    transient_local : bool
        Transient local (latched) instead of volatile durability.
    reliable : bool
        Reliable instead of best-effort reliability.
    """
    default = QosTime(0, 0)  # deadline, lifespan, lease: rmw's default (what rclpy offers)
    return Qos(QosHistory.KEEP_LAST, int(depth),
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               default, default, QosLiveliness.AUTOMATIC, default, False)


class BagWriter:
    """A rosbag2 bag (MCAP) that stays readable when its writer is killed.

    Usage::

        bag = BagWriter(path, typestore)
        joint_states = bag.add_topic("/joint_states", "sensor_msgs/msg/JointState",
                                     [offered_qos(100)])
        bag.open()                    # creates path, the MCAP file and metadata.yaml
        bag.write(joint_states, t_ns, raw_cdr_bytes)
        bag.flush()                   # periodically: data and metadata.yaml on disk
        bag.close()                   # summary, footer, final metadata.yaml

    Not thread-safe: one thread writes (other threads may read the counters).

    Parameters
    ----------
    path : path
        Bag directory to create; it must not exist or be empty.
    typestore : rosbags typestore, optional
        Knows every type to record (default: :func:`make_typestore`).
    custom_data : mapping of str to str, optional
        rosbag2's ``custom_data`` of metadata.yaml.
    chunk_size : int
        Largest uncompressed MCAP chunk, bytes (a flush ends a chunk sooner).
    """

    def __init__(self, path: str | os.PathLike, typestore=None,
                 custom_data: Mapping[str, str] | None = None, chunk_size: int = CHUNK_SIZE):
        self.path = Path(path)
        self.typestore = typestore if typestore is not None else make_typestore()
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.chunk_size = int(chunk_size)
        self._topics: list[TopicInfo] = []
        self._definitions: dict[str, tuple[str, str]] = {}  # msgtype -> (encoding, text)
        self._stream = None
        self._mcap: McapWriter | None = None
        self._channels: list[int] = []      # MCAP channel id, per topic index
        self.counts: list[int] = []          # messages written, per topic index
        self.flushed_counts: list[int] = []  # messages on disk as of the last flush
        self.payload_bytes = 0
        self.flushes = 0
        self.closed = False
        self._time_range = [2**63 - 1, 0]    # first, last receive time written, ns
        self._flushed_range = (0, 0)         # the same as of the last flush

    # -- set-up
    def add_topic(self, name: str, msgtype: str, offered_qos_profiles: Sequence[Qos] = ()) -> int:
        """Declare a topic before :meth:`open`; returns its index for :meth:`write`.

        Raises
        ------
        BagError
            After :meth:`open`, for a topic declared twice, or a type the
            typestore does not know.
        """
        if self._mcap is not None:
            raise BagError("add_topic after open")
        if name in self.topics:
            raise BagError(f"{name}: topic added twice")
        if msgtype not in self.typestore.fielddefs:
            raise BagError(f"{name}: message type {msgtype} is unknown to the typestore "
                           "(are its .msg files registered?)")
        if msgtype not in self._definitions:
            encoding, text, type_hash = stored_definition(self.typestore, msgtype)
            self._definitions[msgtype] = (encoding, text)
        else:
            type_hash = next(t.type_hash for t in self._topics if t.msgtype == msgtype)
        self._topics.append(TopicInfo(name, msgtype, tuple(offered_qos_profiles), type_hash))
        self.counts.append(0)
        self.flushed_counts.append(0)
        return len(self._topics) - 1

    @property
    def topics(self) -> list[str]:
        """Topic names, by topic index."""
        return [t.name for t in self._topics]

    @property
    def storage_path(self) -> Path:
        """The MCAP file, ``<bag>/<bag>.mcap``."""
        return self.path / f"{self.path.name}.mcap"

    def open(self) -> None:
        """Create the bag directory (must not exist or be empty) and its files.

        Raises
        ------
        BagError
            The directory exists and is not empty, or cannot be created.
        """
        if self._mcap is not None:
            raise BagError(f"{self.path}: already open")
        if self.path.exists() or self.path.is_symlink():
            if not self.path.is_dir() or any(self.path.iterdir()):
                raise BagError(f"{self.path} exists already and is not an empty directory, "
                               "not overwriting")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self._stream = open(self.storage_path, "xb")
        except OSError as error:
            raise BagError(f"cannot create {self.storage_path}: {error}") from error
        # No compression: the recorder's writer thread spends no time on it, and the
        # chunks of a killed bag read without a decompressor.
        writer = McapWriter(self._stream, chunk_size=self.chunk_size,
                            compression=CompressionType.NONE)
        try:
            writer.start(profile="ros2")
            schemas: dict[str, int] = {}
            for topic in self._topics:
                if topic.msgtype not in schemas:
                    encoding, text = self._definitions[topic.msgtype]
                    schemas[topic.msgtype] = writer.register_schema(topic.msgtype, encoding,
                                                                    text.encode())
                self._channels.append(writer.register_channel(
                    topic.name, SERIALIZATION_FORMAT, schemas[topic.msgtype],
                    metadata={"offered_qos_profiles": dump_qos_yaml(topic.offered_qos),
                              "topic_type_hash": topic.type_hash}))
            writer.flush()
            self._write_metadata()
            self._mcap = writer
        except OSError as error:
            self._stream.close()
            raise BagError(f"cannot write {self.path}: {error}") from error

    # -- data
    def write(self, topic_index: int, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message of topic `topic_index`, received at `timestamp_ns`.

        The message goes into the open chunk: on disk once the chunk ends (at
        ``chunk_size`` bytes) or at the next :meth:`flush`.
        """
        timestamp_ns = int(timestamp_ns)
        self._mcap.add_message(self._channels[topic_index], timestamp_ns, data,
                               publish_time=timestamp_ns)
        self.counts[topic_index] += 1
        self.payload_bytes += len(data)
        span = self._time_range
        if timestamp_ns < span[0]:
            span[0] = timestamp_ns
        if timestamp_ns > span[1]:
            span[1] = timestamp_ns

    def flush(self) -> None:
        """Put every message written so far on disk and rewrite metadata.yaml."""
        if self._mcap is None or self.closed:
            return
        self._mcap.flush()
        self.flushes += 1
        if self.flushed_counts != self.counts:
            self.flushed_counts = list(self.counts)
            self._flushed_range = tuple(self._time_range)
            self._write_metadata()

    def close(self) -> None:
        """Write the MCAP summary and footer and the final metadata.yaml (idempotent)."""
        if self._mcap is None or self.closed:
            return
        self.closed = True
        self._mcap.flush()
        self.flushed_counts = list(self.counts)
        self._flushed_range = tuple(self._time_range)
        text = self._metadata_text()
        # rosbag2 also keeps its metadata inside the MCAP file (``ros2 bag reindex``).
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": text})
        self._mcap.finish()
        self._stream.close()
        write_metadata(self.path, text)

    def abort(self) -> None:
        """Stop writing without a footer (the bag stays readable up to its last flush)."""
        if self._mcap is not None and not self.closed:
            self.closed = True
            self._stream.close()

    @property
    def bytes_on_disk(self) -> int:
        """Size of the MCAP file as the kernel has it (what a SIGKILL would leave), bytes."""
        try:
            return self.storage_path.stat().st_size
        except OSError:
            return 0

    @property
    def message_count(self) -> int:
        """Messages written, all topics."""
        return sum(self.counts)

    def _metadata_text(self) -> str:
        start, end = self._flushed_range
        return metadata_text(self.storage_path.name, self._topics, self.flushed_counts,
                             start, end, self.custom_data)

    def _write_metadata(self) -> None:
        write_metadata(self.path, self._metadata_text())
