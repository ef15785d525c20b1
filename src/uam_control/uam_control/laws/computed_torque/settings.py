"""Gains of computed torque (fully actuated robots), declared once as parameters."""

from __future__ import annotations

from dataclasses import dataclass

from uam_common.settings import setting


@dataclass(frozen=True)
class ComputedTorqueSettings:
    """``computed_torque.*``."""

    kp: float = setting("float", 25.0, "1/s^2", "computed torque stiffness",
                        min=0.0, exclusive_min=True)
    kd: float = setting("float", 10.0, "1/s", "computed torque damping",
                        min=0.0, exclusive_min=True)
    tolerance: float = setting("float", 1e-3, "m or rad",
                               "computed torque: at the goal within this",
                               min=0.0, exclusive_min=True)
