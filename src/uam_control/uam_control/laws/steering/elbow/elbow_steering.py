"""Set-point regulation of the R_a R_u arm (passive elbow) by iterative steering.

:class:`ElbowSteering` (a ``ControlLaw``) drives ``(q, q')`` to ``(qd, 0)`` through the
phases of the paper's Sect. VII for the robot of its ref. [19]:

``alignment``
    PD through PFL on the shoulder, ``a = kd (clip(kp/kd (q1d - q1), +-align_speed) -
    q1')`` (clipped to the acceleration budget), the elbow free, until ``|q1 - q1d| <
    tolerance`` and ``|q1'| < velocity_tolerance``. Also used again if a later decision
    finds the shoulder more than 5 tolerances off (not expected without disturbances:
    every cyclic input returns the shoulder exactly, and corrects a small start offset).
``transition``
    Coasts (PD on q1, ``a ~ 0``) and velocity-setting pulses sized by shooting on the
    model, until the elbow approaches ``q2d`` from the side ``sign(sin 2 q2d)`` at the
    approach speed ``v*`` (cruising at ``cruise_speed`` before the last window where it
    can be braked; :mod:`.transition`).
``contraction``
    Once the passive error is within the entry error with the elbow moving toward the
    goal on that side: iterations of the cyclic input computed on the nilpotent
    approximation at the goal for the target ``eta e_k`` (second-order steering:
    aimed so that the end predicted with the dropped terms is ``eta e_k``;
    :mod:`.contraction`); the state is measured at the end of each and the next one
    planned from it. Each record keeps the measured ratio ``N(e_{k+1}) / N(e_k)`` and the
    predicted one (:mod:`.rate`).
``hold``
    PD on q1 once the passive errors are below ``finish_fraction`` of the tolerances (or
    within the tolerances when no further iteration is admissible); ``done`` while every
    error is within the tolerances. The law re-plans if the elbow drifts beyond twice the
    tolerances.

Goal-dependent constants (computed once, from the approximation at the goal): the entry
error is ``entry_error``, at most 0.6 of the approximation's validity scale
``min(|tan q2d|, |cot q2d|)``, and small enough that the elbow's excursion during the
first iteration stays within that scale; the nominal period is ``period sqrt(entry /
entry_error)`` (time scales like the square root of length at a given acceleration);
``v* = entry / tau*`` for it, lowered until the first iteration plans at most 60 % of the
effort budget. Goals near ``sin 2 q2d = 0`` thus get small entries and slow approaches.

Each tick the commanded acceleration is the *mean* of the planned ``a(t)`` over the tick
(the shoulder velocity is then exact at every tick under the zero-order hold) and the
effort is the PFL (eq. 4) of the controller's model at the predicted mid-tick state.
:meth:`update` never raises and never outputs a non-finite effort: a non-finite or
malformed state gives zero effort and a note; time going backwards restarts the law.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from uam_common.angles import wrap_angle
from uam_control.laws.control_law import ControlOutput
from uam_control.laws.steering.elbow.contraction import (ContractionPlanner, IterationPlan,
                                                         passive_excursion)
from uam_control.laws.steering.elbow.cyclic_input import CyclicInput
from uam_control.laws.steering.elbow.nilpotent import NilpotentApproximation
from uam_control.laws.steering.elbow.parameters import ElbowParameters
from uam_control.laws.steering.elbow.pulses import PulsePlanner, in_window
from uam_control.laws.steering.elbow.records import (IterationRecord, Maneuver, Phase,
                                                     PhaseRecord, PulseRecord)
from uam_control.laws.steering.elbow.reduced import ReducedDynamics
from uam_control.laws.steering.elbow.settings import ElbowSteeringSettings
from uam_control.laws.steering.elbow.transition import TransitionPlanner, region_distance
from uam_control.laws.steering.tuning import positive

__all__ = ["ElbowSteering"]

_NAN = float("nan")
ALIGNMENT, TRANSITION = Phase.ALIGNMENT, Phase.TRANSITION
CONTRACTION, HOLD = Phase.CONTRACTION, Phase.HOLD
PD, COAST_REGION, COAST_WINDOW = Maneuver.PD, Maneuver.COAST_REGION, Maneuver.COAST_WINDOW
PULSE, STEER, GIVE_UP = Maneuver.PULSE, Maneuver.STEER, Maneuver.GIVE_UP

#: Re-alignment when a decision finds the shoulder this many tolerances off.
REALIGN_FACTOR = 5.0
#: Hold is left when a passive error exceeds this many tolerances.
HOLD_FACTOR = 2.0
#: The contraction starts within ``ENTRY_SCALE`` of the approximation's validity scale
#: (:attr:`.nilpotent.NilpotentApproximation.validity_scale`) at most ...
ENTRY_SCALE = 0.6
#: ... and with the elbow's excursion during the first iteration within this fraction of
#: it. (With both, the second-order steering lands within ~2 % of ``eta e_k`` in its first
#: iteration for the goals tried.)
EXCURSION_SCALE = 1.0
#: The approach speed is chosen so that the first iteration plans at most this fraction of
#: the effort budget.
APPROACH_EFFORT = 0.6


class ElbowSteering:
    """Iterative steering of the R_a R_u arm to a rest configuration (a ``ControlLaw``).

    Parameters
    ----------
    model : RRModel or PlanarChainModel
        The controller's model of ``rr_horizontal`` (no gravity, no friction); its
        constants are read by :meth:`.parameters.ElbowParameters.from_model`.
    goal : array_like, shape (2,)
        ``(q1d, q2d)`` in rad; ``sin 2 q2d`` must not vanish (the nilpotent
        approximation loses rank there).
    settings : ElbowSteeringSettings, optional
        Default ``ElbowSteeringSettings()``.
    effort_limit : float
        Shoulder torque bound (N m).
    control_period : float
        Tick (s, >= 0; 0 samples ``a(t)`` instead of averaging it over the tick).

    Attributes
    ----------
    iterations : list of IterationRecord
    pulses : list of PulseRecord
    phases : list of PhaseRecord
    peak_effort : float
        Largest ``|tau1|`` output (N m).
    saturated_ticks : int
        Ticks whose effort had to be clipped to the limit.

    Raises
    ------
    ValueError
        Naming the invalid argument (``goal``, ``effort_limit``, ``control_period``,
        ``settings``, ``model``).
    """

    name = "elbow_steering"

    def __init__(self, model, goal, settings: Optional[ElbowSteeringSettings] = None,
                 effort_limit: float = 20.0, control_period: float = 1e-3):
        settings = ElbowSteeringSettings() if settings is None else settings
        if not isinstance(settings, ElbowSteeringSettings):
            raise ValueError(f"settings must be ElbowSteeringSettings, got {settings!r}")
        try:
            g = np.asarray(goal, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"goal: must be 2 numbers, got {goal!r}") from None
        if g.shape != (2,) or not np.isfinite(g).all():
            raise ValueError(f"goal: must be 2 finite numbers (q1d, q2d), got {goal!r}")
        self.effort_limit = positive("effort_limit", effort_limit)
        cp = float(control_period)
        if not (math.isfinite(cp) and cp >= 0.0):
            raise ValueError(f"control_period must be finite and >= 0, got {control_period!r}")
        self.control_period = cp
        self.settings = settings
        self.params = ElbowParameters.from_model(model)
        self.model = model
        self.q1d, self.q2d = float(g[0]), float(g[1])
        try:
            self.approx = NilpotentApproximation(self.params, self.q2d)
        except ValueError as e:
            raise ValueError(f"goal: {e}") from None
        self.reduced = ReducedDynamics(self.params, (self.q1d, self.q2d))
        s = settings
        self.tolerance, self.velocity_tolerance = s.tolerance, s.velocity_tolerance
        self.effort_budget = s.effort_fraction * self.effort_limit
        # PD acceleration budget: the effort budget at the largest reduced inertia, with
        # a 20 % margin for the velocity terms.
        self.acceleration_limit = 0.8 * self.effort_budget / self.params.reduced_inertia_max
        # Times scale like sqrt(lengths) at a given acceleration (the reduced dynamics are
        # invariant under t -> lambda t, a -> a / lambda^2): a smaller entry error gets a
        # proportionally shorter nominal period.
        self.entry_error = self._entry_error()
        self.nominal_period = s.period * math.sqrt(self.entry_error / s.entry_error)
        self.norm_period = self.nominal_period
        self.contraction = ContractionPlanner(self.approx, self.reduced, s.contraction,
                                              self.effort_budget,
                                              period_min=0.1 * self.nominal_period,
                                              period_max=8.0 * self.nominal_period,
                                              second_order=s.second_order)
        periods = tuple(s.pulse_period * f for f in (0.4, 0.6, 0.8, 1.0))
        self.pulse_planner = PulsePlanner(self.reduced, self.effort_budget, periods)
        self.approach_speed = self._approach_speed()
        cruise = max(s.cruise_speed, self.approach_speed)
        self.transition = TransitionPlanner(
            self.approx, self.pulse_planner, self.approach_speed, cruise, self.entry_error,
            s.window_margin, coast_time_max=4.0 * s.pulse_period,
            brake_length=0.5 * (cruise + self.approach_speed) * s.pulse_period)
        self.reset()

    def _entry_error(self) -> float:
        """The contraction's start error (rad): the settings' ``entry_error``, at most
        ``ENTRY_SCALE`` of the approximation's validity scale, and small enough that the
        elbow's excursion during the first iteration stays within ``EXCURSION_SCALE`` of
        it (bisection; the excursion grows like ``sqrt(p / |kappa|)``)."""
        scale = self.approx.validity_scale
        p = min(self.settings.entry_error, ENTRY_SCALE * scale)
        eta = self.settings.contraction
        limit = EXCURSION_SCALE * scale
        if passive_excursion(self.approx, p, eta) <= limit:
            return p
        lo, hi = 0.0, p
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if passive_excursion(self.approx, mid, eta) <= limit:
                lo = mid
            else:
                hi = mid
        return lo

    def _approach_speed(self) -> float:
        """``v*`` (rad/s): ``entry / tau*`` for the nominal period, lowered (exactly: the
        peak effort scales as the speed squared at a given entry error) if the first
        iteration from ``(entry, v*)`` would plan more than ``APPROACH_EFFORT`` of the
        effort budget."""
        s = self.settings
        eta = s.contraction
        tau = self.nominal_period * (1.0 + eta) / (2.0 * (1.0 - eta))
        v = self.entry_error / tau
        sg = self.approx.sigma
        cap = APPROACH_EFFORT * self.effort_budget
        for _ in range(20):
            plan, _ = self.contraction.plan(np.array([0.0, 0.0, sg * self.entry_error,
                                                      -sg * v]), fallback=False)
            if plan is None:
                v *= 0.5
            elif plan.peak_effort > 1.01 * cap:
                v *= math.sqrt(cap / plan.peak_effort)
            else:
                break
        return v

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget everything; the next :meth:`update` starts over."""
        self._started = False
        self._t_last: Optional[float] = None
        self._phase, self._maneuver, self._note = ALIGNMENT, PD, ""
        self._cycle: Optional[CyclicInput] = None
        self._t0 = 0.0
        self._contracting = False
        self._done = False
        self._window_sign = 0.0
        self._coast_until = 0.0
        self._record = None
        self.iterations: list[IterationRecord] = []
        self.pulses: list[PulseRecord] = []
        self.phases: list[PhaseRecord] = []
        self.peak_effort = 0.0
        self.saturated_ticks = 0

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def done(self) -> bool:
        return self._done

    @property
    def iteration(self) -> int:
        return len(self.iterations)

    # ------------------------------------------------------------------ helpers
    def _error_state(self, q1, q2, v1, w) -> np.ndarray:
        return np.array([q1 - self.q1d, v1, wrap_angle(q2 - self.q2d), w])

    def _within(self, x) -> bool:
        tol, tolv = self.tolerance, self.velocity_tolerance
        return (abs(x[0]) < tol and abs(x[1]) < tolv and abs(x[2]) < tol
                and abs(x[3]) < tolv)

    def _set(self, t, phase: Phase, maneuver: Maneuver, note: str) -> None:
        if not self.phases or self.phases[-1].phase is not phase:
            if self.phases:
                self.phases[-1].end = t
            self.phases.append(PhaseRecord(phase, t, note))
        self._phase, self._maneuver, self._note = phase, maneuver, note

    def _pd(self, x) -> float:
        s = self.settings
        vr = -s.kp / s.kd * x[0]
        vr = s.align_speed if vr > s.align_speed else (-s.align_speed if vr < -s.align_speed
                                                       else vr)
        a = s.kd * (vr - x[1])
        lim = self.acceleration_limit
        return lim if a > lim else (-lim if a < -lim else a)

    # ------------------------------------------------------------------ end of commands
    def _finish(self, t, x) -> None:
        rec, self._record = self._record, None
        if isinstance(rec, IterationRecord):
            rec.end_time = t
            rec.end = self.approx.to_privileged(x)
            rec.norm_end = self.approx.norm(rec.end, self.norm_period)
        elif isinstance(rec, PulseRecord):
            rec.end_time, rec.velocity_end = t, float(x[3])
        self._cycle = None

    # ------------------------------------------------------------------ decisions
    def _decide(self, t, x, why: str = "") -> None:
        s = self.settings
        notes = [why] if why else []
        f = s.finish_fraction
        deep = (abs(x[2]) < f * self.tolerance and abs(x[3]) < f * self.velocity_tolerance)
        within = self._within(x)
        if within and deep:
            self._contracting = False
            self._set(t, HOLD, PD, "; ".join(notes + ["goal reached"]))
            return
        if (abs(x[0]) > REALIGN_FACTOR * self.tolerance
                or abs(x[1]) > REALIGN_FACTOR * self.velocity_tolerance
                or (self._phase is ALIGNMENT and not self._aligned(x))):
            self._set(t, ALIGNMENT, PD, "; ".join(notes + [
                f"aligning q1: error {x[0]:.2e} rad, q1' {x[1]:.2e} rad/s"]))
            return
        p, v = self.contraction.region(x)
        if self._contracting or (0.0 < p <= self.entry_error and v > 0.0):
            if len(self.iterations) >= s.max_iterations:
                notes.append(f"{s.max_iterations} iterations: stopping")
            else:
                plan, why_not = self.contraction.plan(x)
                if plan is not None:
                    self._start_iteration(t, plan, notes)
                    return
                notes.append(why_not)
        if within:
            # No further iteration is admissible (or none is needed): hold.
            self._contracting = False
            self._set(t, HOLD, PD, "; ".join(notes + ["within the tolerances"]))
            return
        self._contracting = False
        if len(self.pulses) >= s.max_pulses:
            self._set(t, TRANSITION, GIVE_UP, "; ".join(notes + [
                f"{s.max_pulses} pulses: giving up"]))
            return
        step = self.transition.decide(x)
        note = "; ".join(notes + [step.note])
        if step.kind == "pulse":
            plan = step.pulse
            self._cycle, self._t0 = plan.cycle, t
            self._record = PulseRecord(len(self.pulses) + 1, t, plan.cycle.T, plan.cycle.B,
                                       self.q2d + float(x[2]), float(x[3]),
                                       plan.target_velocity, float(plan.predicted_end[3]))
            self.pulses.append(self._record)
            self._set(t, TRANSITION, PULSE, note)
        elif step.kind == "coast_to_region":
            self._coast_until = step.until
            self._set(t, TRANSITION, COAST_REGION, note)
        elif step.kind == "coast_to_window":
            self._window_sign = step.window_sign
            self._set(t, TRANSITION, COAST_WINDOW, note)
        else:
            self._set(t, TRANSITION, GIVE_UP, note)

    def _aligned(self, x) -> bool:
        return abs(x[0]) < self.tolerance and abs(x[1]) < self.velocity_tolerance

    def _start_iteration(self, t, plan: IterationPlan, notes) -> None:
        self._contracting = True
        self._cycle, self._t0 = plan.cycle, t
        T = self.norm_period
        n0 = self.approx.norm(plan.z0, T)
        rec = IterationRecord(len(self.iterations) + 1, t, plan.cycle.T, plan.cycle.B,
                              plan.eta, plan.z0, plan.target, plan.prediction.end_state,
                              n0, self.approx.norm(plan.prediction.end_state, T),
                              plan.peak_effort, plan.second_order)
        self.iterations.append(rec)
        self._record = rec
        self._set(t, CONTRACTION, STEER, "; ".join(notes + [
            f"iteration {rec.index}: T = {plan.cycle.T:.3g} s, B = {plan.cycle.B:.3g} rad/s, "
            f"eta = {plan.eta:.3g}" + ("" if plan.second_order else ", first order")]))

    # ------------------------------------------------------------------ the tick
    def update(self, time: float, q, qdot) -> ControlOutput:
        """One tick: the effort for the state ``(q, qdot)`` measured at ``time`` (s)."""
        try:
            t = float(time)
            q1, q2 = float(q[0]), float(q[1])
            v1, w = float(qdot[0]), float(qdot[1])
            bad = not all(map(math.isfinite, (t, q1, q2, v1, w)))
        except (TypeError, ValueError, IndexError):
            bad = True
        if bad:
            return self._output(0.0, 0.0, _NAN, _NAN, _NAN, _NAN,
                                "invalid state (non-finite or malformed): zero effort")
        note_extra = ""
        if self._t_last is not None and t < self._t_last - 1e-9:
            self.reset()
            note_extra = "time went backwards: restarted"
        self._t_last = t
        x = self._error_state(q1, q2, v1, w)
        if not self._started:
            self._started = True
            self._decide(t, x, note_extra or "start")
        man = self._maneuver
        # End-of-maneuver checks.
        if man is STEER or man is PULSE:
            if t - self._t0 >= self._cycle.T - 1e-9:
                kind = "iteration" if man is STEER else "pulse"
                self._finish(t, x)
                self._decide(t, x, f"end of {kind}")
        elif man is PD:
            if self._phase is HOLD:
                if (abs(x[2]) > HOLD_FACTOR * self.tolerance
                        or abs(x[3]) > HOLD_FACTOR * self.velocity_tolerance):
                    self._decide(t, x, "left hold: the elbow drifted")
            elif self._aligned(x):
                self._decide(t, x, "end of alignment")
        elif man is COAST_REGION:
            if -self.approx.sigma * w <= 0.0:
                self._decide(t, x, "the elbow reversed while coasting")
            elif region_distance(self.approx, x[2]) <= self._coast_until:
                self._decide(t, x, "contraction region reached"
                             if self._coast_until <= self.entry_error else
                             "brake window reached")
        elif man is COAST_WINDOW:
            if in_window(q2, self._window_sign, self.settings.window_margin):
                self._decide(t, x, "pulse window reached")
        man = self._maneuver
        self._done = self._phase is HOLD and self._within(x)
        # The command of this tick.
        if man is STEER or man is PULSE:
            cyc = self._cycle
            tau = t - self._t0
            dt = self.control_period
            z1, rv1, a = cyc.sample(tau)
            if dt > 0.0:
                a = (cyc.sample(tau + dt)[1] - rv1) / dt
            r1 = self.q1d + z1
            r2 = rv2 = _NAN
        else:
            a = self._pd(x)
            r1, rv1 = self.q1d, 0.0
            r2, rv2 = (self.q2d, 0.0) if self._phase is HOLD else (_NAN, _NAN)
        h = 0.5 * self.control_period
        if h > 0.0:
            acc2 = float(self.reduced.passive_acceleration(q2, v1, a))
            f = self.reduced.effort(q2 + h * w, v1 + h * a, w + h * acc2, a)
        else:
            f = self.reduced.effort(q2, v1, w, a)
        note = self._note + ("; " + note_extra if note_extra else "")
        lim = self.effort_limit
        if not math.isfinite(f):
            f, note = 0.0, note + "; non-finite effort: zero"
        if f > lim or f < -lim:
            f = lim if f > 0.0 else -lim
            self.saturated_ticks += 1
            note = note + "; effort saturated"
        if abs(f) > self.peak_effort:
            self.peak_effort = abs(f)
        return self._output(f, a, r1, r2, rv1, rv2, note)

    def _output(self, f, a, r1, r2, rv1, rv2, note) -> ControlOutput:
        return ControlOutput(
            effort=np.array([f, 0.0]), acceleration=np.array([a]),
            reference_position=np.array([r1, r2]), reference_velocity=np.array([rv1, rv2]),
            phase=self._phase.value, iteration=len(self.iterations), done=self._done,
            note=note, extras={"maneuver": self._maneuver.value})
