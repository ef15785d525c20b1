"""Write and read rosbag2 bags (MCAP storage) with ``rosbags``; no rclpy.

Writing (:class:`BagWriter`, used by ``recorder_node``)
    A rosbag2 directory ``<bag>/metadata.yaml`` + ``<bag>/<bag>.mcap`` written
    with ``rosbags.rosbag2.Writer`` (metadata version 9, Jazzy), made
    SIGKILL-safe:

    * the schema and channel records (the message definitions, custom
      ``uam_msgs`` included) are written at the top of the MCAP data section,
      outside any chunk, as soon as the bag opens;
    * :meth:`BagWriter.flush` closes the open chunk, hands the bytes to the
      kernel (``flush``; they survive a SIGKILL, not a power cut: no fsync)
      and atomically rewrites ``metadata.yaml`` with the counts on disk;
    * :meth:`BagWriter.close` writes the MCAP summary and footer and the final
      ``metadata.yaml`` (rosbags' own).

    So a killed recorder leaves a valid ``metadata.yaml`` (counts as of the last
    flush) and an MCAP file that is complete up to its last whole chunk.

Reading (:func:`read_messages`, :func:`read_bag`, :func:`message_counts`, :func:`bag_summary`)
    A complete bag is read with ``rosbags.rosbag2.Reader`` (any storage and
    compression rosbag2 writes). ``rosbags`` refuses an MCAP file without its
    footer ("File end magic is invalid"), which is what a SIGKILL leaves; such
    a file is read by :func:`scan_mcap`, a linear scan of the MCAP records that
    stops at the first incomplete record: every message of every complete chunk
    is returned, nothing else.

    Messages are deserialized with a ``rosbags`` typestore built from the
    message definitions stored in the bag itself, so reading needs neither
    rclpy nor an installed ``uam_msgs``; the objects are ``rosbags`` dataclasses
    with the ROS field names (arrays of numbers as numpy arrays).
    ``deserialize="rclpy"`` returns real rclpy messages instead (it imports
    rclpy and needs the workspace sourced); ``deserialize=None`` returns bytes.

Timestamps are int nanoseconds: the receive time the recorder wrote.
"""

from __future__ import annotations

import importlib
import os
import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, NamedTuple, Sequence

import numpy as np
import yaml

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

MCAP_MAGIC = b"\x89MCAP0\r\n"
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
METADATA_FILE = "metadata.yaml"
BAG_VERSION = 9  # rosbag2 metadata version of ROS 2 Jazzy

__all__ = [
    "BagError", "BagMessage", "BagSummary", "BagWriter", "JointStateArrays", "McapScan",
    "bag_summary", "joint_state_arrays", "make_typestore", "message_counts", "offered_qos",
    "read_bag", "read_messages", "scan_mcap", "stamp_seconds",
]


class BagError(RuntimeError):
    """A bag cannot be written or read; the message says why."""


# ---------------------------------------------------------------- types

def _strip_comments(text: str) -> str:
    """Drop ``#`` comments, as rosidl does (``string LAW_IDLE=idle  # ...`` is ``'idle'``).

    rosbags keeps a trailing comment in a string constant's value; the
    definitions written to the bag are the cleaned ones.
    """
    lines = []
    for line in text.splitlines():
        if "#" in line:
            line = line[: line.index("#")]
        lines.append(line.rstrip())
    return "\n".join(lines) + "\n"


def _installed_msg_dirs(packages: Iterable[str]) -> dict[str, Path]:
    dirs: dict[str, Path] = {}
    try:
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
    except ImportError:  # pragma: no cover - ament_index_python ships with every ROS 2
        return dirs
    for package in packages:
        try:
            share = Path(get_package_share_directory(package))
        except (PackageNotFoundError, ValueError, LookupError):
            continue
        if (share / "msg").is_dir():
            dirs[package] = share / "msg"
    return dirs


