"""Gains of the safe laws (hold, brake), declared once as parameters."""

from __future__ import annotations

from dataclasses import dataclass

from uam_common.settings import setting


@dataclass(frozen=True)
class HoldSettings:
    """``hold.*``: PD hold of the actuated joints."""

    kp: float = setting("float", 100.0, "1/s^2", "hold: PD stiffness per unit mass",
                        min=0.0, exclusive_min=True)
    kd: float = setting("float", 20.0, "1/s", "hold: PD damping per unit mass",
                        min=0.0, exclusive_min=True)


@dataclass(frozen=True)
class BrakeSettings:
    """``brake.*``: damping of the actuated joints, the safe state."""

    damping: float = setting("float", 20.0, "N s/m or N m s/rad",
                             "brake (and fallback) damping", min=0.0)
