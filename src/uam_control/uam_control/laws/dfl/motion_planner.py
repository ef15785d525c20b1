"""The rest-to-rest DFL motion a goal asks for, within the robot's limits (no rclpy).

One function for the supervisor's trial plan (a goal is refused before it starts) and
the controller's plan (the law it runs), so that both agree:

* compensator end values given by the goal: used as they are;
* none given: the paper's values (``dfl.compensator_start`` / ``compensator_end``,
  ERRATA 9) first, so that the paper's examples are the paper's; if that plan is refused
  (irregular, or beyond the effort or position limits), the search of
  :func:`.plan_from_state` over the end values and their signs (the turning direction
  of the links), which keeps the regular candidate of least peak base effort;
* nothing fits in T: the goal is refused naming the shortest T found that fits
  (T x 1.25^k up to ``LONGEST`` x T, then bisection to 2 %);
* T = 0: as fast as the limits allow (the shortest T found from ``FASTEST_FROM``).
"""

from __future__ import annotations

import math

import numpy as np

from .plan_construction import construct_plan, plan_rest_to_rest
from .plan_error import PlanError
from .plan_search import plan_from_state

__all__ = ["plan_motion", "shortest_duration", "LONGEST", "FASTEST_FROM"]

#: Longest motion looked for, as a multiple of the asked T (and at most ``LONGEST_S``).
LONGEST = 16.0
LONGEST_S = 600.0
#: s: where the search for the fastest motion (T = 0) starts, and the margin on the
#: fastest found (efforts scale about as 1/T^2: 1.05 leaves ~10 % of the limit).
FASTEST_FROM = 1.0
FASTEST_MARGIN = 1.05
_GROWTH = 1.25
_BISECTIONS = 4
#: Grid of the checks while T is bracketed (the plans' own is 1001 points), and the
#: compensator magnitudes tried there (m/s^2; the plan at the T found searches them all).
BRACKET_SAMPLES = 201
BRACKET_XI1 = (0.05, 0.2, 0.8, 3.2)
#: Full searches at T / 1.25^k below the bracketed T.
REFINE_STEPS = 3
#: Refusals about the state or a given value, which no other T or search can change.
_FINAL = ("q_start", "q_goal", "xi_start", "xi_goal")


def _plan_at(model, q_start, q_goal, T, xi_start, xi_goal, defaults, limits):
    if xi_start and xi_goal:
        return plan_rest_to_rest(model, q_start, q_goal, T, xi_start, xi_goal, **limits)
    if not xi_start and not xi_goal:
        try:
            return plan_rest_to_rest(model, q_start, q_goal, T, defaults[0], defaults[1],
                                     **limits)
        except PlanError as error:
            if error.parameter in _FINAL and error.time is None:
                raise
    return plan_from_state(model, q_start, np.zeros(4), q_goal, T, xi_start or None,
                           xi_goal or None, **limits)


def _fits(model, q_start, q_goal, T, xi_start, xi_goal, defaults, limits):
    try:
        return _plan_at(model, q_start, q_goal, T, xi_start, xi_goal, defaults, limits)
    except PlanError as error:
        if error.parameter in _FINAL and error.time is None:
            raise
        return None


def _fits_roughly(model, q_start, q_goal, T, xi_start, xi_goal, defaults, limits) -> bool:
    """Whether some candidate fits in T, on ``BRACKET_SAMPLES`` points and the
    ``BRACKET_XI1`` magnitudes, stopping at the first that does."""
    rough = dict(limits, samples=BRACKET_SAMPLES)
    if not xi_start and not xi_goal and _fits(model, q_start, q_goal, T, tuple(defaults[0]),
                                              tuple(defaults[1]), defaults, rough) is not None:
        return True
    for sign in (1.0, -1.0):
        starts = [xi_start] if xi_start else [(sign * a, 0, 0, 0) for a in BRACKET_XI1]
        ends = [xi_goal] if xi_goal else [(sign * b, 0, 0, 0) for b in BRACKET_XI1]
        for a in starts:
            for b in ends:
                try:
                    construct_plan(model, q_start, np.zeros(4), q_goal, T, np.asarray(a),
                                   np.asarray(b), **rough)
                    return True
                except PlanError as error:
                    if error.parameter in _FINAL and error.time is None:
                        raise
    return False


