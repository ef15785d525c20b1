"""Message types for bags: a ``rosbags`` typestore and CDR (de)serialisation; no rclpy.

Writing needs the definitions of every recorded type (ROS 2 Jazzy's plus the
workspace's ``uam_msgs``) to store them in the bag and to hash them;
reading builds its typestore from the definitions stored in the bag, so that
a bag reads without rclpy or an installed ``uam_msgs``.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from uam_experiments.bags.metadata import BagError

#: Separator rosbag2 puts between the IDL files of one type's ``ros2idl`` definition.
_IDL_SEPARATOR = "=" * 80 + "\n"

#: Decode ``(cdr_bytes, "pkg/msg/Name")`` to a message object.
Deserializer = Callable[[bytes, str], Any]


def strip_comments(text: str) -> str:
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


def installed_msg_dirs(packages: Iterable[str]) -> dict[str, Path]:
    """``{package: share/<package>/msg}`` of the `packages` the ament index finds."""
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
        msg_dirs = installed_msg_dirs(["uam_msgs"])
    types: dict = {}
    for package, directory in msg_dirs.items():
        directory = Path(directory)
        if not directory.is_dir():
            raise BagError(f"message definitions of {package}: no directory {directory}")
        for path in sorted(directory.glob("*.msg")):
            name = f"{package}/msg/{path.stem}"
            try:
                types.update(get_types_from_msg(strip_comments(path.read_text()), name))
            except Exception as error:  # rosbags raises its own parse errors
                raise BagError(f"cannot parse {path}: {error}") from error
    store.register(types)
    return store


def stored_definition(store, msgtype: str) -> tuple[str, str, str]:
    """What a bag stores of `msgtype`: ``(schema encoding, definition text, RIHS01 hash)``.

    The encoding is rosbag2's MCAP schema encoding, ``"ros2msg"`` or ``"ros2idl"``.
    """
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    encoding = "ros2idl" if text.startswith(f"{_IDL_SEPARATOR}IDL: ") else "ros2msg"
    return encoding, text, store.hash_rihs01(msgtype)


def typestore_from_definitions(definitions: Mapping[str, tuple[str, str]],
                               msgtypes: Iterable[str]):
    """A typestore from the definitions a bag stores (``rosbags.highlevel.AnyReader``'s way).

    Parameters
    ----------
    definitions : mapping
        ``{msgtype: (format, text)}``, format ``"MSG"`` or ``"IDL"``.
    msgtypes : iterable of str
        The types the bag's topics need; those without a stored definition
        come from :func:`make_typestore` (Jazzy plus the installed ``uam_msgs``).
    """
    key = (tuple(sorted(definitions.items())), tuple(sorted(set(msgtypes))))
    store = _TYPESTORES.get(key)
    if store is None:
        if len(_TYPESTORES) > 32:
            _TYPESTORES.clear()
        store = _TYPESTORES[key] = _build_typestore(definitions, key[1])
    return store


#: Typestores by the definitions they were built from: a session reads the same
#: kind of bag many times, and building one parses every definition.
_TYPESTORES: dict = {}


def _build_typestore(definitions: Mapping[str, tuple[str, str]], msgtypes: Iterable[str]):
    store = get_typestore(Stores.EMPTY)
    types: dict = {}
    for msgtype, (fmt, text) in definitions.items():
        if fmt == "MSG":
            types.update(get_types_from_msg(text, msgtype))
        elif text.startswith(f"{_IDL_SEPARATOR}IDL: "):
            for part in text.split(_IDL_SEPARATOR)[1:]:
                types.update(get_types_from_idl(part.split("\n", 1)[1]))
        else:
            types.update(get_types_from_idl(text))
    if any(t not in types for t in msgtypes):
        default = make_typestore()
        types.update({k: v for k, v in default.fielddefs.items() if k not in types})
    store.register(types)
    return store


def cdr_deserializer(store) -> Deserializer:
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


def rclpy_deserializer() -> Deserializer:
    """rclpy's ``deserialize_message`` with the message class found by type name.

    rclpy is imported here, not at the top: reading with ``rosbags`` objects
    must work where rclpy cannot be imported.
    """
    from rclpy.serialization import deserialize_message
    classes: dict[str, type] = {}

    def deserialize(data: bytes, msgtype: str):
        cls = classes.get(msgtype)
        if cls is None:
            package, kind, name = msgtype.split("/")
            cls = getattr(importlib.import_module(f"{package}.{kind}"), name)
            classes[msgtype] = cls
        return deserialize_message(data, cls)
    return deserialize
