"""Gains, tolerances and design constants of elbow steering (no rclpy).

Declared with :func:`uam_common.settings.setting`, so that a node could expose them as
``elbow_steering.*`` parameters; checked on construction (ValueError naming the field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from uam_common.settings import setting

__all__ = ["ElbowSteeringSettings"]


@dataclass(frozen=True)
class ElbowSteeringSettings:
    """``elbow_steering.*``.

    The contraction period is not set directly: each iteration's ``T_k`` follows from
    the measured errors (:mod:`.contraction`). ``period`` fixes the approach speed the
    transition aims at, ``entry / tau*`` with ``tau* = period (1 + contraction) /
    (2 (1 - contraction))`` and ``entry`` the contraction's start error (``entry_error``
    or less, see :class:`~.elbow_steering.ElbowSteering`), so that every iteration lasts
    about ``period``.
    """

    kp: float = setting("float", 4.0, "1/s^2", "alignment/hold PD stiffness on q1",
                        min=0.0, exclusive_min=True)
    kd: float = setting("float", 4.0, "1/s", "alignment/hold PD damping on q1",
                        min=0.0, exclusive_min=True)
    align_speed: float = setting("float", 0.6, "rad/s", "PD on q1 is applied as a = kd "
                                 "(clip(kp/kd (q1d - q1), +-align_speed) - q1'): a fast "
                                 "alignment pumps the elbow (dq2' ~ int sin(2 q2) q1'^2 dt)",
                                 min=0.0, exclusive_min=True)
    period: float = setting("float", 1.2, "s",
                            "nominal contraction period T (sets the approach speed)",
                            min=0.0, exclusive_min=True)
    contraction: float = setting("float", 0.3, "",
                                 "eta: each iteration steers the approximation to eta times "
                                 "the passive error", min=0.0, max=0.95)
    entry_error: float = setting("float", 0.3, "rad",
                                 "the contraction starts within this passive position error "
                                 "(or 0.6 min(|tan q2d|, |cot q2d|) if smaller)",
                                 min=0.0, exclusive_min=True, max=1.5)
    cruise_speed: float = setting("float", 0.8, "rad/s", "transition: elbow speed before "
                                  "the last window where it can be braked to the approach "
                                  "speed", min=0.0, exclusive_min=True)
    pulse_period: float = setting("float", 1.5, "s", "longest transition pulse",
                                  min=0.0, exclusive_min=True)
    tolerance: float = setting("float", 1e-3, "rad", "done when every position error is "
                               "below this", min=0.0, exclusive_min=True)
    velocity_tolerance: float = setting("float", 1e-3, "rad/s", "done when every velocity "
                                        "is below this", min=0.0, exclusive_min=True)
    finish_fraction: float = setting("float", 0.01, "", "the contraction goes on until the "
                                     "passive errors are below this fraction of the "
                                     "tolerances (a residual q2' would carry q2 away)",
                                     min=0.0, exclusive_min=True, max=1.0)
    max_iterations: int = setting("int", 40, "", "contraction iterations before giving up",
                                  min=1)
    max_pulses: int = setting("int", 30, "", "transition pulses before giving up", min=0)
    effort_fraction: float = setting("float", 0.8, "", "plans use at most this fraction of "
                                     "the effort limit", min=0.0, exclusive_min=True, max=1.0)
    second_order: bool = setting("bool", True, "", "aim each iteration so that the "
                                 "predicted end (with the weight-3 and 4 terms the nilpotent "
                                 "approximation drops) is eta times the error; false: aim the "
                                 "approximation itself (first-order steering)")
    window_margin: float = setting("float", 0.5, "rad", "pulses only where |sin 2 q2| >= "
                                   "sin(window_margin)", min=0.0, exclusive_min=True, max=1.5)

    def __post_init__(self):
        for f in fields(self):
            spec = f.metadata["uam_parameter"]
            value = getattr(self, f.name)
            if spec["type"] == "bool":
                if not isinstance(value, bool):
                    raise ValueError(f"{f.name} must be a bool, got {value!r}")
                continue
            if spec["type"] == "int":
                if isinstance(value, bool) or not isinstance(value, int):
                    raise ValueError(f"{f.name} must be an integer, got {value!r}")
            else:
                try:
                    value = float(value)
                except (TypeError, ValueError):
                    raise ValueError(f"{f.name} must be a number, got {value!r}") from None
                if not math.isfinite(value):
                    raise ValueError(f"{f.name} must be finite, got {value!r}")
                object.__setattr__(self, f.name, value)
            lo, hi = spec.get("min"), spec.get("max")
            if lo is not None and (value < lo or (spec.get("exclusive_min") and value == lo)):
                op = ">" if spec.get("exclusive_min") else ">="
                raise ValueError(f"{f.name} must be {op} {lo}, got {value!r}")
            if hi is not None and value > hi:
                raise ValueError(f"{f.name} must be <= {hi}, got {value!r}")

    @property
    def approach_time(self) -> float:
        """``tau*`` (s): coasting time to the goal at which the first iteration lasts
        ``period``."""
        eta = self.contraction
        return self.period * (1.0 + eta) / (2.0 * (1.0 - eta))

