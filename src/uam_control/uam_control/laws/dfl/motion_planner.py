"""The rest-to-rest DFL motion a goal asks for, within the robot's limits (no rclpy).

One function for the supervisor's trial plan (a goal is refused before it starts) and
the controller's plan (the law it runs), so that both agree.

Time scaling
------------
From rest to rest, the plan of duration T with compensator end values
``xi1 = sigma / T^2`` (higher derivatives 0) is one geometric path run at the speed
1/T: every boundary condition of ERRATA 8 scales as ``z^(j) ~ T^-j`` (``xi1 ~ T^-2``,
``xi1^2 ~ T^-4``), and so do the shape terms of
:func:`.plan_construction.shape_polynomial` (free polynomial degrees of freedom, in
``s = t/T``, that no boundary condition sees). So a *shape* (``sigma = (sigma_0,
sigma_T)``, m, and the shape terms, m) has the same
regularity margins and joint ranges at every T, and its peak base effort scales exactly
as ``1/T^2`` (without base friction; with it, effort still falls with T). For each shape
there is one shortest T within the effort limits, ``T_ref sqrt(peak(T_ref) / limit)``,
and it fits at every longer T. The planner therefore:

* uses the compensator end values a goal gives as they are (absolute values do not
  time-scale, so there T is searched by growth and bisection);
* otherwise tries the paper's values (``dfl.compensator_start`` / ``compensator_end``,
  ERRATA 9) first, so that the paper's examples are the paper's;
* otherwise the search of :func:`.plan_from_state` over absolute end values at T (the
  least-effort regular candidate; measured on the goal breadth bench, these motions end
  within the goal's tolerance, where the least-effort *shapes* below can be wiggly
  motions, near the regularity limits, that miss it);
* when nothing fits in T (and for ``duration: 0``): screens the shapes ``SHAPE_SIGMA``
  (both signs: the turning direction of the links) once, optimizes the shape terms of
  the best (Nelder-Mead, least shortest T, keeping its regularity margins: nearer c34 = 0
  or xi1 = 0 the links turn faster and the motion is harder to track), and plans with
  the shape of least peak effort, i.e. of least shortest T (the two base joints share one
  limit);
* refuses a T shorter than that shape's, naming it (``PlanError.shortest``), and plans
  ``duration: 0`` at it times ``FASTEST_MARGIN``.

Every plan returned is checked on the plans' own grid; so is the shortest T named.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from .plan_checks import C34_MIN, XI1_MIN, SearchCandidate, XiChoice
from .plan_construction import construct_plan, plan_rest_to_rest
from .plan_error import PlanError, as_vector
from .plan_search import plan_from_state

__all__ = ["plan_motion", "shortest_shapes", "Shape", "SHAPE_SIGMA", "FASTEST_MARGIN"]

#: Shapes screened, ``sigma = xi1 T^2`` (m): magnitudes at the paper's T = 10 s, the
#: paper's values (0.4 -> 0.2 m/s^2 at 10 s) among them.
REFERENCE_T = 10.0
SHAPE_SIGMA = tuple(v * REFERENCE_T ** 2 for v in (0.05, 0.2, 0.4, 0.8, 3.2))
#: Shape terms per flat output (:func:`.plan_construction.shape_polynomial`), the
#: optimizer's evaluations (Nelder-Mead from none, first steps of ``SHAPE_STEP`` m) and
#: its grid.
SHAPE_TERMS = 2
SHAPE_STEP = 0.3
OPTIMIZER_EVALUATIONS = 60
OPTIMIZER_SAMPLES = 151
#: Grid of the screening (the plans' own is at least 4001 points).
SCREEN_SAMPLES = 201
#: Margin on the shortest T over the screening's estimate, and its growth when the
#: plans' grid sees a little more effort than the screening's.
SHORTEST_MARGIN = 1.01
_BUMP = 1.01
_BUMPS = 4
#: Shapes measured on the plans' grid before the shortest T is named.
EXACT_SHAPES = 3
#: The fastest runs at the effort limit of the model, and the robot is not the model
#: (efforts scale as 1/T^2: 1.05 leaves ~10 % of the limit).
FASTEST_MARGIN = 1.05
#: Refusals about the state or a given value, which no other T or shape can change.
_FINAL = ("q_start", "q_goal", "xi_start", "xi_goal")


class Shape(NamedTuple):
    """A compensator shape the screening accepted."""

    shortest: float              # s, within the effort limits (0 without them)
    sigma_start: np.ndarray      # (4,), m: xi_start = sigma_start / T^2
    sigma_goal: np.ndarray       # (4,), m
    peak_effort: float           # N, max(|tau_x|, |tau_y|) at REFERENCE_T
    peak_acceleration: float     # m/s^2, max |a| at REFERENCE_T
    terms: np.ndarray | None = None   # (2, SHAPE_TERMS), m: the optimizer's shape terms
    margin: float = math.inf     # distance to the regularity thresholds (1: at them)


def _final(error: PlanError) -> bool:
    return error.parameter in _FINAL and error.time is None


def _base_limit(model, limits) -> np.ndarray | None:
    """The base joints' effort limits (N), None when not checked."""
    limit = limits.get("effort_limit")
    limit = model.effort_limit if limit is None else limit
    if limit is False:
        return None
    limit = np.asarray(limit, dtype=float).reshape(-1)[:2]
    # (0 means "not checked", as in the plan checks; +inf checks nothing either)
    return limit if np.any((limit > 0.0) & np.isfinite(limit)) else None


