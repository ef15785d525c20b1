"""Sizing of the contraction iterations, eqs. (20)-(22) with ERRATA 2-4, in the goal frame.

Works on the goal-frame projected passive state ``(phi, v)`` (module doc of
:mod:`.iterative_steering`); the region is ``0 < phi < phi_d, v > 0``.
"""

from __future__ import annotations

import math
from typing import Optional

from uam_control.laws.steering import steering_command as sc
from uam_control.laws.steering.command import CommandPlan
from uam_control.laws.steering.goal import SteeringGoal
from uam_control.laws.steering.tuning import SteeringTuning

__all__ = ["ContractionPlanner"]


class ContractionPlanner:
    """Period and amplitude of an iteration, and the budget every command (20) obeys.

    Parameters
    ----------
    goal : SteeringGoal
    eta1, eta2 : float
        Contraction parameters of eqs. (21)-(22), already checked (ERRATA 3).
    tolerance, velocity_tolerance : float
        Goal tolerances (rad, rad/s); :meth:`ideal_iterations` stops at 1/5 of them.
    tuning : SteeringTuning
    acceleration_limit : float
        Budget for ``|a|`` (m/s^2).
    q1_limits : (float, float) or None
        Prism range (m); a command whose planned excursion leaves it is reduced.
    """

    def __init__(self, goal: SteeringGoal, eta1: float, eta2: float, tolerance: float,
                 velocity_tolerance: float, tuning: SteeringTuning, acceleration_limit: float,
                 q1_limits: Optional[tuple]):
        self.phi_d, self.q1d = goal.phi_d, goal.q1d
        self.eta1, self.eta2 = eta1, eta2
        self.rho1 = sc.position_contraction_factor(eta1, eta2)
        self.tolerance, self.velocity_tolerance = tolerance, velocity_tolerance
        self.period_min, self.period_max = tuning.period_min, tuning.period_max
        self.path_sine = tuning.amplitude_sine == "path"
        self.acceleration_limit = acceleration_limit
        self.excursion_limit = tuning.excursion_limit
        self.q1_limits = q1_limits

    def ideal_iterations(self, v0: float, k2: float, entry_margin: float):
        """The iterations ERRATA 3 predicts from the region entry ``entry_margin phi_d``
        at goal-frame speed ``v0`` (rad/s) with ``k2`` (m): list of ``(T_k, |A_k|,
        peak |a|)`` (s, m, m/s^2) until the passive errors are 1/5 of the tolerances (at
        most 200)."""
        e = (1.0 - entry_margin) * self.phi_d
        v = float(v0)
        out = []
        for _ in range(200):
            phi = self.phi_d - e
            T = (1.0 - self.eta1) * e / v
            s2 = sc.path_weighted_sin2(phi, v, T) if self.path_sine else math.sin(2.0 * phi)
            A = k2 * math.sqrt(T * (1.0 - self.eta2) * v / (sc.BETA * s2))
            out.append((T, A, A * sc.P_MAX / (T * T)))
            e *= self.rho1
            v *= self.eta2
            if e < 0.2 * self.tolerance and v < 0.2 * self.velocity_tolerance:
                break
        return out

    def amplitude_cap(self, T: float) -> float:
        """Largest ``|A|`` (m) of a command of period ``T`` (s): acceleration budget,
        excursion limit and prism range around q1d."""
        cap = min(self.acceleration_limit * T * T / sc.P_MAX, self.excursion_limit / sc.P2_MAX)
        if self.q1_limits is not None:
            lo, hi = self.q1_limits
            room = min(hi - self.q1d, self.q1d - lo)
            cap = min(cap, max(room, 0.0) / sc.P2_MAX)
        return cap

    def contractible(self, phi: float, v: float) -> bool:
        """Inside the open region with an admissible (possibly stretched) period."""
        if not (v > 0.0 and 0.0 < phi < self.phi_d):
            return False
        T = (1.0 - self.eta1) * (self.phi_d - phi) / v
        return 0.9 * (1.0 + self.eta2) * T >= self.period_min and T <= self.period_max

    def size(self, phi: float, v: float, q2: float, k2: float, gamma: float,
             first: bool):
        """The iteration from the sampled goal-frame state ``(phi, v)`` (q2 in rad for the
        sign of ``A``, ERRATA 2).

        Parameters
        ----------
        gamma : float
            Measured ratio of the previous iteration's q2 advance to ERRATA 3's
            ``T (v + dv/2)``; ``T_k`` is divided by it (1: no correction).
        first : bool
            First iteration of a contraction: one that would get less than 0.7 of its
            amplitude is not started (the passive joint is too fast).

        Returns
        -------
        (CommandPlan or None, str)
            The plan, or None and why not.
        """
        e = self.phi_d - phi
        T = (1.0 - self.eta1) * e / (gamma * v)                     # eq. (21)
        notes = []
        if gamma != 1.0:
            notes.append(f"T_k scaled by 1/{gamma:.3f} (measured advance of q2)")
        if T > self.period_max:
            return None, f"T_k = {T:.3g} s > period_max: passive joint too slow"
        dv = -(1.0 - self.eta2) * v                                 # ERRATA 2 target
        if T < self.period_min:
            # Stretch T and ask for the velocity change that still lands at rho1 e.
            Tn = self.period_min
            if Tn > 0.9 * (1.0 + self.eta2) * T:
                return None, f"T_k = {T:.3g} s < period_min and cannot be stretched"
            dv = 2.0 * ((1.0 - self.rho1) * e / Tn - v)
            notes.append(f"T_k = {T:.3g} s stretched to {Tn:.3g} s")
            T = Tn
        s2, A_abs, why_not = self._amplitude(phi, v, T, dv, k2)
        if why_not:
            return None, why_not
        cap = self.amplitude_cap(T)
        if A_abs > cap:
            if first and cap < 0.7 * A_abs:
                return None, (f"|A_1| = {A_abs:.3g} exceeds the budget {cap:.3g}: passive "
                              f"joint too fast to start contracting")
            notes.append(f"|A_k| = {A_abs:.3g} limited to {cap:.3g} by the acceleration/"
                         f"excursion budget: less velocity contraction")
            A_abs = cap
        return CommandPlan(T, sc.amplitude_sign(q2) * A_abs, s2, notes), ""

    def _amplitude(self, phi: float, v: float, T: float, dv: float, k2: float):
        """``(sin 2phi, |A|, why_not)`` of a command (20) of period ``T`` (s) that changes
        the goal-frame speed ``v`` by ``dv < 0`` (rad/s), ERRATA 2; ``why_not`` is "" unless
        the state is on a region boundary (ERRATA 4)."""
        s2 = sc.path_weighted_sin2(phi, v, T) if self.path_sine else math.sin(2.0 * phi)
        if not s2 > 1e-6:
            return s2, math.nan, f"sin 2q2k = {s2:.2e}: on a region boundary (ERRATA 4)"
        return s2, k2 * math.sqrt(T * (-dv) / (sc.BETA * s2)), ""

    def brake(self, phi: float, v: float, q2: float, k2: float, period_max: float):
        """A command (20) that stops the passive joint (``dv = -v``) within the position
        tolerance: the last maneuver when the sensors' noise leaves ``(phi, v)`` near the
        goal with ``v > 0`` too small for one more iteration (``T_k`` below
        ``period_min``, or past the goal).

        The period is ``tolerance / v`` within ``[period_min, period_max]`` (s), so that
        q2 advances by about ``T v / 2 <= tolerance / 2`` while it stops.

        Returns
        -------
        (CommandPlan or None, str)
            The plan, or None and why not.
        """
        if not v > 0.0:
            return None, "the passive joint moves away from q2d: no brake"
        T = min(max(self.tolerance / v, self.period_min), period_max)
        s2, A_abs, why_not = self._amplitude(phi, v, T, -v, k2)
        if why_not:
            return None, why_not
        if A_abs > self.amplitude_cap(T):
            return None, f"|A| = {A_abs:.3g} to brake exceeds the budget"
        return CommandPlan(T, sc.amplitude_sign(q2) * A_abs, s2,
                           [f"braking the residual q2' = {v:.1e} rad/s over {T:.3g} s"]), ""
