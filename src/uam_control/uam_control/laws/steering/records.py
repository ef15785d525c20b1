"""Phases, maneuvers and the records iterative steering keeps of its commands and phases.

:class:`Phase` values are the strings published in ``/controller/status.phase`` (and read
by the supervisor's phase machine); :class:`Maneuver` values are published in
``ControlOutput.extras["maneuver"]``. Both are ``StrEnum``, so a member compares equal to
its string.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Optional

__all__ = ["Phase", "Maneuver", "IterationRecord", "PhaseRecord"]


class Phase(StrEnum):
    """Phase of iterative steering (module doc of :mod:`.iterative_steering`)."""

    ALIGNMENT = "alignment"
    TRANSITION = "transition"
    CONTRACTION = "contraction"
    REALIGNMENT = "realignment"
    HOLD = "hold"


class Maneuver(StrEnum):
    """What the law does within its phase."""

    PD = "pd"                           # PD (19) on q1: (re)alignment, hold
    COAST_REGION = "coast_to_region"    # a = 0 until the contraction region is entered
    COAST_WINDOW = "coast_to_window"    # a = 0 until a pulse can act (or the speed is right)
    PULSE = "pulse"                     # one command (20) sized for a change of q2'
    STEER = "steer"                     # one contraction iteration (20)-(22)
    WAIT = "wait"                       # uncontrollable equilibrium: q1 held
    SPIN = "spin_down"                  # q1' = kappa cos q2 brakes a spinning q2
    MEASURE = "measure"                 # a = 0 (PD on q1): the passive state averaged


@dataclass
class IterationRecord:
    """One open-loop command of the form (20): a contraction iteration or a pulse.

    Times in s, angles in rad, lengths in m. ``position_error = wrap(q2d - q2k)`` and
    ``velocity_error = -q2k'`` are the passive errors at the start (the paper's
    ``(q2d - q2(kT), -q2'(kT))``); the ``*_end`` fields are filled when the command ends.
    """

    kind: str                 # "contraction" or "pulse"
    index: int                # contraction iteration k = 1, 2, ... (pulses: their count)
    start_time: float
    period: float             # T_k
    amplitude: float          # A_k (m)
    q1k: float
    q1k_dot: float
    q2k: float
    q2k_dot: float
    position_error: float
    velocity_error: float
    q1_error: float           # q1d - q1k
    planned_velocity_change: float
    peak_acceleration: float  # |A| P_MAX / T^2
    in_hold: bool = False
    note: str = ""
    end_time: Optional[float] = None
    q1_end: Optional[float] = None
    q1_dot_end: Optional[float] = None
    q2_end: Optional[float] = None
    q2_dot_end: Optional[float] = None

    @property
    def velocity_ratio(self) -> Optional[float]:
        """``q2'(end) / q2k'`` (ERRATA 2: about eta2 for a contraction iteration)."""
        if self.q2_dot_end is None or self.q2k_dot == 0.0:
            return None
        return self.q2_dot_end / self.q2k_dot

    @property
    def position_ratio(self) -> Optional[float]:
        """Passive position error at the end over the one at the start (ERRATA 3: rho1)."""
        if self.q2_end is None or self.position_error == 0.0:
            return None
        return (self.position_error - (self.q2_end - self.q2k)) / self.position_error


@dataclass
class PhaseRecord:
    """A phase, when it started and ended (s; None while current), and why it started."""

    phase: Phase
    start: float
    note: str = ""
    end: Optional[float] = None
