"""Angles on the circle: wrapping and joint-space errors that go the short way round."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

__all__ = ["wrap_angle", "wrap_angles", "joint_error"]


def wrap_angle(x: float) -> float:
    """``x`` (rad) wrapped to (-pi, pi]."""
    y = math.fmod(x + math.pi, 2.0 * math.pi)
    if y <= 0.0:
        y += 2.0 * math.pi
    return y - math.pi


def wrap_angles(x) -> np.ndarray:
    """Element-wise :func:`wrap_angle` of an array (rad), same shape."""
    y = np.fmod(np.asarray(x, dtype=float) + np.pi, 2.0 * np.pi)
    y = np.where(y <= 0.0, y + 2.0 * np.pi, y)
    return y - np.pi


def joint_error(goal, q, joint_types: Sequence[str]) -> np.ndarray:
    """``goal - q`` per joint (m or rad), hinges wrapped to (-pi, pi]; shape (n,)."""
    error = np.asarray(goal, dtype=float) - np.asarray(q, dtype=float)
    hinge = np.array([kind == "hinge" for kind in joint_types], dtype=bool)
    return np.where(hinge, wrap_angles(error), error)
