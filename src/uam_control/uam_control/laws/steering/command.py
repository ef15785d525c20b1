"""The open-loop command (20) in force: a contraction iteration or a transition pulse.

:class:`CommandPlan` is what the planners size; :class:`ActiveCommand` is the command
being applied, evaluated every tick by :meth:`ActiveCommand.evaluate` (plain floats, no
allocation but the returned tuple), the reference of the compiled
:func:`~uam_control.kernels.steering_kernels.command_tick` that the law runs on
:attr:`ActiveCommand.params`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from uam_common.angles import wrap_angle
from uam_control.kernels.steering_kernels import command_parameters
from uam_control.laws.steering import steering_command as sc
from uam_control.laws.steering.goal import SteeringGoal
from uam_control.laws.steering.records import IterationRecord

__all__ = ["CommandPlan", "ActiveCommand"]

_NAN = float("nan")


def _polynomial(coef):
    """``coef`` (ascending powers) as a function of x: Horner's rule unrolled into one
    expression of float literals (3x faster than the loop, bit-identical to it)."""
    expr = repr(float(coef[-1]))
    for c in reversed(coef[:-1]):
        expr = f"({expr}) * x + {float(c)!r}"
    return eval(f"lambda x: {expr}")  # noqa: S307 - built from float literals only


# Quintic rest-to-rest blends for the q1 correction merged into an iteration: h1 goes 0 -> 1
# with zero slope and curvature at both ends; h2 has h2(1) = 0, h2'(1) = 1 (and zero
# curvature at both ends), so X h1 + V h2 moves q1 by X and changes q1' by V / T.
_H1, _H1D = (0.0, 0.0, 0.0, 10.0, -15.0, 6.0), (0.0, 0.0, 30.0, -60.0, 30.0)
_H2, _H2D = (0.0, 0.0, 0.0, -4.0, 7.0, -3.0), (0.0, 0.0, -12.0, 28.0, -15.0)
# The shapes evaluated every tick of a command.
_p, _p1, _p2, _q, _dq = (_polynomial(c) for c in (sc.P_COEF, sc.P1_COEF, sc.P2_COEF,
                                                     sc.Q_COEF, sc.DQ_COEF))
_h1, _h1d, _h2, _h2d = (_polynomial(c) for c in (_H1, _H1D, _H2, _H2D))


@dataclass
class CommandPlan:
    """A sized command (20): period ``T`` (s), signed amplitude ``A`` (m), the ``sin 2phi``
    it was sized with, and what limited it (notes)."""

    period: float
    amplitude: float
    sine: float
    notes: list = field(default_factory=list)

    def record(self, kind: str, index: int, t: float, q1: float, v1: float, q2: float,
               w: float, phi: float, goal: SteeringGoal, k2: float,
               in_hold: bool) -> IterationRecord:
        """The record of this command started at ``t`` (s) from ``(q1, q1', q2, q2')``,
        ``phi`` the goal-frame projected q2 (rad) it was sized at, with ``k2`` (m)."""
        T, A = self.period, self.amplitude
        return IterationRecord(
            kind=kind, index=index, start_time=t, period=T, amplitude=A, q1k=q1,
            q1k_dot=v1, q2k=q2, q2k_dot=w, position_error=goal.sigma * (goal.phi_d - phi),
            velocity_error=-w, q1_error=goal.q1d - q1,
            planned_velocity_change=goal.sigma * (-sc.BETA * A * A * self.sine
                                                  / (k2 * k2 * T)),
            peak_acceleration=abs(A) * sc.P_MAX / (T * T), in_hold=in_hold,
            note="; ".join(self.notes))


class ActiveCommand:
    """Command (20) from ``(q1k, q1k', q2k, q2k')`` over ``[t0, t0 + T]``, with, for a
    contraction iteration, the merged q1 correction ``X h1 + V h2`` (m).

    Parameters
    ----------
    record : IterationRecord
        The command's record (start time, period, amplitude, sampled state); its
        ``*_end`` fields are filled by :meth:`finish`.
    k2 : float
        k2 (m) the passive plan is computed with.
    X, V : float
        q1 correction: moves q1 by ``X`` (m) and q1' by ``V / T`` (m/s) over the command.
    phi0, v0 : float
        Goal-frame projected passive state at the start (rad, rad/s), against which the
        advance of q2 is measured at the end.

    Attributes
    ----------
    params : ndarray, shape (13,)
        The command packed for :func:`~uam_control.kernels.steering_kernels.command_tick`
        (:func:`~uam_control.kernels.steering_kernels.command_parameters`).
    """

    __slots__ = ("record", "steer", "t0", "T", "amp", "q1k", "v1k", "q2k", "wk", "X", "V",
                 "sk", "c1", "c2", "phi0", "v0", "params")

    def __init__(self, record: IterationRecord, k2: float, X: float = 0.0, V: float = 0.0,
                 phi0: float = 0.0, v0: float = 0.0):
        self.record = record
        self.steer = record.kind == "contraction"
        self.t0, self.T, self.amp = record.start_time, record.period, record.amplitude
        self.q1k, self.v1k = record.q1k, record.q1k_dot
        self.q2k, self.wk = record.q2k, record.q2k_dot
        self.X, self.V = X, V
        self.phi0, self.v0 = phi0, v0
        s, c = math.sin(self.q2k), math.cos(self.q2k)
        amp = self.amp
        self.sk = s / k2
        self.c1 = s / k2 * amp                     # first-order passive coefficient
        self.c2 = s * c / (k2 * k2) * amp * amp    # second-order
        self.params = command_parameters(self.t0, self.T, amp, self.q1k, self.v1k, self.q2k,
                                         self.wk, X, V, self.c1, self.c2, self.sk, self.steer)

    def finish(self, t: float, q1: float, q2: float, v1: float, w: float):
        """Fill the record's end state (s, m, rad, m/s, rad/s; q2 unwrapped from q2k)."""
        rec = self.record
        rec.end_time, rec.q1_end, rec.q1_dot_end = t, q1, v1
        rec.q2_end = rec.q2k + wrap_angle(q2 - rec.q2k)
        rec.q2_dot_end = w

    def evaluate(self, t: float, dt: float):
        """The tick at ``t`` (s) of period ``dt`` (s).

        Returns
        -------
        tuple of float
            ``(a, r1, rv1, r2, rv2)``: the acceleration of q1 (m/s^2), the mean of eq. (20)
            over ``[t, t + dt]`` when ``dt > 0`` (so that ``int a = 0`` holds exactly under
            the zero-order hold), else sampled at ``t``; the planned ``(q1, q1')`` and,
            for a contraction iteration, the second-order passive plan ``(q2, q2')``
            (NaN for a pulse).
        """
        tau = t - self.t0
        T = self.T
        amp = self.amp
        l = tau / T
        if l > 1.0:
            l = 1.0
        elif l < 0.0:
            l = 0.0
        if dt > 0.0:
            l1 = (tau + dt) / T
            if l1 > 1.0:
                l1 = 1.0
            p1 = _p1(l)
            a = amp / T * (_p1(l1) - p1) / dt
        else:
            p1 = _p1(l)
            a = amp / (T * T) * _p(l) if l < 1.0 else 0.0
        p2 = _p2(l)
        r1 = self.q1k + self.v1k * tau + amp * p2
        rv1 = self.v1k + amp / T * p1
        if not self.steer:
            return a, r1, rv1, _NAN, _NAN
        X, V = self.X, self.V
        xc = xv = 0.0
        if X != 0.0 or V != 0.0:
            xc = X * _h1(l) + V * _h2(l)
            xv = (X * _h1d(l) + V * _h2d(l)) / T
            if dt > 0.0:
                a += ((X * _h1d(l1) + V * _h2d(l1)) / T - xv) / dt
            elif l < 1.0:
                a += (X * (60.0 * l - 180.0 * l * l + 120.0 * l ** 3)
                      + V * (-24.0 * l + 84.0 * l * l - 60.0 * l ** 3)) / (T * T)
            r1 += xc
            rv1 += xv
        c2 = self.c2
        sk = self.sk
        r2 = self.q2k + self.wk * tau + self.c1 * p2 + c2 * _q(l) + sk * xc
        rv2 = self.wk + self.c1 / T * p1 + c2 / T * _dq(l) + sk * xv
        return a, r1, rv1, r2, rv2