def make_typestore(msg_dirs: Mapping[str, str | os.PathLike] | None = None):
    """A ``rosbags`` typestore with ROS 2 Jazzy's types plus our interfaces.

    Parameters
    ----------
    msg_dirs : mapping, optional
        ``{package: directory of its .msg files}``. Default: ``uam_msgs`` found
        through the ament index (``share/uam_msgs/msg`` of the sourced install).
        Every ``NAME.msg`` there is registered as ``package/msg/NAME``.

    Raises
    ------
    BagError
        If a given directory does not exist or a definition does not parse.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    if msg_dirs is None:
        msg_dirs = _installed_msg_dirs(["uam_msgs"])
    types: dict = {}
    for package, directory in msg_dirs.items():
        directory = Path(directory)
        if not directory.is_dir():
            raise BagError(f"message definitions of {package}: no directory {directory}")
        for path in sorted(directory.glob("*.msg")):
            name = f"{package}/msg/{path.stem}"
            try:
                types.update(get_types_from_msg(_strip_comments(path.read_text()), name))
            except Exception as error:  # rosbags raises its own parse errors
                raise BagError(f"cannot parse {path}: {error}") from error
    store.register(types)
    return store


def offered_qos(depth: int, transient_local: bool = False, reliable: bool = True) -> Qos:
    """A publisher's offered QoS as ``rosbags`` writes it into metadata.yaml."""
    default = QosTime(0, 0)  # deadline, lifespan, lease: rmw's default (what rclpy offers)
    return Qos(QosHistory.KEEP_LAST, int(depth),
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               default, default, QosLiveliness.AUTOMATIC, default, False)


# ---------------------------------------------------------------- writing

class _FlushingMcapWriter(McapWriter):
    """rosbags' MCAP storage writer plus the two operations SIGKILL-safety needs.

    Relies on ``McapWriter`` internals of rosbags 0.11.x (``chunk``,
    ``close_chunk``, ``bio``); the tests check the resulting files.
    """

    def hoist_definitions(self) -> None:
        """Move the schema and channel records written so far out of the open chunk."""
        if self.chunk.msgs or not self.chunk.bio.tell():
            return
        self.bio.write(self.chunk.bio.getvalue())
        self.chunk.bio = BytesIO()

    def flush(self) -> None:
        """Close the open chunk (if it holds messages) and pass everything to the kernel."""
        if self.chunk.msgs:
            self.close_chunk()
        self.bio.flush()


class _Writer(Writer):
    STORAGE_PLUGINS = {StoragePlugin.MCAP: _FlushingMcapWriter}


