"""Build the gravity arms' swing-up-and-balance law from a request (no rclpy).

The registry's builder for ``swingup``: the robot must be a two-link arm under gravity
with one working motor (the Pendubot, the Acrobot, or a fully actuated arm after a
fault), and the goal the upright. The LQR balance and its catch region depend only on
the model, the motor's limit and the LQR weights, the optimized plan on the model, the
motor and its limit: each is computed once per such combination and shared by every
law built after. Both take seconds (the simulated region ~3 s, a plan 5-25 s), so the
controller computes its robot's when it starts (:func:`prepare_swingup`); a law built
in the control loop never computes them: it takes the Lyapunov region (~0.5 s) and, with
no plan prepared, swings up by energy pumping, saying so.
"""

from __future__ import annotations

import threading

import numpy as np

from uam_control.laws.gravity.energy_swingup import EnergySwingUp
from uam_control.laws.gravity.swingup_plans import swingup_plan
from uam_control.laws.gravity.tvlqr import TrajectoryTracking
from uam_control.laws.gravity.catch_region import (CatchRegion, estimate_catch_region,
                                                   simulate_catch_region)
from uam_control.laws.gravity.lqr_balance import LQRBalance
from uam_control.laws.gravity.settings import SwingUpSettings
from uam_control.laws.gravity.swingup_balance import SwingUpBalance, upright_goal_error
from uam_control.laws.law_request import LawError
from uam_control.models.rr_model import RRModel

__all__ = ["build_swingup", "balance_and_region", "prepare_swingup", "SWING_UPS"]


#: rad, rad/s: how close to the hanging rest a start must be for the optimized plan (the
#: TVLQR corrects a start this far off the plan's; a sensor's noise is far below it).
PLAN_START_TOLERANCE = (0.05, 0.5)


def _energy(model, actuated, effort_limit, time, q, qdot, settings, l2):
    return EnergySwingUp(model, actuated, effort_limit)


def _trajectory(model, actuated, effort_limit, time, q, qdot, settings, l2):
    """The optimized plan from the hanging rest, tracked by TVLQR; from anywhere else
    the energy swing-up (the plan is for that start; energy pumping starts anywhere)."""
    x = np.concatenate([np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)])
    hanging = np.remainder(x[:2] + np.pi, 2.0 * np.pi) - np.pi
    if not (np.all(np.abs(hanging) <= PLAN_START_TOLERANCE[0])
            and np.all(np.abs(x[2:]) <= PLAN_START_TOLERANCE[1])):
        law = EnergySwingUp(model, actuated, effort_limit)
        law.build_note = ("not at the hanging rest the optimized plan does not apply: "
                          "energy swing-up")
        return law
    # A plan not prepared (another believed model: a calibration, a derated motor) takes
    # seconds to optimize, too long for the control loop: energy pumping meanwhile.
    plan = swingup_plan(model, actuated, effort_limit, l2, compute=False)
    if plan is None:
        law = EnergySwingUp(model, actuated, effort_limit)
        law.build_note = ("no optimized plan prepared for this model and limit (the "
                          "controller prepares its robot's at start): energy swing-up")
        return law
    # (anchored at its first evaluation: a law built in the background starts late)
    return TrajectoryTracking(model, plan, effort_limit=effort_limit, Q=settings.lqr_q,
                              R=settings.lqr_r, start_time=None)


#: ``swingup.method`` -> ``(model, actuated, effort_limit, time, q, qdot, settings, l2)
#: -> ControlLaw``.
SWING_UPS: dict = {"energy": _energy, "trajectory": _trajectory}


_regions: dict = {}
_regions_lock = threading.Lock()


