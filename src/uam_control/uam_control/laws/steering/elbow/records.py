"""Phases, maneuvers and the records elbow steering keeps (no rclpy).

:class:`Phase` values are the strings of ``ControlOutput.phase``; :class:`Maneuver` values
go to ``ControlOutput.extras["maneuver"]``. Both are ``StrEnum`` (compare equal to their
strings). Angles in rad, velocities in rad/s, times in s.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Optional

import numpy as np

__all__ = ["Phase", "Maneuver", "IterationRecord", "PulseRecord", "PhaseRecord"]


class Phase(StrEnum):
    """Phase of elbow steering."""

    ALIGNMENT = "alignment"
    TRANSITION = "transition"
    CONTRACTION = "contraction"
    HOLD = "hold"


class Maneuver(StrEnum):
    """What the law does within its phase."""

    PD = "pd"                            # PD on q1: alignment, hold
    COAST_REGION = "coast_to_region"     # PD on q1 (a ~ 0) until the contraction region
    COAST_WINDOW = "coast_to_window"     # PD on q1 until a quadrant where a pulse can act
    PULSE = "pulse"                      # one cyclic input sized to set q2'
    STEER = "steer"                      # one contraction iteration
    GIVE_UP = "give_up"                  # nothing admissible: PD on q1, note says why


@dataclass
class IterationRecord:
    """One contraction iteration.

    ``start``, ``target``, ``predicted`` and ``end`` are privileged coordinates
    ``z = (q1 - q1d, q1', q2 - q2d - gamma0 (q1 - q1d), q2' - gamma0 q1')``, shape (4,);
    norms are :meth:`.nilpotent.NilpotentApproximation.norm` with the settings' period.
    """

    index: int
    start_time: float
    period: float
    amplitude: float
    eta: float
    start: np.ndarray
    target: np.ndarray
    predicted: np.ndarray
    norm_start: float
    predicted_norm: float
    peak_effort_planned: float
    second_order: bool = False
    end_time: Optional[float] = None
    end: Optional[np.ndarray] = None
    norm_end: Optional[float] = None

    @property
    def predicted_ratio(self) -> float:
        """``N(predicted) / N(start)``."""
        return self.predicted_norm / self.norm_start if self.norm_start > 0.0 else 0.0

    @property
    def measured_ratio(self) -> Optional[float]:
        """``N(end) / N(start)``, None until the iteration ended."""
        if self.norm_end is None or self.norm_start == 0.0:
            return None
        return self.norm_end / self.norm_start


@dataclass
class PulseRecord:
    """One transition pulse (``q2'`` in rad/s)."""

    index: int
    start_time: float
    period: float
    amplitude: float
    q2_start: float
    velocity_start: float
    velocity_target: float
    velocity_predicted: float
    end_time: Optional[float] = None
    velocity_end: Optional[float] = None


@dataclass
class PhaseRecord:
    """A phase, when it started and ended (s; None while current), and why it started."""

    phase: Phase
    start: float
    note: str = ""
    end: Optional[float] = None
