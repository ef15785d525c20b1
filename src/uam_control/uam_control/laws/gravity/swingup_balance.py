"""Swing up, catch, balance: the gravity arms' law to the upright (issue 16), no rclpy.

One ``ControlLaw`` sequences three phases, reported as ``ControlOutput.phase`` (the
supervisor mirrors them on ``/supervisor/state``):

``swingup``
    a swing-up law runs until the state is in the catch region ``V(dx) <= catch_fraction
    * rho*`` of the LQR balance (:mod:`~uam_control.laws.gravity.catch_region`): energy
    pumping wherever it first enters it, an optimized plan tracked by TVLQR (a law with
    ``hands_over_at_end``) where the plan ends (a plan that ends outside it is followed
    by energy pumping);
``catch``
    the LQR balance runs; the arm converges inside a region it is known to converge in;
``balance``
    every error from the upright is within ``balance_tolerance``: the law is done and
    keeps balancing (a gravity arm has no rest to hold but the upright it balances at).

Once caught, the law stays with the LQR while ``V`` stays below ``release_factor *
rho*``. Beyond (a push, a model far from the arm) the LQR may not bring it back: the
recovery law (energy pumping, which needs no plan) swings it up again, and the cycle
restarts.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.laws.control_law import ControlOutput

__all__ = ["SwingUpBalance", "PHASES", "UPRIGHT_GOAL_TOLERANCE", "upright_goal_error"]

#: The law's phases, in order.
PHASES = ("swingup", "catch", "balance")

#: rad: how far from (pi, 0) (mod 2 pi) a goal may be and still mean the upright.
UPRIGHT_GOAL_TOLERANCE = 1e-3


def upright_goal_error(goal) -> str:
    """Why ``goal`` (q1, q2 in rad) is not the upright the law balances at, or ""."""
    goal = np.asarray(goal, dtype=float)
    if goal.shape != (2,) or not np.all(np.isfinite(goal)):
        return f"expected 2 finite joint positions, got {goal.tolist()}"
    off = (abs(math.remainder(goal[0] - math.pi, 2.0 * math.pi)),
           abs(math.remainder(goal[1], 2.0 * math.pi)))
    if max(off) > UPRIGHT_GOAL_TOLERANCE:
        return (f"{goal.tolist()} is not the upright (pi, 0) (mod 2 pi): the swing-up and "
                f"LQR balance is the one law designed for this arm, and the upright is "
                f"its goal")
    return ""


class SwingUpBalance:
    """Swing-up until caught, then LQR balance (module docstring).

    Parameters
    ----------
    swing_up : ControlLaw
        The first swing-up (its phase and note are passed on).
    balance : LQRBalance
        The upright balance; its ``error(q, qdot)`` is the ``dx`` of the catch test.
    region : CatchRegion
        The LQR's estimated region of attraction.
    recovery : ControlLaw, optional
        The swing-up after a release (default: ``swing_up``).
    catch_fraction, release_factor, balance_tolerance : float
        As in :class:`~uam_control.laws.gravity.settings.SwingUpSettings`.
    """

    name = "swingup"

    def __init__(self, swing_up, balance, region, recovery=None, catch_fraction: float = 1.0,
                 release_factor: float = 10.0, balance_tolerance: float = 0.01):
        self.swing_up, self.balance, self.region = swing_up, balance, region
        self.recovery = swing_up if recovery is None else recovery
        self.catch_fraction = float(catch_fraction)
        self.release_factor = float(release_factor)
        self.balance_tolerance = float(balance_tolerance)
        self.phase = "swingup"
        self._active = swing_up
        #: (time, phase) at each change, s.
        self.transitions: list[tuple[float, str]] = [(math.nan, "swingup")]
        #: Said with the first output (e.g. why the swing-up is not the one asked for).
        self.build_note = ""

    def _enter(self, time: float, phase: str) -> None:
        self.phase = phase
        self.transitions.append((float(time), phase))

    def update(self, time: float, q, qdot) -> ControlOutput:
        dx = self.balance.error(q, qdot)
        if not np.all(np.isfinite(dx)):
            out = self._active.update(time, q, qdot) if self.phase == "swingup" \
                else self.balance.update(time, q, qdot)
            out.phase = self.phase
            return out
        note, self.build_note = self.build_note, ""
        v = self.region.value(dx)
        inside = v <= self.catch_fraction * self.region.rho
        out = None
        if self.phase == "swingup":
            out = self._active.update(time, q, qdot)
            # A tracked plan is caught where it ends (the LQR earlier would leave the plan
            # and its torque profile); energy pumping wherever it first enters the region.
            planned = getattr(self._active, "hands_over_at_end", False)
            if inside and (out.done or not planned):
                self._enter(time, "catch")
                note = (f"caught: V = {v:.3g} <= {self.catch_fraction:g} rho* "
                        f"({self.region.rho:.3g})")
                out = None
            elif planned and out.done:
                self._active = self.recovery
                note = (f"the plan ended outside the catch region (V = {v:.3g}): energy "
                        "swing-up")
                out = self._active.update(time, q, qdot)
        elif v > self.release_factor * self.region.rho:
            self._enter(time, "swingup")
            self._active = self.recovery
            note = (f"left the catch region (V = {v:.3g} > {self.release_factor:g} rho*): "
                    "swinging up again")
            out = self._active.update(time, q, qdot)
        if self.phase == "catch" and np.max(np.abs(dx)) <= self.balance_tolerance:
            self._enter(time, "balance")
        elif self.phase == "balance" and np.max(np.abs(dx)) > 10.0 * self.balance_tolerance:
            self._enter(time, "catch")        # pushed: converging again, not yet there
        if out is None:
            out = self.balance.update(time, q, qdot)
        out.phase = self.phase
        out.done = self.phase == "balance"
        out.note = note or out.note
        out.extras = dict(out.extras, lyapunov_value=v, catch_level=self.region.rho)
        return out