def balance_and_region(model: RRModel, actuated: int, effort_limit: float, Q: tuple,
                       R: float, estimate: str = "simulation",
                       compute: bool = True) -> tuple[LQRBalance, CatchRegion]:
    """The LQR balance and its estimated catch region, kept per arguments (both are pure
    functions of them). ``estimate``: "lyapunov" (the sampled sublevel set on which ``V``
    decreases, ~0.5 s) or "simulation" (the larger one the clipped LQR is seen to bring
    back, searched from the Lyapunov one up, ~3 s). With ``compute`` false a simulation
    estimate not kept yet is not computed (a law built in the control loop must not take
    seconds): the Lyapunov one stands in."""
    key = (model, int(actuated), float(effort_limit), tuple(map(float, Q)), float(R))
    with _regions_lock:
        if (key, estimate) in _regions:
            return _regions[key, estimate]
        if (key, "lyapunov") not in _regions:
            balance = LQRBalance(model, actuated, effort_limit, Q, R)
            region = estimate_catch_region(model, actuated, balance.K, balance.P,
                                           effort_limit)
            _regions[key, "lyapunov"] = (balance, region)
        balance, lower = _regions[key, "lyapunov"]
        if estimate == "lyapunov" or not compute:
            return balance, lower
        region = simulate_catch_region(model, actuated, balance.K, balance.P, effort_limit,
                                       lower=lower.rho)
        _regions[key, estimate] = (balance, region)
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
                  settings: SwingUpSettings, make_swing_up=None,
                  make_recovery=None) -> SwingUpBalance:
    """The law for ``goal`` (must be the upright) from the state ``(q, qdot)`` at ``time``.

    Parameters
    ----------
    model : RRModel
        The controller's model.
    effective : RobotSpec
        The robot as the law treats it (one motor working).
    make_swing_up, make_recovery : callable, optional
        ``(model, actuated, effort_limit, time, q, qdot, settings, l2) -> ControlLaw``:
        the first swing-up (default: ``SWING_UPS[settings.method]``) and the one after
        a release (default: energy). The first is not built when the arm is already
        inside the catch region (a switch after a fault while balancing): the LQR takes
        over at once.
    """
    make_swing_up = make_swing_up or SWING_UPS[settings.method]
    make_recovery = make_recovery or SWING_UPS["energy"]
    why = upright_goal_error(goal)
    if why:
        raise LawError("goal", why)
    actuated = the_motor(effective)
    limit = float(effective.effort_limit[actuated])
    if not limit > 0.0:
        raise LawError("effort_limit", f"the motor of joint {actuated} has no torque")
    balance, region = balance_and_region(model, actuated, limit, tuple(settings.lqr_q),
                                         float(settings.lqr_r), settings.catch_estimate,
                                         compute=False)
    l2 = float(effective.link_length[1])
    recovery = make_recovery(model, actuated, limit, time, q, qdot, settings, l2)
    caught = region.contains(balance.error(q, qdot), settings.catch_fraction)
    swing_up = recovery if caught else make_swing_up(model, actuated, limit, time, q, qdot,
                                                     settings, l2)
    law = SwingUpBalance(swing_up, balance, region, recovery=recovery,
                         catch_fraction=settings.catch_fraction,
                         release_factor=settings.release_factor,
                         balance_tolerance=settings.balance_tolerance)
    law.build_note = getattr(swing_up, "build_note", "")
    return law


def prepare_swingup(model: RRModel, robot, settings: SwingUpSettings) -> list[str]:
    """Compute ahead what a ``swingup`` request would otherwise compute when it arrives
    (seconds: a simulator waiting for the command would brake meanwhile): the balance
    and catch region for each motor the arm may be left with, and, for an arm with one
    motor and ``method = trajectory``, the optimized plan from the hanging rest. Returns
    what was prepared, for the log."""
    if robot.structure != "rr":
        return []
    try:
        return _prepare(model, robot, settings)
    except (ValueError, RuntimeError, np.linalg.LinAlgError) as error:
        # The laws then compute what they need when requested (or swing up by energy).
        return [f"nothing ({type(error).__name__}: {error})"]


def _prepare(model: RRModel, robot, settings: SwingUpSettings) -> list[str]:
    done = []
    motors = np.flatnonzero(np.asarray(robot.actuated, dtype=bool))
    for j in motors:
        limit = float(robot.effort_limit[j])
        _, region = balance_and_region(model, int(j), limit, tuple(settings.lqr_q),
                                       float(settings.lqr_r), settings.catch_estimate)
        done.append(f"catch region of the LQR on joint {int(j)} (rho* = {region.rho:.3g})")
    if motors.size == 1 and settings.method == "trajectory":
        plan = swingup_plan(model, int(motors[0]), float(robot.effort_limit[motors[0]]),
                            float(robot.link_length[1]))
        done.append(f"swing-up plan of {plan.duration:.3f} s")
    return done
