"""Design constants of the iterative steering planner (not ROS parameters).

The gains and goal tolerances an operator sets are :class:`~.settings.SteeringSettings`
(``steering.*`` parameters). The constants here shape the planner itself: changing one
changes which maneuvers are chosen, so they are fixed for a deployment and set only by
tests and studies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from uam_control.laws.steering import steering_command as sc

__all__ = ["SteeringTuning", "positive", "checked_arguments"]


def positive(name: str, value) -> float:
    """``value`` as a finite float > 0; ValueError naming ``name`` otherwise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


def checked_arguments(settings, effort_limit, control_period, q1_limits):
    """The arguments of :class:`~.iterative_steering.IterativeSteering`, checked.

    Returns ``(kp, kd, eta1, eta2, tolerance, velocity_tolerance, effort_limit,
    control_period, q1_limits)`` as floats (``settings``: :class:`~.settings.
    SteeringSettings`); ValueError naming the first invalid one.
    """
    kp, kd = positive("kp", settings.kp), positive("kd", settings.kd)
    sc.validate_contraction_rates(settings.eta1, settings.eta2)
    tolerance = positive("tolerance", settings.tolerance)
    velocity_tolerance = positive("velocity_tolerance", settings.velocity_tolerance)
    effort_limit = positive("effort_limit", effort_limit)
    cp = float(control_period)
    if not (math.isfinite(cp) and cp >= 0.0):
        raise ValueError(f"control_period must be finite and >= 0, got {control_period!r}")
    if q1_limits is not None:
        lo, hi = (float(x) for x in q1_limits)
        if not lo < hi:
            raise ValueError(f"q1_limits must be (lo, hi) with lo < hi, got {q1_limits!r}")
        q1_limits = (lo, hi)
    return (kp, kd, float(settings.eta1), float(settings.eta2), tolerance, velocity_tolerance,
            effort_limit, cp, q1_limits)


