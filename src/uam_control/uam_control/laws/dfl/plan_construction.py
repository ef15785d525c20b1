"""Construction of DFL plans to rest on the flat outputs (Sect. VI-A), no rclpy.

Each output ``z_i(t)``, ``t in [0, T]``, is a degree-11 polynomial meeting twelve
boundary conditions: ``z, z', ..., z^(5)`` at both ends, plus optional shape terms that
vanish there with five derivatives (:func:`shape_polynomial`). At a rest state with compensator
value ``xi = (xi1, xi1', xi1'', xi1''')`` they are ERRATA 8's

    z = z(q),  z' = 0,  z'' = xi1 e4,  z''' = xi1' e4,
    z'''' = xi1'' e4 - xi1^2 t34/(k4 - lambda34) n4,
    z''''' = xi1''' e4 - 4 xi1 xi1' t34/(k4 - lambda34) n4.

Nothing needs rest at t = 0: ERRATA 7's flatness map gives ``z, ..., z^(5)`` from *any*
``(q, qdot, xi)`` (``z, z'`` fixed by the state, ``z'', ..., z^(5)`` by the free
compensator start), so :func:`construct_plan` starts from a measured, possibly moving,
state and the plan's ``q(0), qdot(0)`` are the measured ones to round-off. Every plan is
checked by :mod:`.plan_checks` before it is returned.
"""

from __future__ import annotations

import math

import numpy as np

from .flat_outputs import XYRRFlatness
from .plan import RestToRestPlan
from .plan_checks import C34_MIN, XI1_MIN, check_ends, check_plan
from .plan_error import as_duration, as_vector
from .settings import DEFAULT_XI_GOAL, DEFAULT_XI_START

__all__ = ["plan_rest_to_rest", "construct_plan"]


def _boundary(flat, q, xi, qdot=(0.0, 0.0, 0.0, 0.0)):
    """``z, ..., z^(5)`` at a state with compensator value ``xi``, as 12 floats
    ``(z1, z2, z1', z2', ...)`` (ERRATA 7's forward map)."""
    th3, th4 = float(q[2]), float(q[2] + q[3])
    w3, w4 = float(qdot[2]), float(qdot[2] + qdot[3])
    return flat.forward_abs(float(q[0]), float(q[1]), th3, th4, float(qdot[0]),
                            float(qdot[1]), w3, w4, *[float(v) for v in xi])


def plan_rest_to_rest(model, q_start, q_goal, duration, xi_start=DEFAULT_XI_START,
                      xi_goal=DEFAULT_XI_GOAL, *, samples: int | None = None,
                      xi1_min: float = XI1_MIN, c34_min: float = C34_MIN,
                      effort_limit=None, position_min=None, position_max=None,
                      shape_terms=None) -> RestToRestPlan:
    """Plan a rest-to-rest motion by interpolating the flat outputs (ERRATA 8).

    Parameters
    ----------
    model : XYRRModel
        The controller's model (k3 = l3 is required).
    q_start, q_goal : array_like, shape (4,)
        Joint rest configurations ``(x, y, q3, q4)``, q4 relative (m, m, rad, rad).
    duration : float
        T > 0 (s).
    xi_start, xi_goal : array_like, shape (4,)
        Compensator values ``(xi1, xi1', xi1'', xi1''')`` at 0 and T (m/s^2 ... m/s^5).
        ``xi1`` must be nonzero and of the same sign at both ends. They shape the whole
        motion (ERRATA 8); the defaults are ``dfl.compensator_start`` / ``_end``.
    samples : int, optional
        Grid size of the checks (default ``max(4001, 400 T + 1)``).
    xi1_min : float
        Refuse if ``|xi1|`` falls below ``xi1_min * min(|xi1(0)|, |xi1(T)|)`` anywhere.
    c34_min : float
        Refuse if ``|cos q4|`` (q4 relative) falls below this anywhere.
    effort_limit : array_like, shape (4,), optional
        Refuse if the plan's PFL effort exceeds these (N; 0 = passive, not checked).
        Defaults to ``model.effort_limit``; pass ``False`` to skip.
    position_min, position_max : array_like, shape (4,), optional
        Refuse if a joint leaves these ranges (angles measured along the continuous
        plan, so a hinge range limits how far the links may turn).
    shape_terms : array_like, shape (2, m), optional
        Free shape of the path, which no boundary condition sees (see
        :func:`shape_polynomial`), m per output; None: none (degree 11).

    Returns
    -------
    RestToRestPlan
        With its :class:`~.plan_checks.PlanReport`.

    Raises
    ------
    PlanError
        Naming the argument (``q_start``, ``q_goal``, ``duration``, ``xi_start``,
        ``xi_goal``) or the violated condition (``regularity.xi1``, ``regularity.psi``,
        ``regularity.c34``, ``effort_limit``, ``position_limit``), with the time where
        it fails.
    """
    q0 = as_vector("q_start", q_start, 4)
    qd = as_vector("q_goal", q_goal, 4)
    xs = as_vector("xi_start", xi_start, 4)
    xg = as_vector("xi_goal", xi_goal, 4)
    T = as_duration(duration)
    return construct_plan(model, q0, np.zeros(4), qd, T, xs, xg, samples=samples,
                          xi1_min=xi1_min, c34_min=c34_min, effort_limit=effort_limit,
                          position_min=position_min, position_max=position_max,
                          shape_terms=shape_terms)


