"""Settings of DFL planning and tracking (Sect. VI), declared once as parameters."""

from __future__ import annotations

from dataclasses import dataclass

from uam_common.settings import setting


@dataclass(frozen=True)
class DflSettings:
    """``dfl.*``."""

    pole: float = setting("float", 2.0, "1/s",
                          "tracking law (18): all poles of each error chain at -pole",
                          min=0.0, exclusive_min=True, max=1000.0)
    compensator_start: tuple = setting("float_list", [0.4, 0.0, 0.0, 0.0],
                                       "m/s^2, m/s^3, m/s^4, m/s^5",
                                       "default (xi1, xi1', xi1'', xi1''') at t = 0 "
                                       "(ERRATA 8)", length=4)
    compensator_end: tuple = setting("float_list", [0.2, 0.0, 0.0, 0.0],
                                     "m/s^2, m/s^3, m/s^4, m/s^5",
                                     "default (xi1, ...) at t = T", length=4)
    open_loop_input: str = setting("str", "zoh", "",
                                   "open loop: hold-consistent (zoh) or sampled plan effort",
                                   choices=("zoh", "sampled"))