@dataclass(frozen=True)
class SteeringTuning:
    """Planner constants of :class:`~.iterative_steering.IterativeSteering`.

    Checked on construction (ValueError naming the field).

    Attributes
    ----------
    align_tolerance, align_velocity_tolerance : float or None
        End of (re)alignment (m, m/s); None: ``tolerance / 2`` and ``velocity_tolerance``
        of the settings.
    realign_tolerance, realign_velocity_tolerance : float
        Re-alignment triggers at the end of a command (m, m/s); a deferred re-alignment is
        forced beyond 5x these.
    realign_time_fraction : float
        A re-alignment is done only if it fits in this fraction of the time q2 needs to
        reach q2d (otherwise it is deferred: the q1 offset does not disturb the reduced
        passive dynamics), and is cut short after it.
    realign_kp, realign_kd : float
        PD (19) gains of the re-alignment (1/s^2, 1/s; fast: ERRATA 5; the errors are
        ~1 mm, so the accelerations stay small). Used below 5 cm of error; above, the
        settings' (kp, kd).
    align_speed_limit : float
        PD (19) is applied as ``a = kd (clip(kp/kd (q1d - q1), +-limit) - q1')``, i.e. as
        is unless q1' would exceed the limit (m/s): a long alignment at full speed pumps
        the passive joint (dq2' ~ int sin(2 q2) q1'^2 dt). With 2.5 m/s the paper's 1 m
        alignment is limited only while the error exceeds 0.83 m (peak |a| 30 m/s^2).
    entry_margin : float
        Contraction starts at ``phi >= entry_margin * phi_d`` (ERRATA 4), in (0, 1).
    acceleration_limit : float or None
        Budget for ``|a|`` (m/s^2); None: ``0.8 effort_limit / (m1 + m2)``.
    excursion_limit : float
        Largest planned excursion ``|A| max|P2|`` of q1 during a command (m).
    period_nominal, period_min, period_max : float
        Wanted first ``T_k`` (sets the approach speed that pulses aim for), shortest and
        longest admissible iteration (s).
    pulse_period : float
        Duration of a transition pulse (s); shortened so that q2 moves at most 0.3 rad.
    pulse_window : float
        Pulses are given where ``|sin 2q2| >= pulse_window`` (leverage), in (0, 1).
    coast_time_max : float
        Longest coast accepted before a pulse is preferred (s).
    spin_speed : float
        Above this passive speed (rad/s) the transition brakes by making q1' follow
        ``kappa cos q2`` (a pulse would last only a fraction of a turn).
    travel_speed : float
        Least speed (rad/s) pulses aim for when a braking window still lies between the
        passive joint and the region (the approach speed is set there).
    hold_tolerance, hold_velocity_tolerance : float or None
        Leave hold beyond these (rad, rad/s); None: 5x the goal tolerances.
    amplitude_sine : {"path", "start"}
        ``"start"``: ``sin 2q2k`` in ``A_k`` exactly as ERRATA 2. ``"path"``: the mean of
        ``sin 2q2`` along the coasting path weighted by ``q1'^2``
        (:func:`.steering_command.path_weighted_sin2`); same formula to leading order, but
        it keeps the velocity contraction at eta2 when ``q2k' T_k`` is not small (first
        iterations) and keeps ``A_k`` finite near a region boundary. With ``"start"`` use
        ``entry_margin >= 0.4``: from 0.25 the first iteration of ERRATA 2's formula
        over-contracts q2' (ratio ~0) on the paper's example, and it reverses q2' below
        ~0.15 (tests/control/test_steering_errata.py, ERRATA 4).
    boundary_margin : float
        How far a goal on a quadrant boundary is moved inside (rad), < pi/8.
    measure_time : float
        With noisy sensors (``velocity_noise > 0``): s of coasting over which the passive
        state is averaged before each contraction decision near the goal.
    measure_below : float
        Near the goal means a projected q2 error below this many goal tolerances.
    """

    align_tolerance: Optional[float] = None
    align_velocity_tolerance: Optional[float] = None
    realign_tolerance: float = 1e-3
    realign_velocity_tolerance: float = 1e-3
    realign_time_fraction: float = 0.5
    realign_kp: float = 400.0
    realign_kd: float = 40.0
    align_speed_limit: float = 2.5
    entry_margin: float = 0.25
    acceleration_limit: Optional[float] = None
    excursion_limit: float = 2.0
    period_nominal: float = 2.0
    period_min: float = 0.1
    period_max: float = 15.0
    pulse_period: float = 1.5
    pulse_window: float = 0.5
    coast_time_max: float = 30.0
    spin_speed: float = 0.8
    travel_speed: float = 0.4
    hold_tolerance: Optional[float] = None
    hold_velocity_tolerance: Optional[float] = None
    amplitude_sine: str = "path"
    boundary_margin: float = 0.02
    measure_time: float = 0.15
    measure_below: float = 30.0

    def __post_init__(self):
        for name in ("realign_tolerance", "realign_velocity_tolerance", "realign_time_fraction",
                     "realign_kp", "realign_kd", "align_speed_limit", "excursion_limit",
                     "period_nominal", "period_min", "period_max", "pulse_period",
                     "coast_time_max", "spin_speed", "travel_speed", "boundary_margin",
                     "measure_time", "measure_below"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        for name in ("align_tolerance", "align_velocity_tolerance", "acceleration_limit",
                     "hold_tolerance", "hold_velocity_tolerance"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, positive(name, getattr(self, name)))
        for name in ("entry_margin", "pulse_window"):
            value = float(getattr(self, name))
            if not 0.0 < value < 1.0:
                raise ValueError(f"{name} must be in (0, 1), got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        if not self.period_min < self.period_nominal < self.period_max:
            raise ValueError("period_min < period_nominal < period_max is required")
        if self.amplitude_sine not in ("start", "path"):
            raise ValueError(f"amplitude_sine must be 'start' or 'path', "
                             f"got {self.amplitude_sine!r}")
        if self.boundary_margin >= math.pi / 8:
            raise ValueError(f"boundary_margin must be < pi/8, got {self.boundary_margin!r}")