def shortest_duration(model, q_start, q_goal, above: float, longest: float, *,
                      xi_start=(), xi_goal=(), defaults, **limits):
    """The shortest T in ``(above, longest]`` (s) found to fit, and its plan; ``(None,
    None)`` if none up to ``longest``. T is bracketed on a grid of ``BRACKET_SAMPLES``
    (5x faster than the plans' own), then planned and checked on the plans' grid; if that
    refuses it, the bracketing goes on above it."""
    args = (model, q_start, q_goal)
    rest = (xi_start, xi_goal, defaults, limits)
    low, T = above, above * _GROWTH
    while T <= longest * (1 + 1e-12):
        if not _fits_roughly(*args, T, *rest):
            low, T = T, T * _GROWTH
            continue
        for _ in range(_BISECTIONS):
            mid = 0.5 * (low + T)
            if _fits_roughly(*args, mid, *rest):
                T = mid
            else:
                low = mid
        plan = None
        for _ in range(4):       # the full grid may see what the bracket's missed
            plan = _fits(*args, T, *rest)
            if plan is not None:
                break
            T *= 1.05
        if plan is None:
            low, T = T, T * _GROWTH       # on above it
            continue
        # The full search has more candidates than the bracket: shorter may fit too.
        for _ in range(REFINE_STEPS):
            shorter = T / _GROWTH
            if shorter <= above:
                break
            p = _fits(*args, shorter, *rest)
            if p is None:
                break
            T, plan = shorter, p
        return T, plan
    return None, None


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
        ``parameter="duration"`` naming the shortest T found when nothing fits in T (or
        up to the longest looked for); the state's or a given value's refusal as is.
    """
    xi_start, xi_goal = tuple(xi_start or ()), tuple(xi_goal or ())
    T = float(duration)
    if not math.isfinite(T) or T < 0.0:
        raise PlanError("duration", f"must be >= 0 s (0: as fast as the limits allow), "
                        f"got {duration!r}")
    if T == 0.0:
        fastest, plan = shortest_duration(model, q_start, q_goal, FASTEST_FROM / _GROWTH,
                                          LONGEST_S, xi_start=xi_start, xi_goal=xi_goal,
                                          defaults=defaults, **limits)
        if plan is None:
            raise PlanError("duration", f"no motion within the limits found from "
                            f"{FASTEST_FROM:g} s up to {LONGEST_S:g} s")
        # A margin: the fastest runs at the effort limit of the model, and the robot is
        # not the model (a 10 % heavier one would need more than the limit).
        return _fits(model, q_start, q_goal, fastest * FASTEST_MARGIN, xi_start, xi_goal,
                     defaults, limits) or plan
    try:
        return _plan_at(model, q_start, q_goal, T, xi_start, xi_goal, defaults, limits)
    except PlanError as error:
        if error.parameter in _FINAL and error.time is None:
            raise
        why = error
    longest = min(LONGEST * T, max(LONGEST_S, T))
    shortest, _ = shortest_duration(model, q_start, q_goal, T, longest, xi_start=xi_start,
                                    xi_goal=xi_goal, defaults=defaults, **limits)
    if shortest is None:
        raise PlanError("duration", f"no motion within the limits in T = {T:g} s ({why}), "
                        f"nor in any T up to {longest:g} s") from why
    refusal = PlanError("duration", f"no motion within the limits in T = {T:g} s ({why}); "
                        f"the shortest found is T = {shortest:.3g} s (duration 0: as fast as "
                        f"the limits allow)")
    refusal.shortest = shortest     # (a plan at it was found: it fits)
    raise refusal from why
