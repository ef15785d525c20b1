"""Conversions between sim time in seconds and ``builtin_interfaces/Time``."""

from __future__ import annotations

from builtin_interfaces.msg import Time


def to_time(seconds: float) -> Time:
    """Sim time in s to builtin_interfaces/Time (exact for whole nanoseconds)."""
    nanoseconds = int(round(seconds * 1e9))
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def to_seconds(stamp) -> float:
    """builtin_interfaces/Time (or anything with ``sec``, ``nanosec``) to s."""
    return stamp.sec + stamp.nanosec * 1e-9
