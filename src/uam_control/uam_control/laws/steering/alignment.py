"""PD (19) on the prism: alignment, re-alignment (ERRATA 5), coasting and hold."""

from __future__ import annotations

import math

from uam_control.laws.steering.tuning import SteeringTuning

__all__ = ["AlignmentPD"]


class AlignmentPD:
    """PD (19) toward q1d and the tests that end or trigger a (re)alignment.

    Parameters
    ----------
    q1d : float
        Prism goal, m.
    kp, kd : float
        Alignment gains (1/s^2, 1/s).
    tuning : SteeringTuning
        Re-alignment gains and tolerances, speed limit.
    align_tolerance, align_velocity_tolerance : float
        End of the alignment (m, m/s).
    acceleration_limit : float
        Budget for ``|a|`` (m/s^2).
    """

    def __init__(self, q1d: float, kp: float, kd: float, tuning: SteeringTuning,
                 align_tolerance: float, align_velocity_tolerance: float,
                 acceleration_limit: float):
        self.q1d, self.kp, self.kd = q1d, kp, kd
        self.realign_kp, self.realign_kd = tuning.realign_kp, tuning.realign_kd
        self.speed_limit = tuning.align_speed_limit
        self.align_tolerance = align_tolerance
        self.align_velocity_tolerance = align_velocity_tolerance
        self.realign_tolerance = tuning.realign_tolerance
        self.realign_velocity_tolerance = tuning.realign_velocity_tolerance
        self.acceleration_limit = acceleration_limit
        # Settling time of the re-alignment PD to the align tolerances, ~6 / sqrt(kp)
        # when critically damped: whether a re-alignment fits before q2 reaches q2d.
        self.realign_duration = 6.0 / math.sqrt(self.realign_kp)
        # A PD phase that cannot reach the align tolerances (e.g. tick-level ripple while
        # q2 spins) ends after this (s), once within the re-alignment tolerances.
        self.time_max = 20.0 / math.sqrt(kp)

    def acceleration(self, q1: float, v1: float, realign: bool) -> float:
        """``a`` (m/s^2): the fast re-alignment gains for errors below 5 cm, else (kp, kd)
        with q1' limited to ``align_speed_limit``; |a| within the acceleration budget."""
        e = self.q1d - q1
        if realign and -0.05 < e < 0.05:
            a = self.realign_kp * e - self.realign_kd * v1
        else:
            vr = self.kp / self.kd * e
            lim = self.speed_limit
            if vr > lim:
                vr = lim
            elif vr < -lim:
                vr = -lim
            a = self.kd * (vr - v1)
        amax = self.acceleration_limit
        if a > amax:
            return amax
        if a < -amax:
            return -amax
        return a

    def misaligned(self, q1: float, v1: float) -> bool:
        """q1 off q1d beyond the re-alignment tolerances."""
        return (abs(q1 - self.q1d) > self.realign_tolerance
                or abs(v1) > self.realign_velocity_tolerance)

    def aligned(self, q1: float, v1: float, realign: bool = False) -> bool:
        """End of the (re)alignment."""
        if realign:
            # A re-alignment only has to stop the drift: the planner works on the projected
            # passive state, so a small q1 offset left over does not matter.
            return (abs(q1 - self.q1d) < 0.25 * self.realign_tolerance
                    and abs(v1) < 0.25 * self.realign_velocity_tolerance)
        return (abs(q1 - self.q1d) < self.align_tolerance
                and abs(v1) < self.align_velocity_tolerance)
