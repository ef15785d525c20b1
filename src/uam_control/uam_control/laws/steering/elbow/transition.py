"""Transition phase: bring the elbow into the contraction region (no rclpy).

The contraction region (:mod:`.nilpotent`) is the elbow approaching ``q2d`` from the
``sigma = sign(sin 2 q2d)`` side, i.e. moving with ``q2' < 0`` if ``sigma > 0``, within
the entry error of the goal. With ``q1`` held at ``q1d`` the elbow coasts at constant
speed (no ``q2'`` term in the reduced dynamics), so on the circle of ``q2`` it reaches the
region by itself once it moves toward it, in direction ``-sigma``. It should arrive at the
approach speed ``v*`` (the first iteration then fits the effort budget), but may cruise
faster before: the *speed schedule* asks for ``cruise_speed`` while the distance still to
go ``d`` exceeds ``d_brake``, and ``v*`` after. ``d_brake`` is the far edge of the last
window before the goal where a pulse can brake (``sin 2 q2`` of sign ``sigma``): the
goal's own quadrant if it leaves room for a brake pulse before the entry, else the
quadrant of the same sign half a turn before. :meth:`TransitionPlanner.decide` chooses
one step at each decision point, with ``w_des = -sigma v_des(d)``:

1. ``-sigma q2'`` within ``[0.6, 1.6] v_des``: coast (to ``d_brake`` or to the region);
2. else a pulse (:mod:`.pulses`) toward ``w_des`` is needed, with ``Delta q2'`` of sign
   ``s = sign(w_des - q2')``; pulses act only with the sign of ``sin 2 q2``, so
   - if the model predicts that a pulse here gets at least halfway to ``w_des`` (or,
     inside a window of sign ``s``, ``s sin 2 q2 >= sin(window_margin)``, 5 % of the
     way: a fast elbow is slowed over several windows): pulse now;
   - else if the elbow moves fast enough to reach the next window of sign ``s`` within
     ``coast_time_max``: coast to that window;
   - else kick: a pulse here, with the sign of this quadrant, of size ``v*`` (the elbow
     then moves toward a neighbouring quadrant, which has the other sign).

Every pulse is sized by shooting on the controller's reduced model; the outcome is
measured and the next step decided from it (a sampled feedback, like the contraction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from uam_control.laws.steering.elbow.nilpotent import NilpotentApproximation
from uam_control.laws.steering.elbow.pulses import (PulsePlan, PulsePlanner, in_window,
                                                    quadrant_sign)

__all__ = ["TransitionStep", "TransitionPlanner", "window_distance", "region_distance"]

_TWO_PI = 2.0 * math.pi


def window_distance(q2: float, direction: float, sign: float, margin: float) -> float:
    """Angle (rad, >= 0) the elbow must turn in ``direction`` (+1/-1) from ``q2`` to enter a
    window of ``sign`` (:func:`.pulses.in_window`)."""
    phi = (2.0 * q2) % _TWO_PI
    lo, hi = (margin, math.pi - margin) if sign > 0 else (math.pi + margin, _TWO_PI - margin)
    if lo <= phi <= hi:
        return 0.0
    if direction > 0:
        return ((lo - phi) % _TWO_PI) / 2.0
    return ((phi - hi) % _TWO_PI) / 2.0


def region_distance(approx: NilpotentApproximation, x3: float) -> float:
    """Angle (rad, in [0, 2 pi)) the elbow turns, moving toward the goal in direction
    ``-sigma``, from the wrapped error ``x3 = q2 - q2d`` to ``q2d``."""
    return (approx.sigma * x3) % _TWO_PI


@dataclass(frozen=True)
class TransitionStep:
    """What the transition does next.

    Attributes
    ----------
    kind : str
        ``"coast_to_region"``, ``"coast_to_window"``, ``"pulse"`` or ``"give_up"``.
    note : str
        Why (for ``ControlOutput.note``).
    pulse : PulsePlan or None
        For ``"pulse"``.
    window_sign : float
        For ``"coast_to_window"``: the sign of the window awaited.
    until : float
        For ``"coast_to_region"``: coast until the distance still to go
        (:func:`region_distance`) is at most this (rad).
    """

    kind: str
    note: str
    pulse: Optional[PulsePlan] = None
    window_sign: float = 0.0
    until: float = 0.0


class TransitionPlanner:
    """Decides the transition steps.

    Parameters
    ----------
    approx : NilpotentApproximation
        For the goal frame (``sigma``).
    pulses : PulsePlanner
    approach_speed : float
        ``v*`` (rad/s).
    cruise_speed : float
        Speed before the last brake window (rad/s; ``v*`` if lower).
    entry_error : float
        Region depth (rad).
    window_margin : float
        rad (:func:`.pulses.in_window`).
    coast_time_max : float
        Longest coast to a window before a kick is preferred (s).
    brake_length : float
        Angle a brake pulse needs (rad).
    """

    SPEED_BAND = (0.6, 1.6)
    #: Least fraction of the way to ``w*`` a pulse inside a window must get.
    MIN_PROGRESS = 0.05

    def __init__(self, approx: NilpotentApproximation, pulses: PulsePlanner,
                 approach_speed: float, cruise_speed: float, entry_error: float,
                 window_margin: float, coast_time_max: float, brake_length: float):
        self.approx, self.pulses = approx, pulses
        self.v_star = float(approach_speed)
        self.v_cruise = max(float(cruise_speed), self.v_star)
        self.entry_error = float(entry_error)
        self.margin = float(window_margin)
        self.coast_time_max = float(coast_time_max)
        self.d_brake = self._brake_distance(float(brake_length))

    def _brake_distance(self, length: float) -> float:
        """Far edge (distance to go, rad) of the last brake window before the entry."""
        ap, half = self.approx, 0.5 * self.margin
        # The goal's quadrant on the sigma side ends where 2 q2 reaches a multiple of pi.
        phi = (2.0 * ap.q2d) % math.pi
        d_b = 0.5 * ((math.pi - phi) if ap.sigma > 0 else phi)
        if d_b - half - self.entry_error >= length:
            return d_b - half
        return d_b + 0.5 * math.pi + 0.5 * math.pi - half

    def desired_speed(self, d: float) -> float:
        """``v_des`` (rad/s) at distance still to go ``d`` (rad)."""
        return self.v_cruise if d > self.d_brake else self.v_star

    @property
    def target_velocity(self) -> float:
        """``w* = -sigma v*`` (rad/s)."""
        return -self.approx.sigma * self.v_star

    def speed_ok(self, w: float, v_des: Optional[float] = None) -> bool:
        """The elbow moves toward the region at an admissible speed (``v*`` unless
        ``v_des`` is given)."""
        v = -self.approx.sigma * w
        lo, hi = self.SPEED_BAND
        vd = self.v_star if v_des is None else v_des
        return lo * vd <= v <= hi * vd

    def decide(self, x) -> TransitionStep:
        """The next step from error state ``x`` (shape (4,), ``x3`` wrapped)."""
        x = np.asarray(x, dtype=float)
        q2 = self.approx.q2d + float(x[2])
        w = float(x[3])
        d = region_distance(self.approx, float(x[2]))
        v_des = self.desired_speed(d)
        if self.speed_ok(w, v_des):
            until = self.d_brake if v_des > self.v_star else self.entry_error
            return TransitionStep("coast_to_region",
                                  f"coasting {d - until:.3g} rad at {abs(w):.3g} rad/s to "
                                  + ("the brake window" if v_des > self.v_star else
                                     "the contraction region"), until=until)
        wt = -self.approx.sigma * v_des
        s = 1.0 if wt > w else -1.0
        # A pulse toward w* right here, if the model says it gets at least halfway (the
        # shooting sees the elbow's whole path, including the excursion the shoulder's
        # motion causes, so this also works near a quadrant boundary) or, inside a window
        # of the right sign, any progress (a fast elbow is slowed over several windows).
        window = in_window(q2, s, self.margin)
        plan = self.pulses.plan(x, wt, min_progress=self.MIN_PROGRESS if window else 0.5)
        if plan is not None:
            return TransitionStep("pulse", f"pulse: q2' {w:.3g} -> {wt:.3g} rad/s "
                                  f"(predicted {plan.predicted_end[3]:.3g})", plan)
        direction = 1.0 if w > 0.0 else -1.0
        d = window_distance(q2, direction, s, self.margin)
        if abs(w) > 0.0 and d > 0.0 and d / abs(w) <= self.coast_time_max:
            return TransitionStep("coast_to_window",
                                  f"coasting {d:.3g} rad to a quadrant where a pulse can "
                                  f"{'raise' if s > 0 else 'lower'} q2'", window_sign=s)
        # Kick: a slow elbow far from a window gets moving with this quadrant's sign, toward
        # a neighbouring quadrant (which has the other sign).
        sq = quadrant_sign(q2)
        best = None
        for target in (w + sq * self.v_star, w - sq * self.v_star):
            plan = self.pulses.plan(x, target)
            if plan is not None and (best is None or abs(plan.predicted_end[3] - w)
                                     > abs(best.predicted_end[3] - w)):
                best = plan
            if best is not None and best.reached:
                break
        if best is not None:
            return TransitionStep("pulse", f"kick: q2' {w:.3g} -> {best.target_velocity:.3g} "
                                  f"rad/s (predicted {best.predicted_end[3]:.3g})", best)
        return TransitionStep("give_up", "transition: no admissible pulse changes q2' here "
                              "(elbow at rest on a quadrant boundary?)")
