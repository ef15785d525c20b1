"""One contraction iteration: the cyclic input for ``eta e_k``, checked and predicted.

At the start of iteration ``k`` the law measures the error state, maps it to privileged
coordinates (:mod:`.nilpotent`) and asks the nilpotent approximation for the cyclic input
(:func:`.cyclic_input.steer`) that takes the effective passive errors ``(Z3, Z4)`` to
``eta (Z3, Z4)`` in one period and the shoulder back to ``(q1d, 0)``. The period follows
from the errors, ``T_k = 2 (1 - eta) tau_k / (1 + eta)`` with ``tau_k = -Z3 / Z4``;
the peak effort goes like ``p_k / tau_k^2`` (the reduced dynamics are invariant under
the time scaling ``t -> lambda t``, ``a -> a / lambda^2``). If the plan would exceed
the effort budget, smaller contraction factors are tried (the least effort is at
``eta = 0``: a smaller ``eta`` lengthens ``T_k``), then the iteration is refused (the
elbow is too fast: the transition slows it). :func:`.rate.predict_end_state` gives the
end state the analysis expects, recorded for comparison with the measured one; a plan
whose predicted end leaves the contraction region is not used.

Second-order steering (default). At the entry errors (0.3 rad) the dropped terms move
the end by up to half of ``eta e_k`` and turn the ratio ``p / v`` (for ``q2d = -2`` the
first iteration ends with ``p`` at 0.14 and ``v`` at 0.49 of their start values), so the
next period would be 3.4x shorter and the effort 1.7x higher. Aiming the approximation so
that the *predicted* end (:func:`.rate.predict_end_state`) is ``eta e_k`` (Newton on the
aim, about ``eta e_k - D3 - D4``) lands the arm on ``eta e_k`` up to ``O(eps^5)``: the
ray, hence ``T_k``, is kept.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from uam_control.laws.steering.elbow.cyclic_input import (CyclicInput, SteeringInfeasible,
                                                          steer)
from uam_control.laws.steering.elbow.nilpotent import NilpotentApproximation
from uam_control.laws.steering.elbow.rate import Prediction, predict_end_state
from uam_control.laws.steering.elbow.reduced import ReducedDynamics

__all__ = ["IterationPlan", "ContractionPlanner", "nominal_trajectory", "nominal_peak_effort",
           "passive_excursion"]

_EFFORT_GRID = 257


@dataclass(frozen=True)
class IterationPlan:
    """A planned contraction iteration.

    Attributes
    ----------
    cycle : CyclicInput
    eta : float
        Contraction factor asked of the approximation (may be below the setting when the
        effort budget required it).
    z0 : ndarray, shape (4,)
        Start in privileged coordinates.
    target : ndarray, shape (4,)
        ``(0, 0, eta Z3, eta Z4)``: where the approximation ends.
    prediction : Prediction
        Where the analysis expects the arm to end.
    peak_effort : float
        ``max |tau1|`` along the approximation's motion (N m).
    second_order : bool
        The aim was corrected for the dropped terms (else: first-order steering).
    """

    cycle: CyclicInput
    eta: float
    z0: np.ndarray
    target: np.ndarray
    prediction: Prediction
    peak_effort: float
    second_order: bool = False


def nominal_trajectory(approx: NilpotentApproximation, z0, cycle: CyclicInput,
                       points: int = _EFFORT_GRID):
    """``(t, x, a)``: the approximation's motion from ``z0`` under ``cycle`` in error
    coordinates, ``x`` of shape (4, points) (rad, rad/s), ``a`` (rad/s^2)."""
    z0 = np.asarray(z0, dtype=float)
    t = np.linspace(0.0, cycle.T, int(points))
    h = t[1] - t[0]
    z1, z2, a = cycle.position(t), cycle.velocity(t), cycle.acceleration(t)
    sq = z2 * z2
    cum = np.concatenate([[0.0], np.cumsum(0.5 * h * (sq[1:] + sq[:-1]))])
    z4 = z0[3] + approx.K * (z1 * z2 - z0[0] * z0[1]) + approx.kappa * cum
    z3 = z0[2] + np.concatenate([[0.0], np.cumsum(0.5 * h * (z4[1:] + z4[:-1]))])
    return t, approx.from_privileged(np.array([z1, z2, z3, z4])), a


def nominal_peak_effort(approx: NilpotentApproximation, reduced: ReducedDynamics, z0,
                        cycle: CyclicInput) -> float:
    """``max |tau1|`` (N m) along the approximation's motion from ``z0`` under ``cycle``,
    mapped back to joint coordinates."""
    _, x, a = nominal_trajectory(approx, z0, cycle)
    tau = reduced.efforts(approx.q2d + x[2], x[1], x[3], a)
    return float(np.abs(tau).max())


def passive_excursion(approx: NilpotentApproximation, p: float, eta: float) -> float:
    """``max |q2 - q2d|`` (rad) along the approximation's motion of the iteration that
    steers ``(p, p / tau)`` to ``eta`` times it (independent of ``tau``: the reduced
    dynamics are invariant under time scaling). It grows like ``sqrt(p / |kappa|)``
    through the shoulder's excursion ``gamma0 (q1 - q1d)``."""
    sg = approx.sigma
    z0 = np.array([0.0, 0.0, sg * p, -sg * p])
    cyc = steer(approx, z0, (eta * z0[2], eta * z0[3]))
    return float(np.abs(nominal_trajectory(approx, z0, cyc)[1][2]).max())


