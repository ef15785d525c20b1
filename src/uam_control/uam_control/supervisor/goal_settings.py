"""What a goal defaults to and when it counts as reached, declared once as parameters."""

from __future__ import annotations

from dataclasses import dataclass

from uam_common.settings import setting


@dataclass(frozen=True)
class GoalSettings:
    """``goal.*``: defaults for the fields a goal leaves at 0, and the settling test."""

    position_tolerance: float = setting("float", 1e-3, "m or rad",
                                        "default per-joint position tolerance of a goal",
                                        min=0.0, exclusive_min=True)
    velocity_tolerance: float = setting("float", 1e-3, "m/s or rad/s",
                                        "default per-joint velocity tolerance of a goal",
                                        min=0.0, exclusive_min=True)
    timeout: float = setting("float", 300.0, "s", "default /regulate timeout (sim time)",
                             min=0.0, exclusive_min=True)
    timeout_margin: float = setting("float", 20.0, "s",
                                    "default /track timeout = duration + this", min=0.0)
    settle_time: float = setting("float", 0.2, "s",
                                 "errors must stay within tolerance this long before success "
                                 "(with the law reporting that it is at its goal)", min=0.0)
    long_settle_time: float = setting("float", 5.0, "s",
                                      "within tolerance this long counts as success even if "
                                      "the law does not report done (noisy measurements)",
                                      min=0.0)


@dataclass(frozen=True)
class RegulateSettings:
    """``regulate_*``: the motion time of a /regulate goal's planned motion."""

    regulate_duration: float = setting("float", 4.0, "s",
                                       "/regulate by computed torque: motion time of its "
                                       "rest-to-rest quintic", min=0.0, exclusive_min=True)
    regulate_dfl_duration: float = setting("float", 10.0, "s",
                                           "/regulate by DFL ((XY)_a(RR)_u robot): motion time "
                                           "of the planned motion", min=0.0, exclusive_min=True)
    regulate_dfl_corrections: int = setting(
        "int", 3, "", "/regulate by DFL: when a motion ends off the goal (the passive links "
        "keep a residual drift that no base motion at rest removes), plan up to this many "
        "more from the state then", min=0, max=100)
    regulate_dfl_correction_wait: float = setting(
        "float", 0.5, "s", "/regulate by DFL: time out of tolerance after a motion ended "
        "before the next correction is planned", min=0.0, max=60.0)