def shortest_shapes(model, q_start, q_goal, **limits) -> list:
    """The regular shapes within the position limits, shortest T first.

    Returns
    -------
    list of Shape
        The screening's estimate of the shortest T (s) within the effort limits, the
        shape's end values (m, as compensator values ``(sigma, 0, 0, 0)``; ``xi = sigma /
        T^2``) and its peaks at ``REFERENCE_T``.

    Raises
    ------
    PlanError
        The state's or the goal's own refusal; ``xi_search`` when no shape is regular
        within the position limits (the reasons counted).
    """
    limit = _base_limit(model, limits)
    q0, qd = np.asarray(q_start, dtype=float), np.asarray(q_goal, dtype=float)
    shapes, reasons = [], {}
    for sign in (1.0, -1.0):
        for a in SHAPE_SIGMA:
            for b in SHAPE_SIGMA:
                shape = Shape(0.0, np.array([sign * a, 0.0, 0.0, 0.0]),
                              np.array([sign * b, 0.0, 0.0, 0.0]), 0.0, 0.0)
                try:
                    shapes.append(_screened(model, q0, qd, shape, limit, limits,
                                            SCREEN_SAMPLES))
                except PlanError as error:
                    if _final(error):
                        raise
                    n, first = reasons.get(error.parameter, (0, str(error)))
                    reasons[error.parameter] = (n + 1, first)
    if not shapes:
        detail = "; ".join(f"{k}: {n}x, first '{m}'" for k, (n, m) in reasons.items())
        raise PlanError("xi_search", f"no compensator shape gives a regular plan within the "
                        f"position limits ({detail})", reasons=reasons)
    shapes.sort(key=lambda s: (s.shortest, s.peak_acceleration))
    if limit is not None:
        better = _optimized(model, q0, qd, shapes[0], limit, limits)
        if better is not None:
            shapes.insert(0, better)
    return shapes