class ContractionPlanner:
    """Plans contraction iterations.

    Parameters
    ----------
    approx : NilpotentApproximation
    reduced : ReducedDynamics
    eta : float
        Contraction factor per iteration, in [0, 1).
    effort_budget : float
        Largest planned ``|tau1|`` (N m).
    period_min, period_max : float
        Admissible ``T_k`` (s).
    second_order : bool
        Aim the approximation so that the *predicted* end (:mod:`.rate`, which adds the
        weight-3 and weight-4 terms the approximation drops) is ``eta e_k``; False: aim
        the approximation itself at ``eta e_k`` (first-order steering).
    """

    #: Fractions of ``eta`` tried, in order, when the effort budget is exceeded (not 0:
    #: the exact steering lands on the dropped terms, whose sign is not controlled).
    FALLBACK = (1.0, 0.6, 0.3)
    #: Newton corrections of the aim (second-order steering): at most this many, until the
    #: predicted end is within ``NEWTON_TOL`` (relative) of the target.
    NEWTON_STEPS = 8
    NEWTON_TOL = 1e-6

    def __init__(self, approx: NilpotentApproximation, reduced: ReducedDynamics, eta: float,
                 effort_budget: float, period_min: float, period_max: float,
                 second_order: bool = True):
        self.approx, self.reduced = approx, reduced
        self.eta = float(eta)
        self.second_order = bool(second_order)
        self.effort_budget = float(effort_budget)
        self.period_min, self.period_max = float(period_min), float(period_max)

    def region(self, x) -> tuple[float, float]:
        """Goal-frame ``(p, v)`` of the effective passive errors of error state ``x``
        (``x3`` wrapped): both > 0 inside the contraction region."""
        Z3, Z4 = self.approx.effective_passive_error(self.approx.to_privileged(x))
        return self.approx.goal_frame(Z3, Z4)

    def plan(self, x, fallback: bool = True) -> tuple[Optional[IterationPlan], str]:
        """``(plan, "")`` for error state ``x`` (shape (4,), ``x3`` wrapped), or
        ``(None, why)``.

        Tried in order: second-order steering (if enabled) for each factor ``eta`` in
        ``FALLBACK`` fractions of the setting, then first-order steering likewise (the
        second-order plan is the more accurate one: its end keeps the ratio ``p / v``,
        hence the next period, while first-order steering from a large error can leave the
        elbow too fast for its next iteration); without ``fallback`` only the setting's
        ``eta`` in the preferred mode. The first plan within the period bounds and the
        effort budget whose predicted end stays in the contraction region is used.
        """
        ap = self.approx
        z0 = ap.to_privileged(np.asarray(x, dtype=float))
        Z3, Z4 = ap.effective_passive_error(z0)
        p, v = ap.goal_frame(Z3, Z4)
        if not (p > 0.0 and v > 0.0):
            return None, (f"outside the contraction region (p = {p:.3g} rad, v = {v:.3g} "
                          "rad/s)")
        why = ""
        modes = (True, False) if self.second_order else (False,)
        tries = [(second, frac) for second in (modes if fallback else modes[:1])
                 for frac in (self.FALLBACK if fallback else self.FALLBACK[:1])]
        for second, frac in tries:
            eta = frac * self.eta
            target = np.array([eta * Z3, eta * Z4])
            try:
                cyc, aim, pred = self._sized(z0, target, second)
            except SteeringInfeasible as e:
                why = f"steering infeasible: {e}"
                continue
            if cyc.T > self.period_max:
                why = f"elbow too slow: T = {cyc.T:.3g} s > {self.period_max:.3g} s"
                continue
            if cyc.T < self.period_min:
                why = f"elbow too fast: T = {cyc.T:.3g} s < {self.period_min:.3g} s"
                continue
            peak = nominal_peak_effort(ap, self.reduced, z0, cyc)
            if peak > self.effort_budget:
                why = (f"elbow too fast: peak effort {peak:.3g} N m > budget "
                       f"{self.effort_budget:.3g} N m")
                continue
            pe, ve = ap.goal_frame(pred.end_state[2], pred.end_state[3])
            if not (pe > 0.0 and ve > 0.0):
                why = (f"the predicted end (p = {pe:.3g} rad, v = {ve:.3g} rad/s) leaves "
                       "the contraction region")
                continue
            return IterationPlan(cyc, eta, z0, np.array([0.0, 0.0, aim[0], aim[1]]),
                                 pred, peak, second), ""
        return None, why

    def _sized(self, z0, target, second: bool):
        """``(cycle, aim, prediction)``: the input for the approximation's end ``aim``;
        with ``second``, ``aim`` is corrected by Newton steps (Jacobian by finite
        differences) until the predicted end of the arm (:func:`.rate.predict_end_state`)
        is ``target``; SteeringInfeasible if that does not converge (the expansion is not
        accurate enough there) or leaves the contraction region."""
        aim = np.array(target, dtype=float)

        def end(aim_):
            cyc_ = steer(self.approx, z0, aim_)
            pred_ = predict_end_state(self.approx, z0, cyc_)
            return cyc_, pred_, target - pred_.end_state[2:]

        cyc, pred, miss = end(aim)
        if not second:
            return cyc, aim, pred
        scale = float(np.abs(target).max())
        for _ in range(self.NEWTON_STEPS):
            if np.abs(miss).max() <= self.NEWTON_TOL * scale:
                return cyc, aim, pred
            J = np.empty((2, 2))
            for j in range(2):
                h = 1e-6 * scale
                da = np.zeros(2)
                da[j] = h
                J[:, j] = (miss - end(aim + da)[2]) / h      # d(end)/d(aim)
            try:
                step = np.linalg.solve(J, miss)
            except np.linalg.LinAlgError:
                break
            aim = aim + step
            cyc, pred, miss = end(aim)
        if np.abs(miss).max() <= self.NEWTON_TOL * scale:
            return cyc, aim, pred
        raise SteeringInfeasible("the second-order aim did not converge")
