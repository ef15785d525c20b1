"""The table of a sweep: one CSV row per case, appended as each case ends.

Axis values are written as JSON (a number as its repr, a list as ``[...]``), so they read
back as they were given; the other columns are numbers, text and ``True`` / ``False``.
A row is flushed as soon as its case ends: an interrupted sweep keeps every finished case,
and a rerun skips them (:func:`done_keys`).
"""

from __future__ import annotations

import csv
import json
import math
import os

from uam_common.parameters import ParameterError
from uam_experiments.sweeps.sweep_case import RESULT_COLUMNS

__all__ = ["columns", "done_keys", "append_row", "read_rows", "WORKER_ERROR"]

_TEXT = {"key", "experiment", "category", "why", "error", "isolated", "worker", "digest"}
#: ``why`` of a row whose case's worker failed (it died, the connection was lost)
WORKER_ERROR = "error (worker)"


def columns(axes) -> list[str]:
    """The table's header: key, experiment, category, the axes, then the results."""
    return [*RESULT_COLUMNS[:3], *axes, *RESULT_COLUMNS[3:]]


def _header(path: str) -> list[str]:
    with open(path, newline="", encoding="utf-8") as stream:
        return next(csv.reader(stream), [])


def done_keys(path: str, axes, digests: dict) -> set[str]:
    """Keys of the cases already in the table at ``path`` (none if there is no table):
    rows of the same case (``digests``: key -> :attr:`Case.digest`), except those of a
    case whose worker failed (``why`` "error (worker)...": run again).

    Raises
    ------
    ParameterError
        Naming ``--out`` when the table there was made by a sweep with other axes.
    """
    if not os.path.isfile(path) or os.path.getsize(path) == 0:
        return set()
    header = _header(path)
    if header != columns(axes):
        raise ParameterError("--out", f"{path} holds a sweep with columns {header}, this "
                                      f"one has {columns(axes)}: use another directory")
    return {row["key"] for row in read_rows(path)
            if row["digest"] == digests.get(row["key"])
            and not row["why"].startswith(WORKER_ERROR)}


def _cell(name: str, value, axes) -> str:
    if name in axes:
        return "" if value is None else json.dumps(value)
    if value is None:
        return "" if name in _TEXT else "nan"
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return str(value)


def append_row(path: str, row: dict, axes) -> None:
    """Append ``row`` (a dict from :func:`~uam_experiments.sweeps.sweep_case.run_case`)."""
    names = columns(axes)
    fresh = not os.path.isfile(path) or os.path.getsize(path) == 0
    if not fresh:
        with open(path, "rb") as stream:
            stream.seek(-1, os.SEEK_END)
            cut = stream.read(1) != b"\n"
    with open(path, "a", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        if fresh:
            writer.writerow(names)
        elif cut:            # a row cut short by a kill: it stays apart, unread
            stream.write("\r\n")
        writer.writerow([_cell(name, row.get(name), axes) for name in names])
        stream.flush()
        os.fsync(stream.fileno())


def _parse(name: str, text: str, axes):
    if name in axes:
        return json.loads(text) if text else None
    if name in _TEXT:
        return text
    if name == "success":
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


def read_rows(path: str) -> list[dict]:
    """Every row of the table, typed (axes as given, numbers as float, success as bool)."""
    with open(path, newline="", encoding="utf-8") as stream:
        reader = csv.DictReader(stream)
        known = set(RESULT_COLUMNS)
        axes = [n for n in (reader.fieldnames or []) if n not in known]
        # (a row cut short has missing fields, None: the case is not done)
        return [{name: _parse(name, text, axes) for name, text in row.items()}
                for row in reader if None not in row.values() and None not in row]