def _screened(model, q0, qd, shape, limit, limits, samples) -> Shape:
    """``shape`` with its peaks at ``REFERENCE_T`` and shortest T, or the PlanError."""
    T = REFERENCE_T
    p = construct_plan(model, q0, np.zeros(4), qd, T, shape.sigma_start / T ** 2,
                       shape.sigma_goal / T ** 2, shape_terms=shape.terms,
                       **dict(limits, effort_limit=False, samples=samples))
    r = p.report
    peak = np.asarray(r.peak_effort, dtype=float)
    ratio = 0.0 if limit is None else max(
        (float(peak[j] / limit[j]) for j in range(2) if limit[j] > 0), default=0.0)
    # Each regularity condition relative to its threshold (scale-invariant: xi1 and the
    # psi factor scale as 1/T^2 with the end values they are measured against).
    xi_end = min(abs(float(shape.sigma_start[0])), abs(float(shape.sigma_goal[0]))) / T ** 2
    margin = min(r.min_c34 / C34_MIN, r.min_xi1 / (XI1_MIN * xi_end),
                 r.min_psi_factor / (XI1_MIN * xi_end))
    return shape._replace(shortest=T * math.sqrt(ratio), peak_effort=float(peak.max()),
                          peak_acceleration=r.peak_acceleration, margin=float(margin))


def _optimized(model, q0, qd, shape, limit, limits) -> Shape | None:
    """``shape`` with the shape terms of least shortest T Nelder-Mead finds from none
    (``OPTIMIZER_EVALUATIONS``) without coming nearer the regularity thresholds than
    ``shape`` itself, or None if they do not shorten it by 1 %."""
    def shortest(u):
        try:
            candidate = _screened(model, q0, qd, shape._replace(
                terms=u.reshape(2, SHAPE_TERMS)), limit, limits, OPTIMIZER_SAMPLES)
        except PlanError:
            return 1e9          # irregular or out of range: worse than any plan
        # Less effort, not less regularity: a path nearer c34 = 0 or xi1 = 0 turns the
        # links faster and is harder to track (its end misses the tolerance).
        return candidate.shortest if candidate.margin >= floor else 1e9
    n = 2 * SHAPE_TERMS
    try:
        # the shape without terms, on the optimizer's grid: its margin is the floor
        first = _screened(model, q0, qd, shape, limit, limits, OPTIMIZER_SAMPLES)
    except PlanError:
        return None
    floor, start = first.margin, first.shortest
    result = minimize(shortest, np.zeros(n), method="Nelder-Mead", options=dict(
        maxfev=OPTIMIZER_EVALUATIONS, initial_simplex=np.vstack(
            [np.zeros(n), SHAPE_STEP * np.eye(n)])))
    if not result.fun < 0.99 * start:
        return None
    try:
        return _screened(model, q0, qd, shape._replace(
            terms=result.x.reshape(2, SHAPE_TERMS)), limit, limits, SCREEN_SAMPLES)
    except PlanError:
        return None


def _at(model, q0, qd, T, shape, limits, shapes=()):
    """The plan of ``shape`` at T on the plans' grid, or the PlanError refusing it; its
    report lists ``shapes`` as the search's candidates, at T."""
    plan = plan_rest_to_rest(model, q0, qd, T, shape.sigma_start / T ** 2,
                             shape.sigma_goal / T ** 2, shape_terms=shape.terms, **limits)
    scale = (REFERENCE_T / T) ** 2
    plan.report = dataclasses.replace(
        plan.report, xi_start_choice=XiChoice.SEARCH, xi_goal_choice=XiChoice.SEARCH,
        search=tuple(SearchCandidate(float(c.sigma_start[0]) / T ** 2,
                                     float(c.sigma_goal[0]) / T ** 2,
                                     c.peak_effort * scale, c.peak_acceleration * scale)
                     for c in shapes or (shape,)))
    return plan


