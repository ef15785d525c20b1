"""P_a R_u goals on a quadrant boundary: steer to a via point, then drag q2 onto the goal.

Iterative steering needs a contraction region around the goal, and there is none when
q2d is on a quadrant boundary: ``q2d = pi/2 + k pi`` (contraction would need unbounded
accelerations, ``A_k ~ 1/sin 2q2``) or ``q2d = k pi`` (link along the prism). So
:class:`.goal.SteeringGoal` moves such a goal ``boundary_margin`` (0.02 rad) into the
nearest open quadrant, and the robot ended 0.02 rad off the goal the user asked for.

The manoeuvre that closes the gap uses the first order of the reduced model
``q2'' = sin(q2) q1'' / k2``: at rest, a slow rest-to-rest motion of the prism drags the
link along the curve ``dq2/dq1 = sin(q2) / k2`` (from ``d/dt (q2' - sin(q2) q1' / k2) =
-cos(q2) q2' q1' / k2``, second order), i.e. ``ln |tan(q2/2)| - q1/k2`` stays constant.
So the goal ``(q1d, q2d)`` is reached by

1. steering, as the paper does, to the *via point* ``(q1v, q2v)``, ``VIA_MARGIN`` (0.25
   rad) inside the open quadrant where steering is well conditioned (``sin 2 q2v`` =
   0.48 next to ``pi/2``), with ``q1v`` on the goal's drag curve;
2. a prism motion from the via point past ``q1d`` by an overshoot ``beta`` and back
   (two rest-to-rest quintics): q2 follows the curve onto ``q2t``, crossing it and coming
   back, so that the second-order residual velocity, ``~ (1/k2^2) int (q2 - q2t) q1'^2 dt``
   on ``pi/2``, cancels.

``(q1d - q1v, beta)`` solve ``q2(end) = q2t, q2'(end) = 0`` on the controller's reduced
model (``scipy.optimize.root`` from the first-order values; RK4 over the motion).
``q2t`` is ``q2d``, except on the line ``q2 = k pi`` itself, which at rest is invariant
under every input, forward and backward in time, so that no finite motion reaches it:
there ``q2t`` is ``tolerance / 4`` off it, on the side of the via point. Near that line the
drag is exponential (``q1d - q1v = k2 ln(tan(q2t/2) / tan(q2v/2))``, 23 m to come within
2.5e-5 rad of it), and a goal whose via point or overshoot leaves the prism's range, or
whose motion cannot be solved, is refused naming why.

If the robot ends the motion off the goal (a model error: q1 follows its reference, so
q2 responds with the plant's ``1/k2``), the law measures the coupling gain the motion had,
plans again with it, steers to the new via point and repeats the motion
(``APPROACH_ATTEMPTS`` in all).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np
from scipy.optimize import root

from uam_common.angles import wrap_angle
from uam_control.laws.computed_torque.rest_to_rest_quintic import rest_to_rest_quintic
from uam_control.laws.control_law import ControlOutput
from uam_control.laws.steering.goal import SteeringGoal
from uam_control.laws.steering.iterative_steering import IterativeSteering
from uam_control.laws.steering.settings import SteeringSettings
from uam_control.laws.steering.tuning import SteeringTuning

__all__ = ["ApproachPlan", "plan_boundary_approach", "drag_motion",
           "BoundaryApproachSteering", "INVARIANT_SIN", "on_invariant_set"]

#: |sin q2| below which, at rest, the passive joint counts as on its invariant set
#: (q2'' = sin(q2) q1''/k2 = 0 for every input): the simulator's default start q = 0
#: exactly, not a measured q2 near 0 (1e-4 of noise is far above this).
INVARIANT_SIN = 1e-9


def on_invariant_set(q2: float, qdot, tolerance: float) -> bool:
    """At rest (every |q'| <= ``tolerance``) with ``sin q2 = 0``: no input moves q2."""
    return (abs(math.sin(float(q2))) < INVARIANT_SIN
            and bool(np.all(np.abs(np.asarray(qdot, dtype=float)) <= tolerance)))

#: rad from the boundary to the via point's q2 (inside the open quadrant).
VIA_MARGIN = 0.25
#: Goals within this of ``pi/2 + k pi`` (rad) take the approach: closer than that,
#: steering's contraction needs amplitudes ``~1/sin 2q2d`` it converges on slowly or not
#: at all (a goal 0.064 rad from pi/2 was not reached in 300 s; one 0.1 rad away was).
APPROACH_BAND = 0.08
#: Shortest segment of the motion (s); longer ones keep the peak acceleration near
#: ``SEGMENT_ACCELERATION`` (m/s^2).
SEGMENT_DURATION = 2.0
SEGMENT_ACCELERATION = 2.0
#: PD on the prism's tracking error during the motion (1/s^2, 1/s): stiffer than the
#: alignment's (36, 12), since a lag bends the path, and the second-order residual q2'
#: the overshoot cancels depends on the path (a 10 % mass error left 5e-5 rad/s with
#: the alignment's gains).
MOTION_KP, MOTION_KD = 400.0, 40.0
#: Steering to the via point and the motion, in all, before the law holds where it is.
APPROACH_ATTEMPTS = 3
#: s in hold after the motion before the law judges whether it must start over (the PD
#: on q1 settles in about 1 s; q2 follows it, as the projected state says).
SETTLE = 2.0
_STEPS = 300          # RK4 steps per segment


@dataclass(frozen=True)
class ApproachPlan:
    """The via point and the prism motion that drags q2 from it onto the goal.

    Attributes
    ----------
    q1_via, q2_via : float
        Where steering brings the robot at rest (m, rad).
    q1d, q2_target : float
        Where the motion ends (m, rad; ``q2_target`` within the tolerance of the goal).
    overshoot : float
        m the prism goes past ``q1d`` before it comes back (signed, along the motion).
    durations : (float, float)
        s of the two rest-to-rest quintics (via -> q1d + overshoot -> q1d).
    note : str
        What the plan does and why, for the law's note.
    """

    q1_via: float
    q2_via: float
    q1d: float
    q2_target: float
    overshoot: float
    durations: tuple
    note: str

    @property
    def duration(self) -> float:
        return float(sum(self.durations))

    def segments(self, q1_start: float):
        """``[(from, to, duration)]`` of the motion from ``q1_start`` (m, m, s)."""
        turn = self.q1d + self.overshoot
        return [(q1_start, turn, self.durations[0]), (turn, self.q1d, self.durations[1])]


def _drag_curve(q2: float) -> float:
    return math.log(abs(math.tan(0.5 * q2)))


def drag_motion(model, q2_start: float, segments, gain: float = 1.0):
    """q2, q2' at the end of the prism motion ``segments`` (``[(from, to, T)]``, m, s) from
    ``(q2_start, 0)``, on the controller's reduced model ``q2'' = (m2 d2 sin(q2) gain a -
    b2 q2') / J2`` (``gain`` corrects the coupling ``1/k2`` by what a motion measured);
    RK4."""
    q2, w = float(q2_start), 0.0
    for q_from, q_to, T in segments:
        h = T / _STEPS
        k = 60.0 * (q_to - q_from) * gain / (T * T)

        def f(tau, q2, w):
            return w, model.passive_acceleration(q2, w, k * tau * (1 - tau) * (1 - 2 * tau))

        dtau = 1.0 / _STEPS
        for i in range(_STEPS):
            tau = i * dtau
            a1, b1 = f(tau, q2, w)
            a2, b2 = f(tau + 0.5 * dtau, q2 + 0.5 * h * a1, w + 0.5 * h * b1)
            a3, b3 = f(tau + 0.5 * dtau, q2 + 0.5 * h * a2, w + 0.5 * h * b2)
            a4, b4 = f(tau + dtau, q2 + h * a3, w + h * b3)
            q2 += h * (a1 + 2 * a2 + 2 * a3 + a4) / 6.0
            w += h * (b1 + 2 * b2 + 2 * b3 + b4) / 6.0
    return q2, w


def _segment_duration(distance: float) -> float:
    # a quintic over T peaks at 5.77 d / T^2
    return max(SEGMENT_DURATION, math.sqrt(5.7735 * abs(distance) / SEGMENT_ACCELERATION))


def plan_boundary_approach(model, goal, *, boundary_margin: float, tolerance: float,
                           velocity_tolerance: float, q1_limits=None,
                           gain: float = 1.0) -> Optional[ApproachPlan]:
    """The approach of a goal ``(q1d, q2d)`` (m, rad) on a quadrant boundary, or None for
    a goal steering reaches as it is (or one whose moved goal is within ``tolerance``).
    ``gain``: see :func:`drag_motion`.

    Raises
    ------
    ValueError
        Naming ``goal`` when the motion cannot be solved or leaves ``q1_limits`` (m).
    """
    g = SteeringGoal.from_goal(goal, boundary_margin)
    q2d = g.q2d_requested
    off = abs(wrap_angle(q2d - g.S))           # S: the multiple of pi nearest q2d
    near_line = bool(g.note) and g.phi_d < math.pi / 4      # moved off q2 = k pi
    near_quadrant = off > math.pi / 2 - APPROACH_BAND
    if not (near_line or near_quadrant):
        return None
    if near_line and abs(wrap_angle(g.q2d - q2d)) <= 0.5 * tolerance:
        return None
    where = (f"within {boundary_margin:g} rad of q2 = {g.S:.6g} (link along the prism)"
             if near_line else f"within {APPROACH_BAND:g} rad of a quadrant boundary "
                               f"q2 = pi/2 + k pi")
    q2_target = g.S + g.sigma * max(off, 0.25 * tolerance)
    if near_line:
        vias = [g.S + g.sigma * VIA_MARGIN]
    else:
        # Both sides of pi/2 + k pi are open quadrants: from the other side the motion
        # runs the other way (a goal near an end of the prism range fits on one of them).
        boundary = g.S + g.sigma * math.pi / 2
        vias = [boundary - g.sigma * VIA_MARGIN, boundary + g.sigma * VIA_MARGIN]
    error = None
    for q2_via in vias:
        try:
            return _plan_from(model, g, q2_via, q2_target, where, tolerance,
                              velocity_tolerance, q1_limits, gain)
        except ValueError as e:
            error = error or e
    raise error


def _plan_from(model, g, q2_via, q2_target, where, tolerance, velocity_tolerance,
               q1_limits, gain) -> ApproachPlan:
    q2d = g.q2d_requested
    first = model.k2 / gain * (_drag_curve(q2_target) - _drag_curve(q2_via))
    durations = (_segment_duration(1.5 * first), _segment_duration(0.5 * first))

    def motion(x):
        shift, beta = x
        return [(g.q1d - shift, g.q1d + beta, durations[0]),
                (g.q1d + beta, g.q1d, durations[1])]

    def residual(x):
        end, w = drag_motion(model, q2_via, motion(x), gain)
        return [(end - q2_target) / tolerance, w / velocity_tolerance]

    solved = root(residual, [first, 0.5 * first], method="hybr")
    shift, beta = (float(v) for v in solved.x)
    end, w = drag_motion(model, q2_via, motion(solved.x), gain)
    if not (abs(end - q2_target) <= 0.1 * tolerance and abs(w) <= 0.1 * velocity_tolerance):
        raise ValueError(
            f"goal: q2d = {q2d:.6g} is {where}, where steering has no contraction region, "
            f"and no prism motion was found that drags q2 onto it from {q2_via:.6g} and "
            f"leaves it at rest (first order: {first:.3g} m; best found misses by "
            f"{end - q2_target:.2g} rad, q2' = {w:.2g} rad/s)")
    q1_via = g.q1d - shift
    if q1_limits is not None:
        lo, hi = q1_limits
        for name, x in (("via point", q1_via), ("overshoot", g.q1d + beta)):
            if not lo < x < hi:
                raise ValueError(
                    f"goal: q2d = {q2d:.6g} is {where}, reached only by dragging q2 from "
                    f"{q2_via:.6g} with a prism motion of {shift:.3g} m (overshoot "
                    f"{beta:.3g} m) whose {name} q1 = {x:.4g} m is outside the prism range "
                    f"[{lo:g}, {hi:g}] m")
    note = (f"goal q2d = {q2d:.6g} {where}: steering to the via point ({q1_via:.4g}, "
            f"{q2_via:.6g}), then a prism motion of {shift:.3g} m past q1d by {beta:.3g} m "
            f"and back over {sum(durations):.3g} s drags q2 to {q2_target:.6g}")
    return ApproachPlan(float(q1_via), float(q2_via), float(g.q1d), float(q2_target),
                        beta, durations, note)


class BoundaryApproachSteering:
    """Iterative steering to a goal on a quadrant boundary (a ``ControlLaw``): steering
    to the plan's via point (:class:`IterativeSteering`), then the prism motion.

    Parameters are those of :class:`IterativeSteering`, and ``plan`` from
    :func:`plan_boundary_approach` for ``goal``. Phases: the steering's, then
    ``approach`` (the motion), then ``hold`` (PD on q1, ``done`` while the goal is within
    the tolerances). A motion that ends off the goal corrects the coupling gain of the
    next plan by what it measured (a model error scales ``1/k2``).
    """

    def __init__(self, model, goal, plan: ApproachPlan, settings: SteeringSettings, *,
                 effort_limit: float, control_period: float, q1_limits=None,
                 tuning: Optional[SteeringTuning] = None, name: str = "iterative_steering"):
        self.model, self.name = model, str(name)
        self._goal = tuple(float(v) for v in goal)
        self._settings, self._tuning = settings, tuning or SteeringTuning()
        self._steering_args = dict(effort_limit=effort_limit, control_period=control_period,
                                   q1_limits=q1_limits, tuning=self._tuning, name=name)
        self._q1_limits = q1_limits
        self.gain = 1.0
        self._use(plan)
        self.kp, self.kd = MOTION_KP, MOTION_KD
        self.tolerance = self.steering.tolerance
        self.velocity_tolerance = self.steering.velocity_tolerance
        self.effort_limit = self.steering.effort_limit
        self.acceleration_limit = self.steering.acceleration_limit
        self.goal_note = plan.note
        self.reset()

    def _use(self, plan: ApproachPlan) -> None:
        # (``approach``, not ``plan``: the controller node publishes a law's ``plan`` as a
        # DFL trajectory)
        self.approach = plan
        self.steering = IterativeSteering(self.model, (plan.q1_via, plan.q2_via),
                                          self._settings, **self._steering_args)

    def _replan(self, q2: float) -> str:
        """After a motion that ended at ``q2`` off the goal: the coupling gain it had, and
        the motion scaled by it (returns the note). O(1): it runs in the control tick.

        First order, a motion of ``d`` m moves ``F = ln|tan(q2/2)|`` by ``gain d / k2``, so
        the ratio of the change of F measured to the one planned is the plant's coupling
        over the model's, and the same motion divided by it lands on the goal (its second
        order scales with it and stays small)."""
        p = self.approach
        planned = _drag_curve(p.q2_target) - _drag_curve(self._q2_start)
        measured = _drag_curve(q2) - _drag_curve(self._q2_start)
        if not (abs(planned) > 1e-9 and 0.5 <= measured / planned <= 2.0):
            return f"no correction (measured drag {measured:.3g} of {planned:.3g} planned)"
        ratio = measured / planned
        q1_via = p.q1d - (p.q1d - p.q1_via) / ratio
        overshoot = p.overshoot / ratio
        lo, hi = self._q1_limits if self._q1_limits is not None else (-math.inf, math.inf)
        if not (lo < q1_via < hi and lo < p.q1d + overshoot < hi):
            return f"the corrected motion (drag ratio {ratio:.4f}) leaves the prism range"
        self.gain *= ratio
        self._use(replace(p, q1_via=float(q1_via), overshoot=float(overshoot)))
        return (f"drag ratio {ratio:.4f} measured: new via point ({q1_via:.4g}, "
                f"{p.q2_via:.6g})")

    def reset(self):
        """Forget everything; the next :meth:`update` starts over (steering)."""
        self.steering.reset()
        self._stage = "steering"
        self._t0 = 0.0
        self._q1_start, self._q2_start = self.approach.q1_via, self.approach.q2_via
        self._plan_motion(0.0)
        self._attempts = 1
        self._done_flag = False
        self._note = self.approach.note
        self.peak_effort = 0.0

    @property
    def phase(self):
        return self.steering.phase if self._stage == "steering" else self._stage

    @property
    def done(self) -> bool:
        return self._done_flag

    @property
    def iteration(self) -> int:
        return self.steering.iteration

    def _reference(self, t: float):
        """The prism's (q1, q1', q1'') of the motion at ``t``."""
        first, second, T1 = self._quintics
        q, v, a = first(t) if t - self._t0 < T1 else second(t)
        return float(q[0]), float(v[0]), float(a[0])

    def _plan_motion(self, t0: float) -> None:
        """The motion's two rest-to-rest quintics from ``self._q1_start`` at ``t0``."""
        (a, turn, T1), (_, end, T2) = self.approach.segments(self._q1_start)
        self._quintics = (rest_to_rest_quintic([a], [turn], T1, t0),
                          rest_to_rest_quintic([turn], [end], T2, t0 + T1), T1)

    def _at_goal(self, q1, q2, v1, w) -> bool:
        p = self.approach
        return (abs(q1 - p.q1d) < self.tolerance
                and abs(wrap_angle(q2 - p.q2_target)) < self.tolerance
                and abs(v1) < self.velocity_tolerance and abs(w) < self.velocity_tolerance)

    def _off_goal(self, q1, q2, v1, w) -> bool:
        """The passive state once q1 is at rest at q1d (first order, as the steering's
        hold judges it) is beyond the steering's hold tolerances."""
        s = math.sin(q2) / self.model.k2
        p2, pw = q2 + s * (self.approach.q1d - q1), w - s * v1
        return (abs(wrap_angle(p2 - self.approach.q2_target)) > self.steering.hold_tolerance
                or abs(pw) > self.steering.hold_velocity_tolerance)

    def update(self, time: float, q, qdot) -> ControlOutput:
        """One control tick (as :meth:`IterativeSteering.update`)."""
        try:
            t = float(time)
            q1, q2, v1, w = (float(q[0]), float(q[1]), float(qdot[0]), float(qdot[1]))
            bad = not all(map(math.isfinite, (t, q1, q2, v1, w)))
        except (TypeError, ValueError, IndexError):
            bad = True
        if bad:
            return self._output(0.0, 0.0, self.approach.q1d, 0.0,
                                "invalid state (non-finite or malformed): zero effort")
        if self._stage == "steering":
            out = self.steering.update(t, q, qdot)
            if not out.done:
                if self._note and not out.note:
                    out.note, self._note = self._note, ""
                return out
            self._stage, self._t0 = "approach", t
            self._q1_start, self._q2_start = float(q[0]), float(q[1])
            self._plan_motion(t)
            self._note = (f"at the via point: prism motion to q1d = {self.approach.q1d:.4g} m, "
                          f"past it by {self.approach.overshoot:.3g} m, over "
                          f"{self.approach.duration:.3g} s")
        if self._stage == "approach" and t - self._t0 >= self.approach.duration:
            self._stage = "hold"
        if self._stage == "hold":
            self._done_flag = self._at_goal(q1, q2, v1, w)
            if (not self._done_flag and t - self._t0 > self.approach.duration + SETTLE
                    and self._attempts < APPROACH_ATTEMPTS and self._off_goal(q1, q2, v1, w)):
                self._attempts += 1
                miss = wrap_angle(q2 - self.approach.q2_target)
                replanned = self._replan(q2)
                self.steering.reset()
                self._stage = "steering"
                self._note = (f"motion ended off the goal (q2 error {miss:.2e} rad); "
                              f"{replanned}; steering to the via point again (attempt "
                              f"{self._attempts})")
                return self.update(t, q, qdot)
        r, rv, ra = self._reference(t)
        a = ra + self.kp * (r - q1) + self.kd * (rv - v1)
        a = max(-self.acceleration_limit, min(self.acceleration_limit, a))
        f = self.model.pfl_force(q2, v1, w, a)
        f = max(-self.effort_limit, min(self.effort_limit, f))
        self.peak_effort = max(self.peak_effort, abs(f))
        note, self._note = self._note, ""
        return self._output(f, a, r, rv, note)

    def _output(self, f, a, r, rv, note):
        return ControlOutput(
            effort=np.array([f, 0.0]), acceleration=np.array([a]),
            reference_position=np.array([r, self.approach.q2_target]),
            reference_velocity=np.array([rv, 0.0]), phase=self._stage,
            iteration=self.steering.iteration, done=self._done_flag, note=note,
            extras={"maneuver": self._stage})