class BagWriter:
    """A rosbag2 bag (MCAP) that stays readable when its writer is killed.

    Usage::

        bag = BagWriter(path, typestore)
        joint_states = bag.add_topic("/joint_states", "sensor_msgs/msg/JointState",
                                     [offered_qos(100)])
        bag.open()                    # creates path, writes definitions and metadata.yaml
        bag.write(joint_states, t_ns, raw_cdr_bytes)
        bag.flush()                   # periodically: data and metadata.yaml on disk
        bag.close()                   # summary, footer, final metadata.yaml

    Not thread-safe: one thread writes.
    """

    def __init__(self, path: str | os.PathLike, typestore=None,
                 custom_data: Mapping[str, str] | None = None):
        self.path = Path(path)
        self.typestore = typestore if typestore is not None else make_typestore()
        self.custom_data = dict(custom_data or {})
        self._topics: list[tuple[str, str, list[Qos]]] = []
        self._writer: _Writer | None = None
        self._connections: list = []
        self.counts: list[int] = []        # messages written, per topic index
        self.flushed_counts: list[int] = []  # messages on disk (in closed chunks)
        self.payload_bytes = 0
        self.flushes = 0
        self.closed = False

    # -- set-up
    def add_topic(self, name: str, msgtype: str, offered_qos_profiles: Sequence[Qos] = ()) -> int:
        """Declare a topic before :meth:`open`; returns its index for :meth:`write`."""
        if self._writer is not None:
            raise BagError("add_topic after open")
        if msgtype not in self.typestore.fielddefs:
            raise BagError(f"{name}: message type {msgtype} is unknown to the typestore "
                           "(are its .msg files registered?)")
        self._topics.append((name, msgtype, list(offered_qos_profiles)))
        self.counts.append(0)
        self.flushed_counts.append(0)
        return len(self._topics) - 1

    @property
    def topics(self) -> list[str]:
        return [t[0] for t in self._topics]

    @property
    def storage_path(self) -> Path:
        return self.path / f"{self.path.name}.mcap"

    def open(self) -> None:
        """Create the bag directory (must not exist or be empty) and its files."""
        if self.path.is_dir() and not any(self.path.iterdir()):
            self.path.rmdir()  # rosbags creates the directory itself
        try:
            writer = _Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
            for key, value in self.custom_data.items():
                writer.set_custom_data(key, str(value))
            writer.open()
        except WriterError as error:
            raise BagError(str(error)) from error
        for name, msgtype, qos in self._topics:
            self._connections.append(writer.add_connection(
                name, msgtype, typestore=self.typestore, offered_qos_profiles=qos))
        self._writer = writer
        writer.storage.hoist_definitions()
        writer.storage.flush()
        self._write_metadata()

    # -- data
    def write(self, topic_index: int, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message received at `timestamp_ns`."""
        self._writer.write(self._connections[topic_index], int(timestamp_ns), data)
        self.counts[topic_index] += 1
        self.payload_bytes += len(data)

    def flush(self) -> None:
        """Put every message written so far on disk and rewrite metadata.yaml."""
        if self._writer is None or self.closed:
            return
        self._writer.storage.flush()
        self.flushes += 1
        if self.flushed_counts != self.counts:
            self.flushed_counts = list(self.counts)
            self._write_metadata()

    def close(self) -> None:
        """Write the MCAP summary and footer and the final metadata.yaml."""
        if self._writer is None or self.closed:
            return
        self.closed = True
        self._writer.close()
        self.flushed_counts = list(self.counts)

    def abort(self) -> None:
        """Stop writing without a footer (the bag stays readable up to its last flush)."""
        if self._writer is not None and not self.closed:
            self.closed = True
            self._writer.abort()

    @property
    def bytes_on_disk(self) -> int:
        """Size of the MCAP file as the kernel has it (what a SIGKILL would leave)."""
        try:
            return self.storage_path.stat().st_size
        except OSError:
            return 0

    @property
    def message_count(self) -> int:
        return sum(self.counts)

    def _write_metadata(self) -> None:
        """metadata.yaml as rosbags' Writer.close writes it, with the counts on disk."""
        writer = self._writer
        counts = self.flushed_counts
        start = writer.min_timestamp if sum(counts) else 0
        duration = max(0, writer.max_timestamp - writer.min_timestamp) if sum(counts) else 0
        name = self.storage_path.name
        info = {
            "version": BAG_VERSION,
            "storage_identifier": "mcap",
            "relative_file_paths": [name],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(counts),
            "topics_with_message_count": [
                {"topic_metadata": {"name": c.topic, "type": c.msgtype,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": dump_qos_v9(
                                        c.ext.offered_qos_profiles),
                                    "type_description_hash": c.digest},
                 "message_count": counts[i]}
                for i, c in enumerate(self._connections)],
            "compression_format": "",
            "compression_mode": "",
            "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": sum(counts)}],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": "rosbags",
        }
        text = yaml.dump({"rosbag2_bagfile_information": info}, Dumper=_Dumper,
                         default_flow_style=False, sort_keys=False, width=1000)
        target = self.path / METADATA_FILE
        tmp = target.with_suffix(".yaml.tmp")
        tmp.write_text(text, "utf8")
        os.replace(tmp, target)  # atomic: a reader (or a SIGKILL) sees the old or the new


# ---------------------------------------------------------------- MCAP scan

class McapScan(NamedTuple):
    """What a linear scan of one MCAP file found."""

    schemas: dict        # id -> (name, encoding, data)
    channels: dict       # id -> (topic, schema_id, message_encoding)
    messages: list       # (channel_id, log_time_ns, bytes), in file order
    complete: bool       # the footer and end magic are present
    end_offset: int      # bytes that formed whole records (where reading stopped)
    chunks: int          # complete chunks read


