"""Velocity-setting pulses of the transition phase, sized by shooting (no rclpy).

The contraction works only from its region (the elbow approaching ``q2d`` from the
``sigma`` side, :mod:`.nilpotent`); the transition gets it there by coasting and by
*pulses*: one period of the same cyclic input (:mod:`.cyclic_input`) that changes the
passive velocity. Its effect comes from the exact identity (Lagrange, the passive
momentum ``pi2 = m21 q1' + m22 q2'`` has ``pi2' = dT/dq2``)

    Delta q2' = -k int sin(q2) q1' (q1' + q2') dt      (q1' = 0 at both ends),

whose leading part at a slowly moving elbow is ``(k^2 / 2) int sin(2 q2) q1'^2 dt``: a
pulse can only change ``q2'`` with the sign of ``sin 2 q2`` where it is applied
(quadrants I and III raise it, II and IV lower it). Far from the goal the nilpotent
approximation does not apply, so :class:`PulsePlanner` sizes the pulse on the reduced
dynamics themselves (:meth:`.reduced.ReducedDynamics` in closed form, RK4 on a batch of
candidate periods and amplitudes at once), within the effort budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from uam_control.laws.steering.elbow.cyclic_input import DPSI_MAX, CyclicInput, profiles
from uam_control.laws.steering.elbow.reduced import ReducedDynamics

__all__ = ["PulsePlan", "PulsePlanner", "quadrant_sign", "in_window"]


def quadrant_sign(q2: float) -> float:
    """``sign(sin 2 q2)``: the sign of the velocity change a pulse at ``q2`` can make."""
    return 1.0 if math.sin(2.0 * q2) >= 0.0 else -1.0


def in_window(q2: float, sign: float, margin: float) -> bool:
    """``sign * sin(2 q2) >= sin(margin)``: ``q2`` (rad) is at least ``margin / 2`` rad
    inside a quadrant where pulses change ``q2'`` with ``sign``."""
    return sign * math.sin(2.0 * q2) >= math.sin(margin)


@dataclass(frozen=True)
class PulsePlan:
    """A pulse and what the model predicts it does.

    Attributes
    ----------
    cycle : CyclicInput
    target_velocity : float
        ``q2'`` asked for at the end (rad/s).
    predicted_end : ndarray, shape (4,)
        Error state at the end on the reduced model.
    peak_effort : float
        ``max |tau1|`` along the predicted motion (N m).
    reached : bool
        The predicted end velocity is within 2 % (or 0.01 rad/s) of the target.
    """

    cycle: CyclicInput
    target_velocity: float
    predicted_end: np.ndarray
    peak_effort: float
    reached: bool


