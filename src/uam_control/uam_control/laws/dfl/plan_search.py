"""Searches over the compensator end values (and T) of a DFL plan (ERRATA 8), no rclpy.

The compensator values at the ends shape the whole motion and decide regularity and the
peak effort (ERRATA 8), so when none is given they are searched: candidate pairs
``xi1(0), xi1(T)`` (higher derivatives 0) are planned and checked on a coarse grid, the
best accepted one is re-planned and re-checked on the full grid.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .plan import RestToRestPlan
from .plan_checks import SearchCandidate, XiChoice
from .plan_construction import construct_plan, plan_rest_to_rest
from .plan_error import PlanError, as_duration, as_magnitudes, as_vector

__all__ = ["DEFAULT_XI1_SEARCH", "search_rest_to_rest", "plan_from_state"]

#: Candidate values of |xi1| at each end (m/s^2).
DEFAULT_XI1_SEARCH = (0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2)
#: Grid size of the checks of a candidate, unless ``samples`` is given.
COARSE_SAMPLES = 1001


def search_rest_to_rest(model, q_start, q_goal, duration, xi1_values=DEFAULT_XI1_SEARCH,
                        *, sign: float = 1.0, **kwargs) -> RestToRestPlan:
    """The regular rest-to-rest plan of least peak acceleration over the end values.

    Tries every pair ``(xi1(0), xi1(T))`` from ``xi1_values`` (higher derivatives 0, both of
    the given sign) with :func:`.plan_rest_to_rest`. With the default candidates every
    one of 90 random rest-to-rest tasks tried (base moves up to 2 m per axis, q3 changes
    up to 1 rad, q4 up to 0.5 rad with |q4| <= 1.2 rad, T = 5, 10, 20 s) had a regular plan.

    Parameters
    ----------
    model, q_start, q_goal, duration
        As for :func:`.plan_rest_to_rest`.
    xi1_values : sequence of float
        Candidate magnitudes (m/s^2), > 0.
    sign : float
        +1 or -1, the sign of xi1 (ERRATA 8 recommends +1: negative choices can make
        link 4 turn orthogonal to link 3, c34 = 0).
    **kwargs
        Passed to :func:`.plan_rest_to_rest` (limits, thresholds).

    Returns
    -------
    RestToRestPlan
        Its ``report.search`` lists the accepted candidates, least peak acceleration first.

    Raises
    ------
    PlanError
        ``parameter="xi_search"`` if no candidate gives an acceptable plan (the message
        counts the reasons); argument errors as :func:`.plan_rest_to_rest`.
    """
    vals = as_magnitudes(xi1_values)
    sgn = math.copysign(1.0, sign)
    coarse = dict(kwargs)
    coarse.setdefault("samples", COARSE_SAMPLES)
    accepted, reasons = [], {}
    for a in vals:
        for b in vals:
            try:
                p = plan_rest_to_rest(model, q_start, q_goal, duration, (sgn * a, 0, 0, 0),
                                      (sgn * b, 0, 0, 0), **coarse)
            except PlanError as exc:
                if exc.parameter in ("q_start", "q_goal", "duration"):
                    raise
                reasons[exc.parameter] = reasons.get(exc.parameter, 0) + 1
                continue
            r = p.report
            accepted.append((r.peak_acceleration, sgn * a, sgn * b, max(r.peak_effort)))
    if not accepted:
        raise PlanError("xi_search", f"no candidate xi1 pair gives a regular plan within the "
                        f"limits (refusals: {reasons})")
    accepted.sort()
    _, a, b, _ = accepted[0]
    plan = plan_rest_to_rest(model, q_start, q_goal, duration, (a, 0, 0, 0), (b, 0, 0, 0),
                             **kwargs)
    plan.report = dataclasses.replace(
        plan.report, search=tuple(SearchCandidate(x0, xT, pe, pa)
                                  for pa, x0, xT, pe in accepted),
        xi_start_choice=XiChoice.SEARCH, xi_goal_choice=XiChoice.SEARCH)
    return plan


def plan_from_state(model, q_start, qdot_start, q_goal, duration, xi_start=None,
                    xi_goal=None, *, xi1_values=DEFAULT_XI1_SEARCH, signs=(1.0, -1.0),
                    max_duration: float | None = None, duration_growth: float = 1.5,
                    **kwargs) -> RestToRestPlan:
    """Plan from a measured, possibly moving, state to rest at a goal (ERRATA 7).

    The start conditions are ``flat_outputs(model, q_start, qdot_start, xi_start)``, the
    goal conditions ERRATA 8's rest conditions with ``xi_goal`` (see
    :mod:`.plan_construction`): the plan's ``q(0), qdot(0)`` are the measured ones (to
    ~1e-15) and it ends at rest at ``q_goal`` at T. The checks of
    :func:`.plan_rest_to_rest` (plus ``psi``'s sign, which a moving start can violate)
    hold along the whole plan or it is refused. With ``qdot_start = 0`` and given
    ``xi_start``, ``xi_goal`` the plan is exactly :func:`.plan_rest_to_rest`'s.

    Choice of the compensator values (``xi_start=None`` and/or ``xi_goal=None``)
    ------------------------------------------------------------------------------
    The search tries ``xi_start = (s a, 0, 0, 0)`` and ``xi_goal = (s b, 0, 0, 0)`` for the
    magnitudes ``a`` (if ``xi_start`` is None) and ``b`` (if ``xi_goal`` is None) in
    ``xi1_values``, a given value staying fixed. The signs ``s`` are tried in the order
    of ``signs``, the next one only if no candidate of the previous one is accepted:
    ERRATA 8 recommends xi1 > 0 (negative choices can cross c34 = 0, and from a moving
    state they can make psi vanish). A given value fixes the sign. Candidates are checked
    on a coarse grid (``COARSE_SAMPLES`` unless ``samples`` is given); among the accepted
    ones the plan with the smallest peak base effort ``max(|tau_x|, |tau_y|)`` wins (ties:
    smaller peak acceleration). It is re-planned and re-checked on the full grid (if that
    refuses it, the next best candidate is taken).

    Parameters
    ----------
    model : XYRRModel
        The controller's model (k3 = l3 is required).
    q_start, qdot_start : array_like, shape (4,)
        Measured joint positions and velocities (m, m, rad, rad; q4 relative, and their
        rates).
    q_goal : array_like, shape (4,)
        Rest goal.
    duration : float
        T > 0 (s).
    xi_start : array_like, shape (4,), optional
        Compensator start ``(xi1, xi1', xi1'', xi1''')`` (m/s^2 ... m/s^5); None: search.
    xi_goal : array_like, shape (4,), optional
        Compensator value at T (``xi1 != 0``); None: search.
    xi1_values : sequence of float
        Candidate magnitudes of the search (m/s^2), > 0.
    signs : sequence of {+1, -1}
        Signs of the search, in order of preference (ignored if a value is given).
    max_duration : float, optional
        If given (> T) and no acceptable plan exists for T, re-plan with
        ``T * duration_growth^k`` (k = 1, 2, ...) up to ``max_duration``. The plan's
        ``duration`` is then the longer one. Default None: never extend (refuse instead).
    duration_growth : float
        > 1, the factor between successive durations.
    **kwargs
        ``samples``, ``xi1_min``, ``c34_min``, ``effort_limit``, ``position_min``,
        ``position_max`` as for :func:`.plan_rest_to_rest`.

    Returns
    -------
    RestToRestPlan
        Its report has ``xi_start_choice``, ``xi_goal_choice``, ``duration_requested``
        (the asked T), ``plan_time_s`` (wall time of the call) and, after a search,
        ``search``: every accepted candidate, best first.

    Raises
    ------
    PlanError
        Argument errors by name (``q_start``, ``qdot_start``, ``q_goal``, ``duration``,
        ``xi_start``, ``xi_goal``, ``xi1_values``, ``signs``, ``max_duration``,
        ``duration_growth``); with given values the violated condition as
        :func:`.plan_rest_to_rest` does (with its time); after a search that accepts
        nothing ``parameter="xi_search"``, the message counting the refusals by
        condition with the first of each (also in ``reasons``). When durations were
        extended the message lists them.
    """
    t_wall = time.perf_counter()
    q0 = as_vector("q_start", q_start, 4)
    v0 = as_vector("qdot_start", qdot_start, 4)
    qd = as_vector("q_goal", q_goal, 4)
    T0 = as_duration(duration)
    xs = None if xi_start is None else as_vector("xi_start", xi_start, 4)
    xg = None if xi_goal is None else as_vector("xi_goal", xi_goal, 4)
    vals = as_magnitudes(xi1_values)
    sgns = [float(v) for v in signs]
    if not sgns or any(v not in (1.0, -1.0) for v in sgns):
        raise PlanError("signs", f"must be +1 and/or -1, got {signs!r}")
    durations = _durations(T0, max_duration, duration_growth)
    last = None
    for T in durations:
        try:
            if xs is not None and xg is not None:
                plan = construct_plan(model, q0, v0, qd, T, xs, xg, **kwargs)
            else:
                plan = _search_from_state(model, q0, v0, qd, T, xs, xg, vals, sgns, kwargs)
        except PlanError as exc:
            if exc.parameter in ("q_start", "q_goal", "xi_start", "xi_goal") and \
                    exc.time is None:
                raise              # the state or a given value itself: no T can help
            last = exc
            continue
        plan.report = dataclasses.replace(
            plan.report, xi_start_choice=XiChoice.SEARCH if xs is None else XiChoice.GIVEN,
            xi_goal_choice=XiChoice.SEARCH if xg is None else XiChoice.GIVEN,
            duration_requested=T0, plan_time_s=time.perf_counter() - t_wall)
        return plan
    if len(durations) > 1:
        last.args = (f"{last} (durations tried: "
                     f"{', '.join(f'{d:.4g}' for d in durations)} s)",)
    raise last


def _durations(T0, max_duration, duration_growth) -> list:
    """T0 and, up to ``max_duration``, its growth by ``duration_growth`` (s)."""
    durations = [T0]
    if max_duration is None:
        return durations
    try:
        Tmax = float(max_duration)
    except (TypeError, ValueError):
        Tmax = math.nan
    if not (math.isfinite(Tmax) and Tmax >= T0):
        raise PlanError("max_duration", f"must be a number >= duration = {T0:g} s, "
                        f"got {max_duration!r}")
    g = float(duration_growth)
    if not (math.isfinite(g) and g > 1.0):
        raise PlanError("duration_growth", f"must be > 1, got {duration_growth!r}")
    while durations[-1] * g <= Tmax * (1.0 + 1e-12):
        durations.append(durations[-1] * g)
    return durations


def _search_from_state(model, q0, v0, qd, T, xs, xg, vals, sgns, kwargs):
    """The compensator search of :func:`plan_from_state` for one duration."""
    coarse = dict(kwargs)
    coarse.setdefault("samples", COARSE_SAMPLES)
    reasons = {}

    def refused(exc):
        n, first = reasons.get(exc.parameter, (0, str(exc)))
        reasons[exc.parameter] = (n + 1, first)

    fixed = xs if xs is not None else xg
    if fixed is not None and fixed[0] != 0.0:
        sgns = [math.copysign(1.0, fixed[0])]           # a given value fixes the sign
    for sgn in sgns:
        starts = [xs] if xs is not None else [np.array([sgn * a, 0.0, 0.0, 0.0]) for a in vals]
        goals = [xg] if xg is not None else [np.array([sgn * b, 0.0, 0.0, 0.0]) for b in vals]
        accepted = []
        for k0, s0 in enumerate(starts):
            for kg, g0 in enumerate(goals):
                try:
                    p = construct_plan(model, q0, v0, qd, T, s0, g0, **coarse)
                except PlanError as exc:
                    if exc.parameter in ("q_start", "q_goal") and exc.time is None:
                        raise                           # the state itself is singular
                    refused(exc)
                    continue
                r = p.report
                accepted.append((max(r.peak_effort), r.peak_acceleration, k0, kg))
        accepted.sort()
        for _, _, k0, kg in accepted:
            try:
                plan = construct_plan(model, q0, v0, qd, T, starts[k0], goals[kg], **kwargs)
            except PlanError as exc:    # the coarse grid missed a violation: next best
                refused(exc)
                continue
            plan.report = dataclasses.replace(plan.report, search=tuple(
                SearchCandidate(float(starts[i][0]), float(goals[j][0]), pe, pa)
                for pe, pa, i, j in accepted))
            return plan
    detail = "; ".join(f"{k}: {n}x, first '{m}'" for k, (n, m) in reasons.items())
    what = " and ".join(n for n, v in (("xi_start", xs), ("xi_goal", xg)) if v is None)
    raise PlanError("xi_search", f"no {what} of magnitude in {vals} m/s^2 (signs "
                    f"{sgns}) gives a regular plan within the limits for T = {T:g} s "
                    f"({detail})", reasons=reasons)
