"""A first base motion out of a DFL regularity singularity, then the DFL motion (no rclpy).

DFL needs ``cos q4 != 0`` (link 4 not orthogonal to link 3) all along its plan (the
regularity condition c34, Sect. VI), so it can neither start with link 4 orthogonal to
link 3 nor reach a goal whose ``cos q4`` has the other sign. The passive links do move
under a base motion, though (eq. 6: ``q_p'' = -U^-1 (B a + c)``): a short quintic of the
base to rest (:func:`base_motion`, from the base's measured velocity) turns link 4 by
tenths of a radian, and leaves the links nearly at rest. :func:`plan_escape` tries such motions (``ESCAPE_AMPLITUDES`` x ``ESCAPE_DIRECTIONS``,
over ``ESCAPE_TIME``), integrating the controller's model under the motion (RK4), keeps
the ones that end with ``cos q4`` of the goal's sign and at least ``ESCAPE_C34``, slowest
links first, and plans the DFL motion from where each ends (:func:`.plan_from_state`:
the links may still turn) until one is accepted. :class:`SingularityEscape` runs the base
motion by PFL with PD on the base (eq. 4), then the DFL law from the planned end state.

The supervisor asks for this only for ``/regulate`` (a ``/track`` goal is refused with
the reason: it asks for one DFL motion), and checks it with the same function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uam_control.laws.control_law import ControlOutput

from .plan import RestToRestPlan
from .plan_checks import C34_MIN
from .plan_error import PlanError
from .plan_search import plan_from_state

__all__ = ["needs_escape", "near_singularity", "plan_escape", "base_motion", "EscapePlan", "SingularityEscape"]

#: m: base displacements tried, in order (the smaller first: it disturbs least).
ESCAPE_AMPLITUDES = (0.3, 0.6)
#: Directions tried, evenly spaced over the full turn.
ESCAPE_DIRECTIONS = 8
#: s: duration of the base motion.
ESCAPE_TIME = 1.5
#: |cos q4| the motion must end with (the DFL plan keeps C34_MIN along its path).
ESCAPE_C34 = 0.3
#: DFL plans tried from the best ending motions, and the multiples of T tried for each.
ESCAPE_PLAN_TRIES = 3
ESCAPE_STRETCH = (1.0, 2.0)
#: s: integration step of the prediction.
ESCAPE_STEP = 0.01
#: 1/s^2, 1/s: PD on the base around the motion (poles at -10 rad/s).
ESCAPE_KP, ESCAPE_KD = 100.0, 20.0


def base_motion(start, velocity, end, duration: float, start_time: float):
    """``reference(t) -> (p, p', p'')`` of the base, shape (2,) each: a quintic from
    ``start`` at ``velocity`` (and no acceleration) to rest at ``end`` over ``duration``
    (m, m/s, s), held at ``end`` after it. From rest it is the usual rest-to-rest
    quintic; from a moving base (a goal sent during a motion) it starts at its speed, so
    that the prediction and the law follow the motion the base really makes."""
    p0, v0 = np.asarray(start, dtype=float), np.asarray(velocity, dtype=float)
    T = float(duration)
    # p(s) = p0 + v0 T s + c3 s^3 + c4 s^4 + c5 s^5, s = (t - t0)/T, with p(1) = end and
    # p'(1) = p''(1) = 0.
    A = np.array([[1.0, 1.0, 1.0], [3.0, 4.0, 5.0], [6.0, 12.0, 20.0]])
    rhs = np.array([np.asarray(end, dtype=float) - p0 - v0 * T, -v0 * T, np.zeros(2)])
    c3, c4, c5 = np.linalg.solve(A, rhs)
    end = np.asarray(end, dtype=float).copy()

    def reference(t: float):
        s = (float(t) - start_time) / T
        if s >= 1.0:
            return end, np.zeros(2), np.zeros(2)
        s = max(s, 0.0)
        p = p0 + v0 * T * s + c3 * s ** 3 + c4 * s ** 4 + c5 * s ** 5
        v = v0 + (3 * c3 * s * s + 4 * c4 * s ** 3 + 5 * c5 * s ** 4) / T
        a = (6 * c3 * s + 12 * c4 * s * s + 20 * c5 * s ** 3) / (T * T)
        return p, v, a

    return reference


def near_singularity(q) -> bool:
    """Within ``ESCAPE_C34`` of link 4 orthogonal to link 3, where a plan from a moving
    state (a goal sent during the base motion) may find no margin: the escape is the
    fallback there."""
    return abs(math.cos(float(q[3]))) < ESCAPE_C34


def needs_escape(q, goal, c34_min: float = C34_MIN) -> bool:
    """Whether no DFL motion can start at ``q`` for ``goal`` (rad, q4 relative, index 3)
    while a first motion could help: link 4 (nearly) orthogonal to link 3 at the start,
    or ``cos q4`` of opposite signs at the start and at a regular goal."""
    c0, cg = math.cos(float(q[3])), math.cos(float(goal[3]))
    return abs(c0) < c34_min or (abs(cg) >= c34_min and c0 * cg < 0.0)


@dataclass(frozen=True)
class EscapePlan:
    """The base motion out of the singularity and the DFL plan after it.

    Attributes
    ----------
    base_start, base_end : ndarray, shape (2,)
        Base positions (m) at the start and end of the motion.
    base_velocity : ndarray, shape (2,)
        Base velocity (m/s) at the start (0 from rest).
    duration : float
        s, of the base motion.
    end_q, end_qdot : ndarray, shape (4,)
        The predicted state at its end (the DFL plan's start).
    plan : RestToRestPlan
        The DFL motion from there to the goal.
    """

    base_start: np.ndarray
    base_end: np.ndarray
    base_velocity: np.ndarray
    duration: float
    end_q: np.ndarray
    end_qdot: np.ndarray
    plan: RestToRestPlan


def _predict(model, q, qdot, base_end, duration, step=ESCAPE_STEP):
    """The state at the end of the base motion: the base on :func:`base_motion` from its
    measured state (as the PD keeps it), the passive links from theirs, integrated by RK4
    under eq. (6)."""
    base = base_motion(q[:2], qdot[:2], base_end, duration, 0.0)

    def f(t, p):
        qb, vb, ab = base(t)
        acc = model.passive_acceleration((qb[0], qb[1], p[0], p[1]),
                                         (vb[0], vb[1], p[2], p[3]), ab)
        return np.array([p[2], p[3], acc[0], acc[1]])

    p = np.array([q[2], q[3], qdot[2], qdot[3]], dtype=float)
    n = max(1, int(round(duration / step)))
    h, t = duration / n, 0.0
    for _ in range(n):
        k1 = f(t, p)
        k2 = f(t + h / 2, p + h / 2 * k1)
        k3 = f(t + h / 2, p + h / 2 * k2)
        k4 = f(t + h, p + h * k3)
        p = p + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    return (np.array([base_end[0], base_end[1], p[0], p[1]]),
            np.array([0.0, 0.0, p[2], p[3]]))


def plan_escape(model, q, qdot, goal, duration: float, *, position_min=None,
                position_max=None, **limits) -> EscapePlan:
    """The first motion and the DFL plan of a /regulate goal :func:`needs_escape` says a
    DFL motion cannot start on (module docstring).

    Parameters
    ----------
    model : XYRRModel
        The controller's model.
    q, qdot : array_like, shape (4,)
        The measured state (at rest, or moving: a goal sent during a motion).
    goal : array_like, shape (4,)
        The rest goal (m, m, rad, rad).
    duration : float
        s, T of the DFL motion (``ESCAPE_STRETCH`` multiples tried).
    position_min, position_max, **limits
        As for :func:`.plan_from_state`; the base motion stays within the base's range.

    Raises
    ------
    PlanError
        ``q_goal`` for a goal on the singularity itself (no motion ends there);
        ``q_start`` when no motion tried leads to an accepted DFL plan (why, counted).
    """
    q = np.asarray(q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    goal = np.asarray(goal, dtype=float)
    if abs(math.cos(goal[3])) < C34_MIN:
        raise PlanError("q_goal", f"cos(q4) = {math.cos(goal[3]):.3g}: the goal has link 4 "
                        "(nearly) orthogonal to link 3 (regularity condition c34 != 0)")
    sign = math.copysign(1.0, math.cos(goal[3]))
    lo = np.full(2, -math.inf) if position_min is None else np.asarray(position_min)[:2]
    hi = np.full(2, math.inf) if position_max is None else np.asarray(position_max)[:2]
    why, ended = {}, 0
    for amplitude in ESCAPE_AMPLITUDES:
        ends = []
        for k in range(ESCAPE_DIRECTIONS):
            phi = 2.0 * math.pi * k / ESCAPE_DIRECTIONS
            base_end = q[:2] + amplitude * np.array([math.cos(phi), math.sin(phi)])
            if np.any(base_end < lo) or np.any(base_end > hi):
                continue
            end_q, end_qdot = _predict(model, q, qdot, base_end, ESCAPE_TIME)
            if sign * math.cos(end_q[3]) >= ESCAPE_C34:
                ends.append((float(np.abs(end_qdot[2:]).sum()), k, end_q, end_qdot))
        ended += len(ends)
        for _, _, end_q, end_qdot in sorted(ends, key=lambda e: e[:2])[:ESCAPE_PLAN_TRIES]:
            for stretch in ESCAPE_STRETCH:
                try:
                    plan = plan_from_state(model, end_q, end_qdot, goal, stretch * duration,
                                           position_min=position_min,
                                           position_max=position_max, **limits)
                except PlanError as error:
                    why[error.parameter] = why.get(error.parameter, 0) + 1
                    continue
                return EscapePlan(q[:2].copy(), end_q[:2].copy(), qdot[:2].copy(),
                                  ESCAPE_TIME, end_q, end_qdot, plan)
    detail = ", ".join(f"{k}: {n}x" for k, n in why.items()) or "none planned"
    raise PlanError("q_start", (
        f"cos(q4) = {math.cos(q[3]):.3g} at the start, {math.cos(goal[3]):.3g} at the goal: "
        f"no DFL motion starts here, and of the base motions tried first "
        f"({len(ESCAPE_AMPLITUDES) * ESCAPE_DIRECTIONS}, up to {max(ESCAPE_AMPLITUDES):g} m "
        f"in {ESCAPE_TIME:g} s) {ended} turn link 4 to |cos q4| >= {ESCAPE_C34:g} on the "
        f"goal's side, and no DFL plan from them was accepted ({detail})"))


class SingularityEscape:
    """The base motion of an :class:`EscapePlan`, then its DFL law.

    Parameters
    ----------
    model : XYRRModel
    escape : EscapePlan
    dfl : ControlLaw
        The DFL law of ``escape.plan``, built with ``start_time = start_time +
        escape.duration``.

    Attributes
    ----------
    plan : RestToRestPlan
        The DFL motion after the base motion; ``plan_start_time`` (s) when it starts.
    start_time : float
        s, when the base motion starts.
    effort_limit : sequence of float
        N, the base joints' bounds (index 0, 1).
    name : str
        The law's name (``ControllerStatus.law``).
    """

    PHASE = "escape"

    def __init__(self, model, escape: EscapePlan, dfl, *, start_time: float,
                 effort_limit, name: str = "dfl_tracking"):
        self.model, self.escape, self.dfl, self.name = model, escape, dfl, str(name)
        self.start_time = float(start_time)
        self._reference = base_motion(escape.base_start, escape.base_velocity,
                                      escape.base_end, escape.duration, self.start_time)
        # The DFL motion after it, for the controller node's /planned_trajectory.
        self.plan = escape.plan
        self.plan_start_time = self.start_time + escape.duration
        self._limit = [float(v) for v in effort_limit[:2]]
        self._noted = False

    def update(self, time: float, q, qdot) -> ControlOutput:
        """One control tick: PD + PFL on the base motion, then the DFL law's."""
        t = float(time)
        if not (math.isfinite(t) and all(math.isfinite(float(x)) for x in q)
                and all(math.isfinite(float(x)) for x in qdot)):
            r, v, _ = self._reference(self.start_time)
            return self._output([0.0, 0.0], [0.0, 0.0], r, v, "invalid time or state "
                                "(non-finite): zero effort")
        if t >= self.start_time + self.escape.duration:
            return self.dfl.update(t, q, qdot)
        r, v, a_ref = self._reference(t)
        ax = float(a_ref[0] + ESCAPE_KP * (r[0] - q[0]) + ESCAPE_KD * (v[0] - qdot[0]))
        ay = float(a_ref[1] + ESCAPE_KP * (r[1] - q[1]) + ESCAPE_KD * (v[1] - qdot[1]))
        tx, ty = self.model.pfl_effort_xy(q[2], q[3], qdot[0], qdot[1], qdot[2], qdot[3],
                                          ax, ay)
        tx = max(-self._limit[0], min(self._limit[0], tx))
        ty = max(-self._limit[1], min(self._limit[1], ty))
        note = ""
        if not self._noted:
            self._noted = True
            e = self.escape
            note = (f"link 4 (nearly) orthogonal to link 3, or the goal across it: base "
                    f"motion to ({e.base_end[0]:.3g}, {e.base_end[1]:.3g}) m over "
                    f"{e.duration:g} s first (cos q4 {math.cos(q[3]):.3g} -> "
                    f"{math.cos(e.end_q[3]):.3g}), then the DFL motion of "
                    f"{e.plan.duration:.3g} s")
        return self._output([tx, ty], [ax, ay], r, v, note)

    def _output(self, tau, a, r, v, note):
        e = self.escape
        return ControlOutput(
            effort=np.array([tau[0], tau[1], 0.0, 0.0]), acceleration=np.array(a),
            reference_position=np.array([r[0], r[1], math.nan, math.nan]),
            reference_velocity=np.array([v[0], v[1], math.nan, math.nan]),
            phase=self.PHASE, done=False, note=note,
            extras={"escape_end_q4": float(e.end_q[3])})
