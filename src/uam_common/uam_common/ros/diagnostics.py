"""Build diagnostic_msgs messages (shell helper shared by every node)."""

from __future__ import annotations

from typing import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


def diagnostic_array(stamp, name: str, hardware_id: str, level: int, message: str,
                     values: Mapping[str, object]) -> DiagnosticArray:
    """One DiagnosticArray holding one status, values rendered as strings."""
    status = DiagnosticStatus(level=level if isinstance(level, bytes) else bytes([level]), name=name, message=message,
                              hardware_id=hardware_id,
                              values=[KeyValue(key=str(k), value=_text(v))
                                      for k, v in values.items()])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array


def _text(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)
