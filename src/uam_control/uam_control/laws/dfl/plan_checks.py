"""Checks of a DFL plan against the regularity conditions (17) and the limits, no rclpy.

A plan is checked on a dense grid: ``xi1`` keeps its sign and stays away from 0 (``xi1^2 =
|z''|^2``), ``psi = mu xi1/c34^2`` keeps its sign (``mu = xi1/(k4 - lambda34) + th4'^2``;
implied by the xi1 check when xi1 > 0) and ``c34 = cos(q4)`` stays away from 0 (q4
relative). Failures raise :class:`~.plan_error.PlanError` naming the condition and the
time; a plan that passes gets a :class:`PlanReport` of what was measured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import numpy as np

from .plan_error import PlanError

__all__ = ["PlanReport", "SearchCandidate", "XiChoice", "XI1_MIN", "C34_MIN",
           "check_ends", "check_plan"]

#: Refuse a plan whose |xi1| falls below this fraction of min(|xi1(0)|, |xi1(T)|): a
#: near-zero xi1 means a near-singular compensator (huge link rates).
XI1_MIN = 0.02
#: Refuse a plan (and hold a running law) where |cos q4| falls below this.
C34_MIN = 0.05

_TWO_PI = 2.0 * math.pi


class XiChoice(StrEnum):
    """How a compensator end value of a plan was chosen."""

    GIVEN = "given"
    SEARCH = "search"


class SearchCandidate(NamedTuple):
    """A compensator pair a search accepted (on its coarse grid)."""

    xi1_start: float          # m/s^2
    xi1_goal: float           # m/s^2
    peak_effort: float        # max(|tau_x|, |tau_y|), N
    peak_acceleration: float  # max |a|, m/s^2


@dataclass(frozen=True)
class PlanReport:
    """What the checks measured on a plan's grid, and how its end values were chosen.

    Times are plan times (s); ``*_error`` are max-norm joint errors (m, rad; rad/s).

    Attributes
    ----------
    min_xi1, t_min_xi1 : float
        Minimum of ``|xi1| = |z''|`` (m/s^2), refined between grid points.
    min_c34, t_min_c34 : float
        Minimum of ``sign(c34) cos q4``.
    min_psi_factor, t_min_psi_factor : float
        Minimum of ``sign(xi1) (k4 - lambda34) mu`` (m/s^2).
    rotation_link3_deg, rotation_link4_deg : float
        Turn of the absolute link angles from 0 to T (deg).
    peak_acceleration, t_peak_acceleration : float
        Maximum of ``|a|`` (m/s^2).
    peak_acceleration_xy : (float, float)
        ``max |a_x|, max |a_y|`` (m/s^2).
    peak_effort : (float, float)
        ``max |tau_x|, max |tau_y|`` (N).
    x_range, y_range : (float, float)
        Base ranges (m).
    end_error_start, start_velocity_error, end_error_goal : float
        Plan at 0 against the start state, plan at T against the goal.
    samples : int
        Grid size.
    search : tuple of SearchCandidate
        After a search: every accepted candidate, best first; else empty.
    xi_start_choice, xi_goal_choice : XiChoice
    duration_requested : float or None
        The asked T of :func:`.plan_from_state` (the plan's may be longer).
    plan_time_s : float or None
        Wall time of :func:`.plan_from_state`.
    """

    min_xi1: float
    t_min_xi1: float
    min_c34: float
    t_min_c34: float
    min_psi_factor: float
    t_min_psi_factor: float
    rotation_link3_deg: float
    rotation_link4_deg: float
    peak_acceleration: float
    t_peak_acceleration: float
    peak_acceleration_xy: tuple
    peak_effort: tuple
    x_range: tuple
    y_range: tuple
    end_error_start: float
    start_velocity_error: float
    end_error_goal: float
    samples: int
    search: tuple = ()
    xi_start_choice: XiChoice = XiChoice.GIVEN
    xi_goal_choice: XiChoice = XiChoice.GIVEN
    duration_requested: float | None = None
    plan_time_s: float | None = None


def check_ends(kappa: float, q0, v0, qd, xs, xg, *, xi1_min: float = XI1_MIN,
               c34_min: float = C34_MIN) -> None:
    """The conditions (17) at the ends, before anything is planned.

    Parameters
    ----------
    kappa : float
        ``k4 - lambda34`` of the model (m).
    q0, v0 : ndarray, shape (4,)
        Start state (m, m, rad, rad; q4 relative, and rates).
    qd : ndarray, shape (4,)
        Rest goal.
    xs, xg : ndarray, shape (4,)
        Compensator values at 0 and T (m/s^2 ... m/s^5).

    Raises
    ------
    PlanError
        ``xi_start``, ``xi_goal`` (xi1 = 0, or psi vanishing at the start), ``q_start``,
        ``q_goal`` (c34 ~ 0 or of opposite signs), ``regularity.xi1`` (xi1 of opposite
        signs).
    """
    if xs[0] == 0.0:
        raise PlanError("xi_start", "xi1 must be nonzero (regularity condition psi != 0)")
    if xg[0] == 0.0:
        raise PlanError("xi_goal", "xi1 must be nonzero (regularity condition psi != 0)")
    if xs[0] * xg[0] < 0.0:
        raise PlanError("regularity.xi1",
                        f"xi_goal[0] = {xg[0]:g} has the opposite sign of xi_start[0] = "
                        f"{xs[0]:g}; xi1 = +-|z''| would have to cross 0 on the way")
    c0, cg = math.cos(q0[3]), math.cos(qd[3])
    if abs(c0) < c34_min:
        raise PlanError("q_start", f"cos(q4) = {c0:.3g}: link 4 (nearly) orthogonal to link 3 "
                        "(regularity condition c34 != 0)")
    if abs(cg) < c34_min:
        raise PlanError("q_goal", f"cos(q4) = {cg:.3g}: link 4 (nearly) orthogonal to link 3 "
                        "(regularity condition c34 != 0)")
    if c0 * cg < 0.0:
        raise PlanError("q_goal", "cos(q4) has the opposite sign of the start's; c34 would "
                        "have to cross 0 (regularity condition c34 != 0)")
    # psi = mu xi1/c34^2 must not vanish (eq. 17). At the rest goal mu = xi1/kappa has the
    # sign of xi1, so mu must keep that sign all the way; with xi1 > 0 this is implied by
    # the xi1 check (mu >= xi1/kappa), but from a moving start with xi1 < 0 a fast link 4
    # (kappa th4'^2 > |xi1|) violates it already at t = 0.
    sig = math.copysign(1.0, xs[0])
    w40 = float(v0[2] + v0[3])
    kmu0 = sig * (xs[0] + kappa * w40 * w40)
    if kmu0 < _xi_floor(xs, xg, xi1_min):
        raise PlanError("xi_start", f"xi1 = {xs[0]:g} m/s^2 with th4' = {w40:.3g} rad/s gives "
                        f"(k4 - lambda34) mu = {sig * kmu0:.3g} m/s^2, of the wrong sign or "
                        "~0: psi = mu xi1/c34^2 would vanish (eq. 17)", 0.0)


def _xi_floor(xs, xg, xi1_min):
    return xi1_min * min(abs(xs[0]), abs(xg[0]))


def check_plan(plan, *, samples: int | None = None, xi1_min: float = XI1_MIN,
               c34_min: float = C34_MIN, effort_limit=None, position_min=None,
               position_max=None) -> tuple[PlanReport, dict]:
    """Check a plan on a dense grid; see :func:`.plan_rest_to_rest` for the arguments.

    Parameters
    ----------
    plan : RestToRestPlan
        Not yet anchored (:meth:`~.RestToRestPlan.anchor_angles`): its angles are
        unwrapped along the grid from ``q_start``.

    Returns
    -------
    report : PlanReport
    grid : dict of ndarray
        ``plan.sample`` on the grid, ``t`` (N,) and ``q`` (N, 4) among others.

    Raises
    ------
    PlanError
        The first violated condition in the order ``regularity.xi1``,
        ``regularity.c34``, ``regularity.psi``, ``q_goal`` / ``q_start`` (the inverse map
        misses an end: inconsistent branch), ``effort_limit``, ``position_limit``.
    """
    T, q0, v0, qd = plan.duration, plan.q_start, plan.qdot_start, plan.q_goal
    sig = plan.xi1_sign
    xi_floor = _xi_floor(plan.xi_start, plan.xi_goal, xi1_min)
    n = int(samples) if samples else max(4001, int(400 * T) + 1)
    t = np.linspace(0.0, T, n)
    # xi1 first: |z''| on the grid, refined around its minimum (|z''|^2 is a polynomial,
    # so a local search cannot miss a dip narrower than the grid step).
    Z = plan.flat(t)
    r = np.hypot(Z[:, 2, 0], Z[:, 2, 1])
    k = int(np.argmin(r))
    tt = np.linspace(t[max(k - 1, 0)], t[min(k + 1, n - 1)], 201)
    Zr = plan.flat(tt)
    rr = np.hypot(Zr[:, 2, 0], Zr[:, 2, 1])
    kk = int(np.argmin(rr))
    min_xi1, t_min_xi1 = float(rr[kk]), float(tt[kk])
    if min_xi1 < xi_floor:
        raise PlanError("regularity.xi1",
                        f"|xi1| = |z''| falls to {min_xi1:.3g} m/s^2 (< {xi_floor:.3g}): the "
                        f"compensator is (nearly) singular; choose other xi_start/xi_goal or T",
                        t_min_xi1)
    S = plan.sample(t)
    # xi1 can only flip sign through z'' = 0, which the check above excludes; the sampled
    # sign guards against a branch error of the inverse map.
    bad = np.flatnonzero(sig * S["xi"][:, 0] <= 0.0)
    if bad.size:
        raise PlanError("regularity.xi1", "xi1 changes sign", float(t[bad[0]]))
    c34 = plan.c34_sign * S["c34"]
    kc = int(np.argmin(c34))
    if not np.all(np.isfinite(S["q"])) or c34[kc] < c34_min:
        raise PlanError("regularity.c34",
                        f"|cos q4| falls to {c34[kc]:.3g} (< {c34_min:g}): link 4 (nearly) "
                        "orthogonal to link 3", float(t[kc]))
    w4 = S["qdot"][:, 2] + S["qdot"][:, 3]
    kmu = sig * (S["xi"][:, 0] + plan.flatness.kap * w4 * w4)
    km = int(np.argmin(kmu))
    if kmu[km] < xi_floor:
        raise PlanError("regularity.psi",
                        f"(k4 - lambda34) mu = xi1 + (k4 - lambda34) th4'^2 falls to "
                        f"{sig * kmu[km]:.3g} m/s^2: psi = mu xi1/c34^2 (nearly) vanishes",
                        float(t[km]))
    # The inverse map at 0 and T must land on the start state and on the goal, else the
    # branches are not consistent.
    q_end = S["q"][-1]
    d_end = q_end - qd
    d_end[2:] = (d_end[2:] + math.pi) % _TWO_PI - math.pi
    end_err_goal = float(np.max(np.abs(d_end)))
    end_err_start = float(np.max(np.abs(S["q"][0] - q0)))
    vel_err_start = float(np.max(np.abs(S["qdot"][0] - v0)))
    if end_err_goal > 1e-6:
        raise PlanError("q_goal", f"the flat-output plan ends at {q_end.tolist()} instead of "
                        "the goal (branch of the inverse map not consistent)", T)
    if end_err_start > 1e-6 or vel_err_start > 1e-6:
        raise PlanError("q_start", f"the flat-output plan starts at {S['q'][0].tolist()}, "
                        f"{S['qdot'][0].tolist()} instead of the measured state (branch of "
                        "the inverse map not consistent)", 0.0)
    tau = S["tau"]
    _check_limits(plan.model, t, S["q"], tau, effort_limit, position_min, position_max)
    anorm = np.hypot(S["a"][:, 0], S["a"][:, 1])
    report = PlanReport(
        min_xi1=min_xi1, t_min_xi1=t_min_xi1,
        min_c34=float(c34[kc]), t_min_c34=float(t[kc]),
        min_psi_factor=float(kmu[km]), t_min_psi_factor=float(t[km]),
        rotation_link3_deg=math.degrees(S["q"][-1, 2] - S["q"][0, 2]),
        rotation_link4_deg=math.degrees(S["q"][-1, 2] + S["q"][-1, 3]
                                        - S["q"][0, 2] - S["q"][0, 3]),
        peak_acceleration=float(anorm.max()),
        t_peak_acceleration=float(t[int(np.argmax(anorm))]),
        peak_acceleration_xy=(float(np.abs(S["a"][:, 0]).max()),
                              float(np.abs(S["a"][:, 1]).max())),
        peak_effort=(float(np.abs(tau[:, 0]).max()), float(np.abs(tau[:, 1]).max())),
        x_range=(float(S["q"][:, 0].min()), float(S["q"][:, 0].max())),
        y_range=(float(S["q"][:, 1].min()), float(S["q"][:, 1].max())),
        end_error_start=end_err_start, start_velocity_error=vel_err_start,
        end_error_goal=end_err_goal, samples=n,
    )
    return report, S


def _check_limits(model, t, q, tau, effort_limit, position_min, position_max) -> None:
    """PlanError ``effort_limit`` / ``position_limit`` at the first violation."""
    limit = model.effort_limit if effort_limit is None else effort_limit
    if limit is not False:
        limit = np.asarray(limit, dtype=float)
        for j in range(2):
            if limit[j] > 0:
                kj = int(np.argmax(np.abs(tau[:, j])))
                if abs(tau[kj, j]) > limit[j]:
                    raise PlanError("effort_limit", f"joint {j} needs {tau[kj, j]:.4g} N, "
                                    f"limit {limit[j]:g} N", float(t[kj]))
    for bound, name, cmp in ((position_min, "position_min", np.less),
                             (position_max, "position_max", np.greater)):
        if bound is not None:
            bound = np.asarray(bound, dtype=float).reshape(-1)
            for j in range(min(4, bound.size)):
                viol = np.flatnonzero(cmp(q[:, j], bound[j]))
                if viol.size:
                    raise PlanError("position_limit", f"joint {j} leaves its range "
                                    f"({name} = {bound[j]:g})", float(t[viol[0]]))
