"""Settings of DFL planning and tracking (Sect. VI), declared once as parameters."""

from __future__ import annotations

from dataclasses import dataclass

from uam_common.settings import setting

from .modes import OpenLoopInput

__all__ = ["DflSettings", "DEFAULT_POLE", "DEFAULT_XI_START", "DEFAULT_XI_GOAL",
           "DEFAULT_OPEN_LOOP_INPUT", "DEFAULT_TRACKING_ERROR_LIMIT"]


@dataclass(frozen=True)
class DflSettings:
    """``dfl.*``."""

    # pole 2: with a 5 cm initial base error the error is ~1e-5 m at T = 10 s, the
    # error's z'' transient stays below 0.005 m/s^2 (far from the xi1 = 0 singularity:
    # xi1 >= 0.14 on the paper's plan), and the pole is 500x slower than 1 kHz sampling.
    pole: float = setting("float", 2.0, "1/s",
                          "tracking law (18): all poles of each error chain at -pole",
                          min=0.0, exclusive_min=True, max=1000.0)
    # ERRATA 9's choice for the paper's example; it reproduces the +360 degree turn of
    # the last two links.
    compensator_start: tuple = setting("float_list", [0.4, 0.0, 0.0, 0.0],
                                       "m/s^2, m/s^3, m/s^4, m/s^5",
                                       "default (xi1, xi1', xi1'', xi1''') at t = 0 "
                                       "(ERRATA 8)", length=4)
    compensator_end: tuple = setting("float_list", [0.2, 0.0, 0.0, 0.0],
                                     "m/s^2, m/s^3, m/s^4, m/s^5",
                                     "default (xi1, ...) at t = T", length=4)
    # A model off by 0.5 % already leaves 3 cm of flat-output error on the paper's example
    # (2 %: 14 cm, 10 %: 0.7-1.1 m, and the motion never reaches its goal); the exact
    # model leaves 1e-5 m. Beyond this the law stops chasing a plan it cannot follow.
    tracking_error_limit: float = setting("float", 0.05, "m",
                                          "tracking law: give up (phase tracking_lost, "
                                          "base braked) when a flat output is this much "
                                          "farther from the plan than at the start; 0: "
                                          "never", min=0.0)
    open_loop_input: str = setting("str", OpenLoopInput.ZOH.value, "",
                                   "open loop: hold-consistent (zoh) or sampled plan effort",
                                   choices=tuple(m.value for m in OpenLoopInput))


_DECLARED = DflSettings()
#: The declared defaults, for callers without parameters (rad/s; m/s^2 ... m/s^5).
DEFAULT_POLE: float = _DECLARED.pole
DEFAULT_XI_START: tuple = _DECLARED.compensator_start
DEFAULT_XI_GOAL: tuple = _DECLARED.compensator_end
DEFAULT_OPEN_LOOP_INPUT: OpenLoopInput = OpenLoopInput(_DECLARED.open_loop_input)
DEFAULT_TRACKING_ERROR_LIMIT: float = _DECLARED.tracking_error_limit