def _shortest_plan(model, q0, qd, shapes, limits, at_least: float = 0.0):
    """The shortest T (s, >= ``at_least``) of the best shape the plans' grid accepts, the
    shape and its plan; ``(None, None, None)`` if it refuses them all.

    The screening's grid can miss a narrow peak of effort (a start near ``cos q4 = 0``
    has them), so the first ``EXACT_SHAPES`` shapes are measured again on the plans' own
    grid at ``REFERENCE_T`` (their scaling is exact) and the best of those is taken."""
    limit = _base_limit(model, limits)
    exact = []
    for shape in shapes:
        if len(exact) == EXACT_SHAPES:
            break
        try:
            exact.append(_screened(model, q0, qd, shape, limit, limits, None))
        except PlanError:
            continue               # the plans' grid sees a violation the screening missed
    for shape in sorted(exact, key=lambda s: (s.shortest, s.peak_acceleration)):
        T = max(shape.shortest * SHORTEST_MARGIN, at_least)
        if T <= 0.0:
            continue           # no effort limit: no shortest
        for _ in range(_BUMPS):
            try:
                return T, shape, _at(model, q0, qd, T, shape, limits)
            except PlanError as error:
                if error.parameter != "effort_limit":
                    break      # the plans' grid at T sees a violation: next shape
                T *= _BUMP
    return None, None, None


#: Compensator values given by the goal: no time scaling (the values are absolute), so T
#: is searched by growth (``GIVEN_GROWTH``, up to ``GIVEN_LONGEST`` x T or 600 s) and
#: ``GIVEN_BISECTIONS`` bisections: "the shortest found", not a proven minimum.
GIVEN_GROWTH = 1.25
GIVEN_LONGEST = 16.0
GIVEN_BISECTIONS = 4
GIVEN_FASTEST_FROM = 1.0


def _plan_given(model, q0, qd, T, xi_start, xi_goal, limits):
    if xi_start and xi_goal:
        return plan_rest_to_rest(model, q0, qd, T, xi_start, xi_goal, **limits)
    return plan_from_state(model, q0, np.zeros(4), qd, T, xi_start or None,
                           xi_goal or None, **limits)


def _fits_given(model, q0, qd, T, xi_start, xi_goal, limits):
    try:
        return _plan_given(model, q0, qd, T, xi_start, xi_goal, limits)
    except PlanError as error:
        if _final(error):
            raise
        return None


def _given_shortest(model, q0, qd, above, xi_start, xi_goal, limits):
    """The shortest T (s) above ``above`` found to fit with the given values, and its
    plan; ``(None, None)`` if none does up to the longest looked for."""
    longest = min(GIVEN_LONGEST * above, 600.0)
    low, T = above, above * GIVEN_GROWTH
    while T <= longest:
        plan = _fits_given(model, q0, qd, T, xi_start, xi_goal, limits)
        if plan is None:
            low, T = T, T * GIVEN_GROWTH
            continue
        for _ in range(GIVEN_BISECTIONS):
            mid = 0.5 * (low + T)
            shorter = _fits_given(model, q0, qd, mid, xi_start, xi_goal, limits)
            if shorter is None:
                low = mid
            else:
                T, plan = mid, shorter
        return T, plan
    return None, None


def _with_given_values(model, q0, qd, T, xi_start, xi_goal, limits):
    """:func:`plan_motion` with compensator values the goal gives (one or both)."""
    if T == 0.0:
        fastest, plan = _given_shortest(model, q0, qd, GIVEN_FASTEST_FROM / GIVEN_GROWTH,
                                        xi_start, xi_goal, limits)
        if plan is None:
            raise PlanError("duration", "no motion within the limits with the given "
                            "compensator values up to 600 s")
        return _fits_given(model, q0, qd, fastest * FASTEST_MARGIN, xi_start, xi_goal,
                           limits) or plan
    try:
        return _plan_given(model, q0, qd, T, xi_start, xi_goal, limits)
    except PlanError as error:
        if _final(error):
            raise
        why = error
    shortest, _ = _given_shortest(model, q0, qd, T, xi_start, xi_goal, limits)
    if shortest is None:
        raise PlanError("duration", f"no motion within the limits in T = {T:g} s ({why}) "
                        f"with the given compensator values, nor in any T up to "
                        f"{min(GIVEN_LONGEST * T, 600.0):g} s") from why
    shortest = _round_up(shortest)
    refusal = PlanError("duration", f"no motion within the limits in T = {T:g} s ({why}) "
                        f"with the given compensator values; the shortest found is T = "
                        f"{shortest:g} s (or leave the values to the planner)")
    refusal.shortest = shortest
    raise refusal from why