_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MSG_HEAD = struct.Struct("<HIQQ")


def _string(buf: memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    return bytes(buf[pos + 4: pos + 4 + n]).decode(), pos + 4 + n


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        try:
            from compression import zstd  # Python >= 3.14
        except ImportError:
            from backports import zstd
        return zstd.decompress(data)
    if compression == "lz4":
        from lz4.frame import decompress
        return decompress(data)
    raise BagError(f"unsupported MCAP chunk compression {compression!r}")


def _records(buf: memoryview) -> Iterator[tuple[int, memoryview, int]]:
    """(opcode, body, end offset) of each whole record; stops at a partial one."""
    pos, end = 0, len(buf)
    while pos + 9 <= end:
        op = buf[pos]
        (size,) = _U64.unpack_from(buf, pos + 1)
        if pos + 9 + size > end:
            return
        yield op, buf[pos + 9: pos + 9 + size], pos + 9 + size
        pos += 9 + size


def scan_mcap(path: str | os.PathLike) -> McapScan:
    """Read every schema, channel and message of an MCAP file by a linear scan.

    Works on files without summary or footer (a killed writer): reading stops
    at the first record that is not complete, so the messages of every
    complete chunk (and unchunked message) before it are returned. Chunks are
    decompressed (none, zstd, lz4) and their CRC checked when it is set.
    """
    data = Path(path).read_bytes()
    schemas: dict = {}
    channels: dict = {}
    messages: list = []
    if len(data) < len(MCAP_MAGIC) or data[: len(MCAP_MAGIC)] != MCAP_MAGIC:
        if MCAP_MAGIC.startswith(data):  # killed before (or while) writing the magic
            return McapScan(schemas, channels, messages, False, 0, 0)
        raise BagError(f"{path}: not an MCAP file")
    buf = memoryview(data)[len(MCAP_MAGIC):]
    complete, end_offset, chunks = False, 0, 0

    def handle(op: int, body: memoryview) -> None:
        if op == 0x03:  # Schema
            (sid,) = _U16.unpack_from(body, 0)
            name, pos = _string(body, 2)
            encoding, pos = _string(body, pos)
            (n,) = _U32.unpack_from(body, pos)
            schemas[sid] = (name, encoding, bytes(body[pos + 4: pos + 4 + n]).decode())
        elif op == 0x04:  # Channel
            cid, sid = struct.unpack_from("<HH", body, 0)
            topic, pos = _string(body, 4)
            encoding, pos = _string(body, pos)
            channels[cid] = (topic, sid, encoding)
        elif op == 0x05:  # Message
            cid, _seq, log_time, _pub = _MSG_HEAD.unpack_from(body, 0)
            messages.append((cid, log_time, bytes(body[_MSG_HEAD.size:])))

    for op, body, end in _records(buf):
        if op == 0x06:  # Chunk
            _start, _end, size, crc = struct.unpack_from("<QQQI", body, 0)
            compression, pos = _string(body, 28)
            (n,) = _U64.unpack_from(body, pos)
            try:
                inner = _decompress(bytes(body[pos + 8: pos + 8 + n]), compression, size)
            except BagError:
                raise
            except Exception:  # a damaged chunk: stop, keep what came before
                break
            if len(inner) != size or (crc and zlib.crc32(inner) != crc):
                break
            for inner_op, inner_body, _ in _records(memoryview(inner)):
                handle(inner_op, inner_body)
            chunks += 1
        elif op == 0x02:  # Footer
            end_offset = end
            complete = bytes(buf[end: end + len(MCAP_MAGIC)]) == MCAP_MAGIC
            break
        else:
            handle(op, body)
        end_offset = end
    return McapScan(schemas, channels, messages, complete, end_offset + len(MCAP_MAGIC), chunks)


# ---------------------------------------------------------------- reading

class BagMessage(NamedTuple):
    """One recorded message."""

    topic: str
    msgtype: str
    timestamp: int       # receive time written by the recorder, ns
    data: bytes          # the serialized (CDR) message
    msg: Any             # the deserialized message (None with deserialize=None)


@dataclass
class BagSummary:
    """What a bag directory holds, from its contents (not only metadata.yaml)."""

    path: Path
    complete: bool                      # every storage file has its summary and footer
    files: list[str]
    types: dict[str, str]               # topic -> type
    counts: dict[str, int]              # topic -> messages readable
    metadata_counts: dict[str, int]     # topic -> message_count in metadata.yaml
    start_ns: int | None
    end_ns: int | None
    reader: str                         # "rosbags" or "mcap-scan"


@dataclass
class _Raw:
    topics: dict[str, str] = field(default_factory=dict)       # topic -> type
    msgdefs: dict[str, tuple[str, str]] = field(default_factory=dict)  # type -> (fmt, text)
    records: list[tuple[str, str, int, bytes]] = field(default_factory=list)
    complete: bool = True
    files: list[str] = field(default_factory=list)
    reader: str = "rosbags"
    metadata: dict | None = None


def _load_metadata(bag: Path) -> dict | None:
    path = bag / METADATA_FILE
    if not path.exists():
        return None
    try:
        document = yaml.load(path.read_text(), Loader=_Loader)
        return document["rosbag2_bagfile_information"]
    except Exception as error:
        raise BagError(f"{path}: not rosbag2 metadata ({error})") from error


def _footers_present(bag: Path, metadata: dict) -> bool:
    """False when an MCAP file of the bag lacks its end magic (a killed writer)."""
    if metadata.get("storage_identifier") != "mcap":
        return True
    for name in metadata.get("relative_file_paths", []):
        path = bag / Path(name).name
        try:
            with open(path, "rb") as stream:
                stream.seek(0, os.SEEK_END)
                if stream.tell() < 2 * len(MCAP_MAGIC):
                    return False
                stream.seek(-len(MCAP_MAGIC), os.SEEK_END)
                if stream.read() != MCAP_MAGIC:
                    return False
        except OSError:
            return True  # let the reader report it
    return True


def _read_raw(bag_dir, topics: Iterable[str] | None) -> _Raw:
    bag = Path(bag_dir)
    if not bag.is_dir():
        raise BagError(f"{bag}: no such bag directory")
    wanted = None if topics is None else set(topics)
    out = _Raw(metadata=_load_metadata(bag))
    if out.metadata is not None and _footers_present(bag, out.metadata):
        try:
            with Reader(bag) as reader:
                out.files = [Path(p).name for p in out.metadata.get("relative_file_paths", [])]
                for c in reader.connections:
                    out.topics[c.topic] = c.msgtype
                    if c.msgdef.data:
                        out.msgdefs.setdefault(c.msgtype, (c.msgdef.format.name, c.msgdef.data))
                conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
                if conns:
                    out.records = [(c.topic, c.msgtype, t, bytes(d))
                                   for c, t, d in reader.messages(connections=conns)]
                return out
        except Exception as error:  # noqa: BLE001 - rosbags raises ReaderError, or a
            # TypeError/struct.error on some truncations: an MCAP file without footer
            # is scanned below; anything else is reported.
            if out.metadata.get("storage_identifier") != "mcap":
                raise BagError(f"{bag}: {error}") from error
    # Linear scan of the MCAP files the metadata lists (or that the directory holds).
    out = _Raw(metadata=out.metadata, complete=True, reader="mcap-scan")
    names = [Path(p).name for p in (out.metadata or {}).get("relative_file_paths", [])]
    if not names:
        names = sorted(p.name for p in bag.glob("*.mcap"))
    if not names:
        raise BagError(f"{bag}: no MCAP file")
    for name in names:
        path = bag / name
        if not path.exists():
            raise BagError(f"{bag}: storage file {name} listed in metadata.yaml is missing")
        scan = scan_mcap(path)
        out.files.append(name)
        out.complete &= scan.complete
        for cid, (topic, sid, encoding) in scan.channels.items():
            if sid in scan.schemas:
                msgtype, fmt, text = scan.schemas[sid]
                out.topics[topic] = msgtype
                if text:
                    out.msgdefs.setdefault(msgtype, ("IDL" if fmt.endswith("idl") else "MSG",
                                                     text))
        for cid, log_time, payload in scan.messages:
            channel = scan.channels.get(cid)
            if channel is None or channel[1] not in scan.schemas:
                continue
            topic = channel[0]
            if wanted is None or topic in wanted:
                out.records.append((topic, scan.schemas[channel[1]][0], log_time, payload))
    return out


def _bag_typestore(raw: _Raw):
    """A typestore from the definitions stored in the bag (AnyReader's approach)."""
    key = (tuple(sorted(raw.msgdefs.items())), tuple(sorted(set(raw.topics.values()))))
    store = _TYPESTORES.get(key)
    if store is None:
        if len(_TYPESTORES) > 32:
            _TYPESTORES.clear()
        store = _TYPESTORES[key] = _build_typestore(raw)
    return store


_TYPESTORES: dict = {}


def _build_typestore(raw: _Raw):
    store = get_typestore(Stores.EMPTY)
    types: dict = {}
    for msgtype, (fmt, text) in raw.msgdefs.items():
        if fmt == "MSG":
            types.update(get_types_from_msg(text, msgtype))
        else:
            separator = "=" * 80 + "\n"
            if text.startswith(f"{separator}IDL: "):
                for part in text.split(separator)[1:]:
                    types.update(get_types_from_idl(part.split("\n", 1)[1]))
            else:
                types.update(get_types_from_idl(text))
    missing = {t for t in raw.topics.values() if t not in types}
    if missing:  # a bag without definitions: fall back to Jazzy + installed uam_msgs
        default = make_typestore()
        types.update({k: v for k, v in default.fielddefs.items() if k not in types})
    store.register(types)
    return store


def _cdr_deserializer(store):
    """rosbags' CDR deserializer without its check that nothing follows the last field.

    DDS samples taken by a raw subscription end at the last field (plus CDR
    padding), but rclpy's ``serialize_message`` (rmw_fastrtps_cpp 8.4 here)
    returns a buffer of its size estimate, up to tens of bytes longer, and
    rclpy's ``deserialize_message`` ignores the rest; so does this.
    """
    def deserialize(data: bytes, msgtype: str):
        if len(data) < 4 or bytes(data[:2]) not in (b"\x00\x00", b"\x00\x01"):
            raise BagError("invalid or unsupported CDR encapsulation")
        msgdef = store.get_msgdef(msgtype)
        func = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
        msg, pos = func(memoryview(data)[4:], 0, msgdef.cls, store)
        if pos + 4 > len(data):
            raise BagError(f"{msgtype}: the data ends {pos + 4 - len(data)} bytes early")
        return msg
    return deserialize


def _rclpy_deserializer():
    from rclpy.serialization import deserialize_message  # noqa: lazy, optional
    classes: dict[str, type] = {}

    def deserialize(data: bytes, msgtype: str):
        cls = classes.get(msgtype)
        if cls is None:
            package, kind, name = msgtype.split("/")
            cls = getattr(importlib.import_module(f"{package}.{kind}"), name)
            classes[msgtype] = cls
        return deserialize_message(data, cls)
    return deserialize


def read_messages(bag_dir, topics: Iterable[str] | None = None,
                  deserialize: str | None = "rosbags") -> list[BagMessage]:
    """Every message of the bag (or of `topics`), deserialized.

    Parameters
    ----------
    bag_dir : path
        A rosbag2 directory. A bag whose writer was killed (MCAP without footer)
        is read up to its last complete chunk.
    topics : iterable of str, optional
        Only these topics (default: all).
    deserialize : {"rosbags", "rclpy", None}
        ``"rosbags"`` (default): rosbags dataclasses built from the definitions
        in the bag, no rclpy needed. ``"rclpy"``: rclpy message objects
        (``rclpy.serialization.deserialize_message``; needs the workspace
        sourced). ``None``: ``msg`` is None, use ``data``.

    Returns
    -------
    list of BagMessage
        In receive-time order for a complete bag (rosbags merges chunks by
        time), in file (= receive) order for a scanned one.

    Raises
    ------
    BagError
        No bag there, or a message that does not deserialize.
    """
    return _deserialized(_read_raw(bag_dir, topics), deserialize, bag_dir)


def _deserialized(raw: _Raw, deserialize: str | None, bag_dir) -> list[BagMessage]:
    if deserialize is None:
        return [BagMessage(t, m, ts, d, None) for t, m, ts, d in raw.records]
    if deserialize == "rosbags":
        func = _cdr_deserializer(_bag_typestore(raw))
    elif deserialize == "rclpy":
        func = _rclpy_deserializer()
    else:
        raise ValueError(f"deserialize: must be 'rosbags', 'rclpy' or None, got {deserialize!r}")
    out = []
    for topic, msgtype, timestamp, data in raw.records:
        try:
            msg = func(data, msgtype)
        except Exception as error:
            raise BagError(f"{bag_dir}: a {msgtype} message on {topic} at {timestamp} ns does "
                           f"not deserialize: {error}") from error
        out.append(BagMessage(topic, msgtype, timestamp, data, msg))
    return out


def read_bag(bag_dir, topics: Iterable[str] | None = None,
             deserialize: str | None = "rosbags") -> dict[str, list[tuple[int, Any]]]:
    """Per-topic lists of ``(receive_time_ns, msg)``, in order (see :func:`read_messages`).

    Every topic asked for (default: every topic recorded) is a key, with an
    empty list if it has no message. With ``deserialize=None`` the values are bytes.
    """
    raw = _read_raw(bag_dir, topics)
    out: dict[str, list[tuple[int, Any]]] = {
        t: [] for t in (raw.topics if topics is None else topics)}
    for m in _deserialized(raw, deserialize, bag_dir):
        out.setdefault(m.topic, []).append((m.timestamp, m.msg if deserialize else m.data))
    return out


def message_counts(bag_dir) -> dict[str, int]:
    """Messages per topic the bag really holds (counted in the storage, not metadata.yaml)."""
    return bag_summary(bag_dir).counts


def bag_summary(bag_dir) -> BagSummary:
    """Files, completeness, types and per-topic counts of a bag (no deserialization)."""
    raw = _read_raw(bag_dir, None)
    counts = {t: 0 for t in raw.topics}
    for topic, _, _, _ in raw.records:
        counts[topic] += 1
    meta_counts = {}
    for entry in (raw.metadata or {}).get("topics_with_message_count", []):
        meta_counts[entry["topic_metadata"]["name"]] = entry["message_count"]
    stamps = [r[2] for r in raw.records]
    return BagSummary(Path(bag_dir), raw.complete, raw.files, dict(raw.topics), counts,
                      meta_counts, min(stamps) if stamps else None,
                      max(stamps) if stamps else None, raw.reader)


# ---------------------------------------------------------------- extraction

def stamp_seconds(stamp) -> float:
    """builtin_interfaces/Time (rosbags or rclpy) in s."""
    return stamp.sec + stamp.nanosec * 1e-9


@dataclass
class JointStateArrays:
    """sensor_msgs/JointState messages as arrays, one row per message.

    Columns follow ``names``: every joint name seen, in first-seen order; a
    message without a joint (an effort command naming a subset) or without a
    field (no positions in a command) has NaN there.
    """

    receive_times: np.ndarray   # (m,) s, the bag timestamps
    stamps: np.ndarray          # (m,) s, header.stamp
    names: tuple[str, ...]
    positions: np.ndarray       # (m, n)
    velocities: np.ndarray      # (m, n)
    efforts: np.ndarray         # (m, n)

    def __len__(self) -> int:
        return len(self.receive_times)

    def column(self, name: str) -> int:
        return self.names.index(name)


def joint_state_arrays(source, topic: str = "/joint_states") -> JointStateArrays:
    """Arrays of a JointState topic.

    Parameters
    ----------
    source : path or sequence
        A bag directory (its `topic` is read), or a list of ``(receive_time_ns,
        msg)`` as :func:`read_bag` returns (rosbags or rclpy messages).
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
