"""Build the gravity arms' swing-up-and-balance law from a request (no rclpy).

The registry's builder for ``swingup``: the robot must be a two-link arm under gravity
with one working motor (the Pendubot, the Acrobot, or a fully actuated arm after a
fault), and the goal the upright. The LQR balance and its catch region depend only on
the model, the motor's limit and the LQR weights, so they are computed once per such
combination (the region's estimate takes ~0.2 s) and shared by every law built after.
"""

from __future__ import annotations

import functools

import numpy as np

from uam_control.laws.gravity.catch_region import CatchRegion, estimate_catch_region
from uam_control.laws.gravity.lqr_balance import LQRBalance
from uam_control.laws.gravity.settings import SwingUpSettings
from uam_control.laws.gravity.swingup_balance import SwingUpBalance, upright_goal_error
from uam_control.laws.law_request import LawError
from uam_control.models.rr_model import RRModel

__all__ = ["build_swingup", "balance_and_region", "SWING_UPS"]

#: ``swingup.method`` -> ``(model, actuated, effort_limit, time, q, qdot) -> ControlLaw``.
SWING_UPS: dict = {}


@functools.lru_cache(maxsize=16)
def balance_and_region(model: RRModel, actuated: int, effort_limit: float, Q: tuple,
                       R: float) -> tuple[LQRBalance, CatchRegion]:
    """The LQR balance and its estimated catch region (cached: both are pure functions
    of their arguments)."""
    balance = LQRBalance(model, actuated, effort_limit, Q, R)
    region = estimate_catch_region(model, actuated, balance.K, balance.P, effort_limit)
    return balance, region


def the_motor(effective) -> int:
    """The index of the one working motor of a two-link arm, or LawError."""
    if effective.structure != "rr":
        raise LawError("law", f"swingup is for two-link arms under gravity (Pendubot, "
                              f"Acrobot), not a '{effective.structure}' robot")
    working = np.flatnonzero(np.asarray(effective.actuated, dtype=bool))
    if working.size != 1:
        raise LawError("passive_joints", f"swingup needs exactly one working motor, got "
                                         f"{working.size}")
    return int(working[0])


def build_swingup(model: RRModel, effective, goal, time: float, q, qdot,
                  settings: SwingUpSettings, make_swing_up, make_recovery) -> SwingUpBalance:
    """The law for ``goal`` (must be the upright) from the state ``(q, qdot)`` at ``time``.

    Parameters
    ----------
    model : RRModel
        The controller's model.
    effective : RobotSpec
        The robot as the law treats it (one motor working).
    make_swing_up, make_recovery : callable
        ``(model, actuated, effort_limit, time, q, qdot) -> ControlLaw``: the first
        swing-up and the one after a release. The first is not built when the arm is
        already inside the catch region (a switch after a fault while balancing): the
        LQR takes over at once.
    """
    why = upright_goal_error(goal)
    if why:
        raise LawError("goal", why)
    actuated = the_motor(effective)
    limit = float(effective.effort_limit[actuated])
    if not limit > 0.0:
        raise LawError("effort_limit", f"the motor of joint {actuated} has no torque")
    balance, region = balance_and_region(model, actuated, limit, tuple(settings.lqr_q),
                                         float(settings.lqr_r))
    recovery = make_recovery(model, actuated, limit, time, q, qdot)
    caught = region.contains(balance.error(q, qdot), settings.catch_fraction)
    swing_up = recovery if caught else make_swing_up(model, actuated, limit, time, q, qdot)
    return SwingUpBalance(swing_up, balance, region, recovery=recovery,
                          catch_fraction=settings.catch_fraction,
                          release_factor=settings.release_factor,
                          balance_tolerance=settings.balance_tolerance)
