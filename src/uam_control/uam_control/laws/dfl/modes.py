"""Modes and phases of the DFL law, as the strings ``/controller/status`` publishes."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["Mode", "Phase", "OpenLoopInput"]


class Mode(StrEnum):
    """What :class:`~.tracking_law.DFLTracking` does during the motion."""

    TRACKING = "tracking"     # eq. (18) feedback through the compensator
    OPEN_LOOP = "open_loop"   # a precomputed effort sequence, no feedback


class Phase(StrEnum):
    """``ControlOutput.phase`` of the DFL law (``ControllerStatus.phase``)."""

    WAITING = "waiting"              # before plan time 0
    TRACKING = "tracking"
    OPEN_LOOP = "open_loop"
    HOLD = "hold"                    # after T: PD on the base at the goal
    SINGULAR_HOLD = "singular_hold"  # c34 ~ 0 or a non-finite effort: braking the base
    TRACKING_LOST = "tracking_lost"  # a flat output too far from the plan: braking the base


class OpenLoopInput(StrEnum):
    """Effort sequence of the open loop (ERRATA 9)."""

    ZOH = "zoh"          # hold-consistent: the tracking law's efforts on the model
    SAMPLED = "sampled"  # the plan's PFL effort sampled at mid-period
