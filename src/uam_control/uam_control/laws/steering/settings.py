"""Gains and tolerances of iterative steering (Sect. VII), declared once as parameters."""

from __future__ import annotations

from dataclasses import dataclass

from uam_common.settings import setting


@dataclass(frozen=True)
class SteeringSettings:
    """``steering.*``."""

    kp: float = setting("float", 36.0, "1/s^2", "alignment PD stiffness (eq. 19)",
                        min=0.0, exclusive_min=True)
    kd: float = setting("float", 12.0, "1/s", "alignment PD damping (eq. 19)",
                        min=0.0, exclusive_min=True)
    eta1: float = setting("float", 0.2, "",
                          "position contraction parameter of eq. (21) (ERRATA 3: eta1 <= "
                          "(3 eta2 - 1)/(1 + eta2))", min=0.0, exclusive_min=True, max=1.0)
    eta2: float = setting("float", 0.5, "",
                          "velocity contraction parameter of eq. (22) (ERRATA 3: eta2 > 1/3)",
                          min=0.0, exclusive_min=True, max=1.0)
    tolerance: float = setting("float", 1e-4, "m or rad",
                               "steering: done when every position error is below this",
                               min=0.0, exclusive_min=True)
    velocity_tolerance: float = setting("float", 2e-5, "m/s or rad/s",
                                        "steering: done when every velocity is below this",
                                        min=0.0, exclusive_min=True)
    adapt_k2: bool = setting("bool", True, "",
                             "steering: estimate k2 online from the passive joint's response "
                             "(robust to a model off by 10 %); false: the model's k2, as in "
                             "the paper")
    velocity_noise: float = setting("float", 1e-4, "m/s or rad/s",
                                    "steering: std of the measured velocities' noise; its "
                                    "decisions see velocities through a Kalman filter with "
                                    "the accelerations it commands (0: raw velocities)",
                                    min=0.0, max=1.0)
