"""Read an MCAP file its writer did not finish (SIGKILL): no summary, no footer.

``rosbags`` refuses such a file ("File end magic is invalid"); the ``mcap``
package's :class:`mcap.stream_reader.StreamReader` reads the records in file
order and needs neither summary nor footer. A killed writer leaves the file
cut anywhere, often inside a record: the stream reader then raises (end of
file, or a short fixed-size field) when it reaches that record, before
yielding any of it, and reading stops there. A chunk is read whole before
its records are yielded, so what comes back is every message of every
complete chunk (and every complete unchunked message), nothing else.
"""

from __future__ import annotations

import os
import struct
from typing import NamedTuple

from mcap.exceptions import InvalidMagic, McapError, UnsupportedCompressionError
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader

from uam_experiments.bags.metadata import BagError

__all__ = ["McapScan", "scan_mcap"]

#: What the stream reader raises at a record the file ends inside of (EndOfFile
#: is an McapError; a field cut short fails to unpack; a string cut inside a UTF-8
#: sequence fails to decode), or at a chunk whose bytes were damaged (CRC).
_TRUNCATED = (McapError, struct.error, UnicodeDecodeError, CRCValidationError)


class McapScan(NamedTuple):
    """What a linear read of one MCAP file found.

    Attributes
    ----------
    schemas : dict
        ``{schema id: (type name, encoding, definition text)}``.
    channels : dict
        ``{channel id: (topic, schema id, message encoding)}``.
    messages : list
        ``(channel id, log time in ns, serialized bytes)``, in file order.
    complete : bool
        The file has its footer and end magic (its writer finished it).
    """

    schemas: dict
    channels: dict
    messages: list
    complete: bool


def scan_mcap(path: str | os.PathLike) -> McapScan:
    """Every schema, channel and message of an MCAP file, read in file order.

    Works on files without summary or footer (a killed writer): reading stops
    at the first record that is not complete. Chunks are decompressed by the
    ``mcap`` package (none and lz4 here; zstd needs ``zstandard``) and their
    CRC checked when it is set.

    Raises
    ------
    BagError
        The file does not begin with the MCAP magic, or a chunk's compression
        is not supported.
    """
    schemas: dict = {}
    channels: dict = {}
    messages: list = []
    footer = False
    records = 0
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                records += 1
                if isinstance(record, Message):
                    messages.append((record.channel_id, record.log_time, record.data))
                elif isinstance(record, Channel):
                    channels[record.id] = (record.topic, record.schema_id,
                                           record.message_encoding)
                elif isinstance(record, Schema):
                    schemas[record.id] = (record.name, record.encoding,
                                          bytes(record.data).decode("utf-8", "replace"))
                elif isinstance(record, Footer):
                    footer = True
        except InvalidMagic as error:
            if not records:
                raise BagError(f"{path}: not an MCAP file") from error
            footer = False  # damaged after the footer: not a finished file
        except UnsupportedCompressionError as error:
            raise BagError(f"{path}: {error}") from error
        except _TRUNCATED:
            footer = False
    return McapScan(schemas, channels, messages, footer)
