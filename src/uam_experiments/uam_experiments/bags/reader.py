"""Read rosbag2 bags, complete or cut short by a killed writer; no rclpy needed.

A complete bag is read with ``rosbags.rosbag2.Reader`` (any storage and
compression rosbag2 writes). An MCAP file without its footer, which is what a
SIGKILL leaves and what ``rosbags`` refuses, is read by
:func:`uam_experiments.bags.recovery.scan_mcap`: every message of every
complete chunk comes back; the topics come from the file and from
``metadata.yaml``, so a topic whose definition never reached the disk is
still listed (without messages).

Messages are deserialized with a ``rosbags`` typestore built from the message
definitions stored in the bag itself, so reading needs neither rclpy nor an
installed ``uam_msgs``; the objects are ``rosbags`` dataclasses with the ROS
field names (arrays of numbers as numpy arrays). ``deserialize="rclpy"``
returns real rclpy messages instead (it imports rclpy and needs the workspace
sourced); ``deserialize=None`` returns bytes.

Timestamps are int nanoseconds: the receive time the recorder wrote.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, NamedTuple

from rosbags.rosbag2 import Reader

from uam_experiments.bags.metadata import (STORAGE_ID, BagError, load_metadata, metadata_counts,
                                           metadata_topics)
from uam_experiments.bags.recovery import scan_mcap
from uam_experiments.bags.typestore import (cdr_deserializer, rclpy_deserializer,
                                            typestore_from_definitions)

MCAP_MAGIC = b"\x89MCAP0\r\n"

__all__ = ["BagMessage", "BagSummary", "bag_summary", "message_counts", "read_bag",
           "read_messages"]


class BagMessage(NamedTuple):
    """One recorded message.

    Attributes
    ----------
    topic : str
    msgtype : str
        ``package/msg/Name``.
    timestamp : int
        Receive time written by the recorder, ns.
    data : bytes
        The serialized (CDR) message.
    msg : object
        The deserialized message (None with ``deserialize=None``).
    """

    topic: str
    msgtype: str
    timestamp: int
    data: bytes
    msg: Any


@dataclass
class BagSummary:
    """What a bag directory holds, from its contents (not only metadata.yaml).

    Attributes
    ----------
    path : Path
    complete : bool
        Every storage file has its summary and footer.
    files : list of str
        Storage files read, names relative to `path`.
    types : dict
        ``{topic: type}``.
    counts : dict
        ``{topic: messages readable}``.
    metadata_counts : dict
        ``{topic: message_count in metadata.yaml}``.
    start_ns, end_ns : int or None
        First and last receive time, ns (None without messages).
    reader : str
        ``"rosbags"`` (complete bag) or ``"mcap-scan"`` (read by :func:`scan_mcap`).
    """

    path: Path
    complete: bool
    files: list[str]
    types: dict[str, str]
    counts: dict[str, int]
    metadata_counts: dict[str, int]
    start_ns: int | None
    end_ns: int | None
    reader: str


@dataclass
class _Raw:
    """A bag's serialized messages and what deserializing them needs."""

    topics: dict[str, str] = field(default_factory=dict)       # topic -> type
    msgdefs: dict[str, tuple[str, str]] = field(default_factory=dict)  # type -> (fmt, text)
    records: list[tuple[str, str, int, bytes]] = field(default_factory=list)
    complete: bool = True
    files: list[str] = field(default_factory=list)
    reader: str = "rosbags"
    metadata: dict | None = None


def _footers_present(bag: Path, metadata: dict) -> bool:
    """False when an MCAP file of the bag lacks its end magic (a killed writer)."""
    if metadata.get("storage_identifier") != STORAGE_ID:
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


def _read_with_rosbags(bag: Path, metadata: dict, wanted: set | None) -> _Raw:
    out = _Raw(metadata=metadata)
    with Reader(bag) as reader:
        out.files = [Path(p).name for p in metadata.get("relative_file_paths", [])]
        for c in reader.connections:
            out.topics[c.topic] = c.msgtype
            if c.msgdef.data:
                out.msgdefs.setdefault(c.msgtype, (c.msgdef.format.name, c.msgdef.data))
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if conns:
            out.records = [(c.topic, c.msgtype, t, bytes(d))
                           for c, t, d in reader.messages(connections=conns)]
    return out


def _read_with_scan(bag: Path, metadata: dict | None, wanted: set | None) -> _Raw:
    """Every MCAP file the metadata lists (or the directory holds), read linearly."""
    out = _Raw(metadata=metadata, complete=True, reader="mcap-scan")
    names = [Path(p).name for p in (metadata or {}).get("relative_file_paths", [])]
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
        for topic, sid, _ in scan.channels.values():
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
    # Topics whose definitions were still in the open chunk when the writer died.
    for topic, msgtype in metadata_topics(metadata).items():
        out.topics.setdefault(topic, msgtype)
    return out


def _read_raw(bag_dir, topics: Iterable[str] | None) -> _Raw:
    bag = Path(bag_dir)
    if not bag.is_dir():
        raise BagError(f"{bag}: no such bag directory")
    wanted = None if topics is None else set(topics)
    metadata = load_metadata(bag)
    if metadata is not None and _footers_present(bag, metadata):
        try:
            return _read_with_rosbags(bag, metadata, wanted)
        except Exception as error:  # noqa: BLE001 - rosbags raises ReaderError, or a
            # TypeError/struct.error on some truncations: an MCAP file is then read
            # linearly; anything else is reported.
            if metadata.get("storage_identifier") != STORAGE_ID:
                raise BagError(f"{bag}: {error}") from error
    return _read_with_scan(bag, metadata, wanted)


def _deserialized(raw: _Raw, deserialize: str | None, bag_dir) -> list[BagMessage]:
    if deserialize is None:
        return [BagMessage(t, m, ts, d, None) for t, m, ts, d in raw.records]
    if deserialize == "rosbags":
        func = cdr_deserializer(typestore_from_definitions(raw.msgdefs, raw.topics.values()))
    elif deserialize == "rclpy":
        func = rclpy_deserializer()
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
        time), in file (= write) order for a scanned one.

    Raises
    ------
    BagError
        No bag there, or a message that does not deserialize.
    """
    return _deserialized(_read_raw(bag_dir, topics), deserialize, bag_dir)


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
    stamps = [r[2] for r in raw.records]
    return BagSummary(Path(bag_dir), raw.complete, raw.files, dict(raw.topics), counts,
                      metadata_counts(raw.metadata), min(stamps) if stamps else None,
                      max(stamps) if stamps else None, raw.reader)