def shape_polynomial(terms) -> np.ndarray:
    """The coefficients in ``s = t/T`` of the shape terms of a plan, shape (2, 12 + m).

    Output i gets ``sum_k terms[i, k] b_k(s)`` with ``b_k(s) = 4096 s^6 (1-s)^6 (2 s -
    1)^k``: ``b_0`` rises to 1 at mid-motion, ``b_1`` is its antisymmetric partner. Every
    ``b_k`` and its first five derivatives vanish at s = 0 and s = 1, so the terms change
    the path (m) and none of the twelve boundary conditions; in ``s`` they are the same at
    every T (a time-scaled plan keeps its shape).
    """
    terms = np.asarray(terms, dtype=float).reshape(2, -1)
    m = terms.shape[1]
    out = np.zeros((2, 12 + m))
    bump = np.polynomial.polynomial.polypow([0.0, 1.0], 6) * 4096.0       # 4096 s^6
    bump = np.polynomial.polynomial.polymul(bump, np.polynomial.polynomial.polypow(
        [1.0, -1.0], 6))                                                  # (1 - s)^6
    for k in range(m):
        b = np.polynomial.polynomial.polymul(bump, np.polynomial.polynomial.polypow(
            [-1.0, 2.0], k))
        for i in range(2):
            out[i, :b.size] += terms[i, k] * b
    return out


def construct_plan(model, q0, v0, qd, T, xs, xg, *, samples=None, xi1_min=XI1_MIN,
                   c34_min=C34_MIN, effort_limit=None, position_min=None,
                   position_max=None, shape_terms=None) -> RestToRestPlan:
    """Plan from the state ``(q0, v0)`` to rest at ``qd`` with the given end values.

    The arguments are those of :func:`plan_rest_to_rest`, already validated (``q0``,
    ``v0``, ``qd``, ``xs``, ``xg`` float arrays of shape (4,), ``T`` > 0 s).
    """
    flat = XYRRFlatness(model)
    check_ends(flat.kap, q0, v0, qd, xs, xg, xi1_min=xi1_min, c34_min=c34_min)
    b0 = _boundary(flat, q0, xs, v0)
    bT = _boundary(flat, qd, xg)
    # Coefficients in normalized time s = t/T: the first six come from the start
    # directly, the last six from a 6x6 solve at s = 1.
    coef = np.zeros((2, 12))
    A = np.array([[math.perm(k, j) for k in range(6, 12)] for j in range(6)], dtype=float)
    for i in range(2):
        for j in range(6):
            coef[i, j] = b0[2 * j + i] * T ** j / math.factorial(j)
        rhs = np.array([bT[2 * j + i] * T ** j
                        - sum(coef[i, k] * math.perm(k, j) for k in range(j, 6))
                        for j in range(6)])
        coef[i, 6:] = np.linalg.solve(A, rhs)
    if shape_terms is not None and np.size(shape_terms):
        extra = shape_polynomial(shape_terms)
        extra[:, :12] += coef
        coef = extra
    plan = RestToRestPlan(model=model, q_start=q0, q_goal=qd, duration=T, xi_start=xs,
                          xi_goal=xg, coefficients=coef, xi1_sign=math.copysign(1.0, xs[0]),
                          c34_sign=math.copysign(1.0, math.cos(q0[3])), qdot_start=v0,
                          shape_terms=None if shape_terms is None or not np.size(shape_terms)
                          else np.asarray(shape_terms, dtype=float).reshape(2, -1))
    plan.report, grid = check_plan(plan, samples=samples, xi1_min=xi1_min, c34_min=c34_min,
                                   effort_limit=effort_limit, position_min=position_min,
                                   position_max=position_max)
    plan.anchor_angles(grid["t"], grid["q"][:, 2] + grid["q"][:, 3])
    return plan