class PulsePlanner:
    """Shooting on the reduced model for the pulse that sets ``q2'``.

    Parameters
    ----------
    reduced : ReducedDynamics
        The controller's model in the goal's error coordinates.
    effort_budget : float
        Largest ``|tau1|`` a pulse may plan (N m).
    periods : sequence of float
        Candidate pulse periods (s, > 0).
    amplitudes : int
        Candidate amplitudes per period (odd, >= 5), evenly spread over
        ``[-B_max, B_max]`` with ``B_max`` the amplitude that uses the effort budget.
    steps : int
        RK4 steps per pulse.
    """

    def __init__(self, reduced: ReducedDynamics, effort_budget: float,
                 periods: Sequence[float], amplitudes: int = 25, steps: int = 80):
        self.rd = reduced
        self.effort_budget = float(effort_budget)
        self.periods = tuple(float(T) for T in periods)
        self.amplitudes = int(amplitudes) | 1
        self.steps = int(steps)
        # Acceleration that uses the budget at the largest reduced inertia, velocity terms
        # aside (the shooting checks the true peak).
        self.acceleration_budget = self.effort_budget / reduced.params.reduced_inertia_max

    def shoot(self, x0, T, B) -> tuple[np.ndarray, np.ndarray]:
        """End states (4, N) and peak efforts (N,) of pulses ``(T[i], B[i])`` from ``x0``.

        Normalized time ``lam = t / T``: ``dx/dlam = T f(x, a)``, RK4 in ``steps`` steps.
        """
        T = np.asarray(T, dtype=float)
        B = np.asarray(B, dtype=float)
        x0 = np.asarray(x0, dtype=float)
        z10, z20 = float(x0[0]), float(x0[1])
        x = np.repeat(x0[:, None], T.size, axis=1)
        h = 1.0 / self.steps
        rd = self.rd
        peak = np.zeros(T.size)

        def accel(lam):
            return profiles(lam, T, B, z10, z20)[2]

        for i in range(self.steps):
            lam = i * h
            a0, am, a1 = accel(lam), accel(lam + 0.5 * h), accel(lam + h)
            np.maximum(peak, np.abs(rd.efforts(rd.q2d + x[2], x[1], x[3], a0)), out=peak)
            k1 = T * rd.rhs(x, a0)
            k2 = T * rd.rhs(x + 0.5 * h * k1, am)
            k3 = T * rd.rhs(x + 0.5 * h * k2, am)
            k4 = T * rd.rhs(x + h * k3, a1)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        np.maximum(peak, np.abs(rd.efforts(rd.q2d + x[2], x[1], x[3], accel(1.0))), out=peak)
        return x, peak

    def candidate_periods(self, w: float) -> tuple:
        """The configured periods, plus 0.5, 0.8 and 1.2 times the time a quadrant takes
        to pass at ``|q2'| = |w|`` (rad/s) when that is shorter (a pulse longer than a
        quadrant partly cancels itself)."""
        tq = 0.5 * math.pi / max(abs(w), 1e-9)
        extra = [f * tq for f in (0.5, 0.8, 1.2) if f * tq < min(self.periods)]
        return tuple(sorted(set(self.periods) | {max(T, 0.05) for T in extra}))

    def plan(self, x0, target_velocity: float,
             min_progress: float = 0.2) -> Optional[PulsePlan]:
        """The pulse from error state ``x0`` (shape (4,)) whose end ``q2'`` is closest to
        ``target_velocity`` (rad/s) within the budget, or None if no candidate gets
        ``q2'`` at least ``min_progress`` of the way there."""
        x0 = np.asarray(x0, dtype=float)
        w0, wt = float(x0[3]), float(target_velocity)
        periods = self.candidate_periods(w0)
        Ts, Bs = [], []
        for T in periods:
            bmax = self.acceleration_budget * T / DPSI_MAX
            Ts.append(np.full(self.amplitudes, T))
            Bs.append(np.linspace(-bmax, bmax, self.amplitudes))
        T = np.concatenate(Ts)
        B = np.concatenate(Bs)
        end, peak = self.shoot(x0, T, B)
        err = end[3] - wt
        ok = peak <= self.effort_budget
        # Refine between neighbouring amplitudes that bracket the target (same period).
        rT, rB = [], []
        n = self.amplitudes
        for j in range(len(periods)):
            sl = slice(j * n, (j + 1) * n)
            e, o, b = err[sl], ok[sl], B[sl]
            for i in range(n - 1):
                if o[i] and o[i + 1] and e[i] * e[i + 1] <= 0.0 and e[i] != e[i + 1]:
                    rT.append(T[j * n])
                    rB.append(b[i] - e[i] * (b[i + 1] - b[i]) / (e[i + 1] - e[i]))
        if rT:
            rend, rpeak = self.shoot(x0, np.array(rT), np.array(rB))
            T = np.concatenate([T, rT])
            B = np.concatenate([B, rB])
            end = np.concatenate([end, rend], axis=1)
            peak = np.concatenate([peak, rpeak])
            err = end[3] - wt
            ok = peak <= self.effort_budget
        if not ok.any():
            return None
        # Closest to the target; among those within 2 %, the least effort.
        tol = max(0.02 * abs(wt - w0), 0.01)
        score = np.where(ok, np.abs(err), np.inf)
        close = ok & (np.abs(err) <= tol)
        if close.any():
            i = int(np.argmin(np.where(close, peak, np.inf)))
        else:
            i = int(np.argmin(score))
        if abs(err[i]) > (1.0 - min_progress) * abs(w0 - wt):
            return None
        cyc = CyclicInput(float(T[i]), float(B[i]), float(x0[0]), float(x0[1]))
        return PulsePlan(cyc, wt, end[:, i].copy(), float(peak[i]), bool(abs(err[i]) <= tol))