def _round_up(value: float, digits: int = 4) -> float:
    """``value`` rounded up to ``digits`` significant digits (a T named must still fit)."""
    scale = 10.0 ** (digits - 1 - math.floor(math.log10(value)))
    return math.ceil(value * scale) / scale


def plan_motion(model, q_start, q_goal, duration: float, *, xi_start=(), xi_goal=(),
                defaults, **limits):
    """The plan of a rest-to-rest goal (module docstring for the choices).

    Parameters
    ----------
    model : XYRRModel
        The controller's model.
    q_start, q_goal : array_like, shape (4,)
        Rest configurations (m, m, rad, rad).
    duration : float
        T (s); 0: as fast as the limits allow.
    xi_start, xi_goal : sequence of 4 float, or empty
        Compensator values the goal gives (empty: chosen).
    defaults : (sequence, sequence)
        The paper's compensator values, tried first when none is given.
    **limits
        ``effort_limit``, ``position_min``, ``position_max`` of :func:`.plan_rest_to_rest`.

    Returns
    -------
    RestToRestPlan
        Its ``duration`` is the T it was planned for.

    Raises
    ------
    PlanError
        ``parameter="duration"`` naming the shortest T found (also as ``.shortest``, s)
        when nothing fits in T; the state's or a given value's refusal as is.
    """
    xi_start, xi_goal = tuple(xi_start or ()), tuple(xi_goal or ())
    T = float(duration)
    if not math.isfinite(T) or T < 0.0:
        raise PlanError("duration", f"must be >= 0 s (0: as fast as the limits allow), "
                        f"got {duration!r}")
    q0, qd = as_vector("q_start", q_start, 4), as_vector("q_goal", q_goal, 4)
    if xi_start or xi_goal:
        return _with_given_values(model, q0, qd, T, xi_start, xi_goal, limits)
    why = None
    if T > 0.0:
        try:
            return plan_rest_to_rest(model, q0, qd, T, defaults[0], defaults[1], **limits)
        except PlanError as error:
            if _final(error):
                raise
            why = error
        # Then the search over absolute end values at T (plan_search): among plans that
        # fit, its least-effort candidate keeps the most regularity margin, and its
        # motions are the ones tracked to the goal's tolerance in one go.
        try:
            return plan_from_state(model, q0, np.zeros(4), qd, T, **limits)
        except PlanError as error:
            if _final(error):
                raise
    shapes = shortest_shapes(model, q0, qd, **limits)
    if T == 0.0:
        if _base_limit(model, limits) is None:
            raise PlanError("duration", "0 (as fast as the limits allow) needs an effort "
                            "limit")
        fastest, shape, _ = _shortest_plan(model, q0, qd, shapes, limits)
        if fastest is None:
            raise PlanError("duration", "no compensator shape gives a regular plan within "
                            "the limits")
        return _at(model, q0, qd, fastest * FASTEST_MARGIN, shape, limits, shapes)
    fits = [s for s in shapes if s.shortest * SHORTEST_MARGIN <= T]
    for shape in fits:
        try:
            return _at(model, q0, qd, T, shape, limits, shapes)
        except PlanError as error:
            why = error        # the screening's grid missed it: the next shape
    shortest, _, _ = _shortest_plan(model, q0, qd, shapes, limits, at_least=T)
    if shortest is None:
        raise PlanError("duration", f"no motion within the limits in T = {T:g} s ({why}), "
                        "and no compensator shape fits in any T") from why
    shortest = _round_up(shortest)
    refusal = PlanError("duration", f"no motion within the limits in T = {T:g} s ({why}); "
                        f"the shortest found is T = {shortest:g} s (duration 0: as fast as "
                        f"the limits allow)")
    refusal.shortest = shortest     # (a plan at it was found: it fits, and so does any longer T)
    raise refusal from why
