"""Set-point regulation of the P_a R_u robot by iterative steering (paper Sect. VII, VII-A).

:class:`IterativeSteering` (a ``ControlLaw``) drives ``(q, q')`` to ``(qd, 0)`` through the
paper's phases, with the corrections of ERRATA 1-5. Every tick the acceleration ``a`` of
the prism goes through the PFL (4) of the controller's own :class:`PRModel` and the force
is clipped to ``effort_limit``.

``alignment``
    PD (19) on the prism, ``a = kp (q1d - q1) - kd q1'`` (|a| clipped to the acceleration
    budget), q2 free, until ``|q1 - q1d| < align_tolerance`` and ``|q1'| <
    align_velocity_tolerance``.
``transition``
    Bring the passive state into the contraction region of the goal, entered with a margin
    (ERRATA 4), by coasting (the paper's ``a = 0``, plus a PD term on q1 that is zero
    unless friction makes q1 drift), pulses and spin-down (:mod:`.transition`).
``contraction``
    Iterations of eq. (20) over ``T_k`` (21) with the corrected amplitude (ERRATA 2, sign
    of :func:`steering_command.amplitude_sign`), ``(q2k, q2k')`` sampled at the start of
    each iteration. Two refinements, both documented where they act: the sine in ``A_k``
    is averaged along the coasting path (``amplitude_sine="path"``; ``"start"`` is ERRATA
    2 verbatim), and ``T_k`` is divided by the measured ratio of the previous iteration's
    q2 advance to ERRATA 3's ``T (w + dw/2)`` (1 on the exact reduced model).
``realignment``
    At the end of an iteration (or pulse), if ``|q1 - q1d| > realign_tolerance`` or
    ``|q1'| > realign_velocity_tolerance`` (friction, model error: ERRATA 5): fast PD
    (``realign_kp``, ``realign_kd``), then back to contraction. q2 coasts meanwhile, so a
    re-alignment that would use more than ``realign_time_fraction`` of the time q2 needs
    to reach q2d is deferred (q1 offsets do not enter the reduced passive dynamics).
    Besides, every contraction iteration carries a smooth quintic correction that brings
    q1 from its sampled (q1k, q1k') to (q1d, 0) along with eq. (20), so no q1 offset is
    left for after the last iteration (a re-alignment there would disturb q2' through the
    unknown friction, ``dq2' ~ b2/J2 sin(q2) dq1 / k2``, after the last chance to fix it).
    All decisions use the *projected* passive state, the one q2 will have once q1 is
    back at ``(q1d, 0)`` (:meth:`.goal.SteeringGoal.projected`), so re-aligning never
    surprises the planner.
``hold``
    Projected passive errors within ``tolerance`` / ``velocity_tolerance`` (q2 modulo
    2 pi) and q1 within the re-alignment tolerances: PD on q1; ``done`` while every error
    is within the tolerances. The contraction goes on until the passive residual is below
    1% of the tolerances, or no admissible iteration is left, so that a residual q2' does
    not carry q2 away during a long hold (nothing brakes it on a friction-free robot).
    The law leaves hold, and re-plans, if q2 drifts beyond ``hold_tolerance`` /
    ``hold_velocity_tolerance``.

Noisy sensors (``velocity_noise`` > 0, the std the law is told; default 1e-4)
    Near the goal the passive velocity is of the order of a velocity sensor's noise, and
    decisions from one raw sample flip its sign (a new approach for nothing). So the law
    sees velocities through a Kalman filter driven by the accelerations it commands
    (:mod:`uam_control.estimation.velocity_filter`); before each contraction decision
    within ``measure_below`` tolerances of the goal it coasts (PD on q1) for up to
    ``measure_time`` and decides on the averaged projected passive state (constant
    velocity while coasting); and a contraction that ends within the position tolerance
    with a residual q2' it cannot contract (``T_k`` below ``period_min``, or just past the
    goal) brakes that velocity with one command (20) instead of starting over
    (:meth:`.contraction.ContractionPlanner.brake`). A noise-free run is changed only by
    the short coasts (the paper's example: goal at 20.4 s instead of 22.0 s).

Planning is done in the goal frame ``(phi, v)`` of :mod:`.goal`, where the contraction
region is ``0 < phi < phi_d, v > 0``; contraction starts at ``phi >= entry_margin phi_d``.

Modules: :mod:`.settings` (``steering.*``), :mod:`.tuning` (planner constants),
:mod:`.goal` (goal frame, projected state), :mod:`.alignment` (PD 19), :mod:`.contraction`
(eqs. 20-22, brake), :mod:`.transition` (coasts, pulses, spin-down), :mod:`.command` (the
command (20) in force), :mod:`.k2_estimator` (``adapt_k2``), :mod:`.measurement` (the
coast), :mod:`.records`; this module holds the phase machine.

Degenerate states (reported in ``note``; :meth:`update` never raises and never outputs a
NaN effort):

- non-finite or malformed state: zero effort, phase unchanged;
- start already at the goal (goal equal to start, at rest): ``hold`` at once;
- q2' ~ 0 after alignment (e.g. start at rest with q1 = q1d): a pulse gives q2 velocity;
- ``sin 2q2 ~ 0`` at an iteration start: excluded inside the region by the entry margin
  (and the path-averaged sine keeps ``A_k`` finite); at rest with ``sin q2 ~ 0`` (link
  along the prism) the passive joint is an equilibrium for every input: the law holds q1
  and says ``uncontrollable``;
- ``T_k > period_max`` (q2' too small for the error): back to the transition;
  ``T_k < period_min``: stretched while the passive velocity can stay > 0, else back to
  the transition (or, in hold, PD only);
- amplitude beyond the acceleration budget or the excursion limit: reduced (less velocity
  contraction, no overshoot: q2 advances by at most about ``(1 - eta1)`` of the error);
  a first iteration that would get less than 0.7 of its amplitude is not started (the
  passive joint is too fast: the transition slows it down first);
- q2 moving away from the goal, or past it: it coasts on (angles are taken modulo 2 pi)
  to where it can be reversed, and comes back into the region;
- goal on a quadrant boundary (``sin 2 q2d = 0``): no contraction region exists; the goal
  angle is moved ``boundary_margin`` into the open quadrant (:attr:`goal_note`), and
  :mod:`.boundary_approach` drags q2 back onto it;
- effort beyond ``effort_limit``: clipped, note ``effort saturated``;
- time going backwards: the law restarts.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from uam_common.angles import wrap_angle
from uam_control.estimation.velocity_filter import VelocityFilter
from uam_control.kernels.control_kernels import use_compiled
from uam_control.kernels.steering_kernels import command_tick, pfl_parameters, steering_effort
from uam_control.laws.control_law import ControlOutput
from uam_control.laws.steering.alignment import AlignmentPD
from uam_control.laws.steering.command import ActiveCommand
from uam_control.laws.steering.contraction import ContractionPlanner
from uam_control.laws.steering.goal import SteeringGoal
from uam_control.laws.steering.k2_estimator import K2Estimator
from uam_control.laws.steering.measurement import PassiveMeasurement
from uam_control.laws.steering.records import IterationRecord, Maneuver, Phase, PhaseRecord
from uam_control.laws.steering.settings import SteeringSettings
from uam_control.laws.steering.transition import Transition, TransitionPlanner
from uam_control.laws.steering.tuning import SteeringTuning, checked_arguments
from uam_control.models.pr_model import PRModel

__all__ = ["IterativeSteering", "IterationRecord", "PhaseRecord", "Phase", "Maneuver"]

# Module-level aliases: the tick compares with ``is`` against globals, not class attributes.
ALIGNMENT, TRANSITION, CONTRACTION = Phase.ALIGNMENT, Phase.TRANSITION, Phase.CONTRACTION
REALIGNMENT, HOLD = Phase.REALIGNMENT, Phase.HOLD
PD, COAST_REGION, COAST_WINDOW = Maneuver.PD, Maneuver.COAST_REGION, Maneuver.COAST_WINDOW
PULSE, STEER, WAIT, SPIN = Maneuver.PULSE, Maneuver.STEER, Maneuver.WAIT, Maneuver.SPIN
MEASURE = Maneuver.MEASURE

_NAN = float("nan")


class IterativeSteering:
    """Iterative steering set-point regulation of the P_a R_u robot (a ``ControlLaw``).

    Parameters
    ----------
    model : PRModel
        The controller's own model (PFL, k2); its friction is cancelled by the PFL.
    goal : array_like, shape (2,)
        ``(q1d, q2d)`` in m, rad (q2d modulo 2 pi).
    settings : SteeringSettings
        Gains (19), contraction rates (21)-(22), goal tolerances and ``adapt_k2`` (the
        ``steering.*`` parameters); eta1, eta2 checked by
        :func:`steering_command.validate_contraction_rates` (ERRATA 3).
    effort_limit : float
        Prism force bound (N).
    control_period : float
        Tick period (s); each tick holds the *mean* of eq. (20) over the tick, so that
        ``int a = 0`` holds exactly under the zero-order hold. 0 samples a(t) instead.
    q1_limits : (float, float), optional
        Prism range (m); a command whose planned excursion leaves it is reduced.
    tuning : SteeringTuning, optional
        Planner constants (default ``SteeringTuning()``).
    name : str
        Law name.
    compiled : bool, optional
        Tick's numbers by :mod:`uam_control.kernels.steering_kernels` (True; needs a
        :class:`PRModel`) or the Python reference (False); None: ``control_kernels.COMPILED``.

    An invalid argument or setting raises ValueError naming it.
    """

    def __init__(self, model, goal, settings: SteeringSettings, *, effort_limit: float,
                 control_period: float, q1_limits=None,
                 tuning: Optional[SteeringTuning] = None, name: str = "iterative_steering",
                 compiled: Optional[bool] = None):
        tuning = SteeringTuning() if tuning is None else tuning
        self.model, self.settings, self.tuning, self.name = model, settings, tuning, str(name)
        # The kernels' parameters (None: the reference runs), read once: the model is frozen.
        self._pfl_model = (pfl_parameters(model) if use_compiled(compiled) and getattr(
            type(model), "pfl_force", None) is PRModel.pfl_force else None)
        g = SteeringGoal.from_goal(goal, tuning.boundary_margin)
        (kp, kd, self.eta1, self.eta2, self.tolerance, self.velocity_tolerance,
         self.effort_limit, self.control_period, self.q1_limits) = checked_arguments(
            settings, effort_limit, control_period, q1_limits)
        self.acceleration_limit = (0.8 * self.effort_limit / model.M11
                                   if tuning.acceleration_limit is None
                                   else tuning.acceleration_limit)
        self.entry_margin = tuning.entry_margin
        self.hold_tolerance = (5 * self.tolerance if tuning.hold_tolerance is None
                               else tuning.hold_tolerance)
        self.hold_velocity_tolerance = (5 * self.velocity_tolerance
                                        if tuning.hold_velocity_tolerance is None
                                        else tuning.hold_velocity_tolerance)
        self.goal, self.goal_note = g, g.note
        self.q1d, self.q2d, self.phi_d = g.q1d, g.q2d, g.phi_d
        self._align = AlignmentPD(
            g.q1d, kp, kd, tuning,
            self.tolerance / 2 if tuning.align_tolerance is None else tuning.align_tolerance,
            self.velocity_tolerance if tuning.align_velocity_tolerance is None
            else tuning.align_velocity_tolerance, self.acceleration_limit)
        self._contraction = ContractionPlanner(g, self.eta1, self.eta2, self.tolerance,
                                               self.velocity_tolerance, tuning,
                                               self.acceleration_limit, self.q1_limits)
        self._transition = TransitionPlanner(g, self._contraction, tuning, kd)
        self.adapt_k2 = bool(settings.adapt_k2)
        self._estimator = K2Estimator(model.k2, self.adapt_k2)
        self.k2 = self._estimator.k2
        self._transition.plan_speeds(self.k2)
        noise = float(settings.velocity_noise)
        if not (math.isfinite(noise) and noise >= 0.0):
            raise ValueError(f"velocity_noise must be finite and >= 0, got "
                             f"{settings.velocity_noise!r}")
        # Decisions divide by and test the sign of velocities near zero: they see them
        # through a Kalman filter driven by the accelerations commanded (see velocity_filter).
        self._v1_filter, self._w_filter = VelocityFilter(noise), VelocityFilter(noise)
        self.reset()

    def reset(self):
        """Forget everything; the next :meth:`update` starts over (alignment)."""
        self._started = False
        self._phase, self._phase_name = ALIGNMENT, ALIGNMENT.value
        self._run(PD, "")
        self._t_last = None
        self._k = 0                    # contraction iterations started
        self._npulse = 0
        self._contracting = False      # the last command was a contraction iteration
        self._holding = False
        self._aligned_once = False
        self._done_flag = False
        self.iterations: list[IterationRecord] = []     # kind "contraction"
        self.pulses: list[IterationRecord] = []         # kind "pulse"
        self.phases: list[PhaseRecord] = []
        self.peak_effort = 0.0
        self.peak_acceleration = 0.0
        self.saturated_ticks = 0
        self._cmd: Optional[ActiveCommand] = None
        self._tr: Optional[Transition] = None          # the transition maneuver running
        self._meas = None                              # the measurement coast running
        self._gamma = 1.0
        self._pd_deadline, self._pd_t0 = math.inf, 0.0
        self._v1_filter.reset()
        self._w_filter.reset()
        self._a_last = self._w_accel_last = 0.0   # accelerations predicted for the next tick
        self._estimator.reset()
        if self.k2 != self._estimator.k2:
            self.k2 = self._estimator.k2
            self._transition.plan_speeds(self.k2)

    # ------------------------------------------------------------------ public state
    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def done(self) -> bool:
        """In hold with every error within the tolerances."""
        return self._done_flag

    @property
    def iteration(self) -> int:
        return self._k

    @property
    def passive_friction_estimate(self) -> float:
        """``-b2/J2`` (1/s) of the k2 estimate (0 unless ``adapt_k2``)."""
        return self._estimator.passive_friction

    def ideal_iterations(self, v0: float):
        """ERRATA 3's iterations from the region entry at goal-frame speed ``v0`` (rad/s):
        :meth:`ContractionPlanner.ideal_iterations` with the current k2."""
        return self._contraction.ideal_iterations(v0, self.k2, self.entry_margin)

    # ------------------------------------------------------------------ helpers
    def _set_phase(self, t, phase, note=""):
        if not self.phases or self.phases[-1].phase is not phase:
            if self.phases:
                self.phases[-1].end = t
            self.phases.append(PhaseRecord(phase, t, note))
        self._phase, self._phase_name = phase, phase.value

    def _run(self, maneuver: Maneuver, note: str):
        # The names are kept as plain str: the tick publishes them without a lookup.
        self._maneuver, self._maneuver_name, self._note = maneuver, maneuver.value, note

    def _at_goal(self, q1, q2, v1, w):
        return (abs(q1 - self.q1d) < self.tolerance
                and abs(wrap_angle(q2 - self.q2d)) < self.tolerance
                and abs(v1) < self.velocity_tolerance and abs(w) < self.velocity_tolerance)

    def _finish_command(self, t, q1, q2, v1, w):
        cmd, self._cmd = self._cmd, None
        cmd.finish(t, q1, q2, v1, w)
        if cmd.steer:
            # Advance of q2 over the iteration against the T (w + dw/2) of ERRATA 3,
            # both measured on the projected state; corrects the next T_k.
            phi1, v1p = self.goal.frame(*self.goal.projected(q1, q2, v1, w, self.k2))
            predicted = cmd.T * 0.5 * (cmd.v0 + v1p)
            # With noisy sensors a short advance measures the noise, not k2's error:
            # such iterations keep the last ratio (positions are known to about tol/5).
            shortest = 10.0 * self.tolerance if self._w_filter.enabled else 0.0
            if predicted > shortest:
                g = wrap_angle(phi1 - cmd.phi0) / predicted
                self._gamma = min(max(g, 0.6), 1.4)

    # ------------------------------------------------------------------ decisions
    def _decide(self, t, q1, q2, v1, w, why="", skip_align=False, measured=False):
        """Choose the next phase and maneuver at a decision point: start, end of a
        command, of a coast, of a (re)alignment, drift out of hold. Works on the
        projected passive state (:meth:`SteeringGoal.projected`). With noisy sensors a
        contraction decision near the goal first averages that state (:meth:`_measure`)
        unless ``measured``."""
        self._done_flag = False
        if self._contracting and not measured and not self._holding and self._w_filter.enabled:
            p2, pw = self.goal.projected(q1, q2, v1, w, self.k2)
            e2 = abs(wrap_angle(p2 - self.q2d))
            # The coast uses up q2' x its time of the error: at most a fifth of it, so the
            # iterations keep their geometric contraction, and never so much that the next
            # T_k (eq. 21) could not be stretched to period_min (1.5x margin).
            ratio = e2 / max(abs(pw), 1e-12)
            shortest = (1.5 * self.tuning.period_min
                        / (0.9 * (1.0 + self.eta2) * (1.0 - self.eta1)))
            coast = min(self.tuning.measure_time, 0.2 * ratio, ratio - shortest)
            if e2 < self.tuning.measure_below * self.tolerance and coast >= 0.02:
                self._measure(t, why, coast)
                return
        notes = [why] if why else []
        k2_note = self._estimator.close_interval(w)
        if k2_note:
            notes.append(k2_note)
            self.k2 = self._estimator.k2
            self._transition.plan_speeds(self.k2)
        p2, pw = self.goal.projected(q1, q2, v1, w, self.k2)
        e2 = abs(wrap_angle(p2 - self.q2d))
        passive_ok = e2 < self.tolerance and abs(pw) < self.velocity_tolerance
        if self._holding and (e2 > self.hold_tolerance
                              or abs(pw) > self.hold_velocity_tolerance):
            self._holding = False
            notes.append("left hold: the passive joint drifted")
        misaligned = self._align.misaligned(q1, v1) and not skip_align
        phi, v = self.goal.frame(p2, pw)
        if not self._holding and passive_ok and not misaligned:
            # Within the tolerances. Keep contracting while it is possible and the residual
            # is above 1% of them: a residual q2' would otherwise carry q2 away during a
            # long hold (nothing brakes it on a friction-free robot).
            settled = (e2 < 0.01 * self.tolerance
                       and abs(pw) < 0.01 * self.velocity_tolerance)
            if self._w_filter.enabled and not settled:
                # With noisy sensors 1 % of the tolerances is below what the law can
                # resolve, and iterations there steer by the noise (overshoots): settled
                # once well inside the position tolerance and within 3 std of the filtered
                # velocity (a residual of that size drifts less than hold_tolerance).
                settled = (e2 < 0.25 * self.tolerance and abs(pw) < max(
                    0.01 * self.velocity_tolerance, 3.0 * self._w_filter.std))
            if settled or not self._contraction.contractible(phi, v):
                self._holding = True
                notes.append("goal reached")
        why = "; ".join(n for n in notes if n)
        # A re-alignment must fit in the time q2 needs to reach q2d when contracting in the
        # region with q1 only slightly off (beyond 5x the triggers it is forced).
        tu = self.tuning
        closing = (self._contracting and not passive_ok and v > 0.0 and 0.0 < phi < self.phi_d
                   and abs(q1 - self.q1d) < 5.0 * tu.realign_tolerance
                   and abs(v1) < 5.0 * tu.realign_velocity_tolerance)
        if (misaligned and closing and self._align.realign_duration
                > 0.5 * tu.realign_time_fraction * (self.phi_d - phi) / v):
            # A re-alignment now would use up the time q2 needs to reach q2d. The q1
            # offset does not disturb the reduced passive dynamics (the plan uses the
            # projected state), so it is deferred to the next iteration end or to hold.
            misaligned = False
            why = (why + "; " if why else "") + "re-alignment deferred (q2 close to q2d)"
        if misaligned:
            phase = HOLD if self._holding else (
                REALIGNMENT if self._aligned_once else ALIGNMENT)
            self._set_phase(t, phase, why)
            self._run(PD, (why + "; " if why else "") + (
                f"aligning q1: error {self.q1d - q1:.2e} m, q1' {v1:.2e} m/s"))
            self._pd_t0 = t
            # q2 coasts meanwhile: do not use up the time it needs to reach q2d.
            self._pd_deadline = (t + tu.realign_time_fraction * (self.phi_d - phi) / v
                                 if closing else math.inf)
            return
        self._aligned_once = True
        # Contraction (eqs. 20-22): inside the region, entered with the margin (ERRATA 4);
        # once contracting, anywhere in the open region.
        lo = 0.0 if self._contracting else self.entry_margin * self.phi_d
        if not self._holding and v > 0.0 and phi > 0.0 and lo <= phi < self.phi_d:
            msg = self._start_iteration(t, q1, q2, v1, w, phi, v, why)
            if not msg:
                return
            why = (why + "; " if why else "") + msg
        elif self._contracting and not self._holding:
            why = (why + "; " if why else "") + "left the contraction region" + (
                " (passive joint reversed)" if v <= 0.0 else " (overshoot)")
        if (self._contracting and not self._holding and self._w_filter.enabled
                and e2 < self.tolerance and (abs(pw) < self.hold_velocity_tolerance or (
                    v > 0.0 and abs(pw) < self.tolerance / self.tuning.period_min))):
            # With noisy sensors the last iterations near the goal steer by the noise:
            # contraction ends (overshoot, T_k below period_min) with q2 within its
            # tolerance and q2' in the hold band, or moving on (v > 0) slowly enough for one
            # brake to stop it within (over T = tol/q2' >= period_min it moves tol/2). A new
            # approach would throw the link away: brake, or hold (re-plans out of the band).
            if v > 0.0 and abs(pw) > self.velocity_tolerance:
                msg = self._start_iteration(t, q1, q2, v1, w, phi, v, why, brake=True)
                if not msg:
                    return
                why = (why + "; " if why else "") + msg
            self._holding = True
            why = (why + "; " if why else "") + (
                f"goal reached within what the sensors resolve (q2 error {e2:.1e} rad, "
                f"q2' {pw:.1e} rad/s)")
        self._contracting = False
        if self._holding:
            self._set_phase(t, HOLD, why)
            self._run(PD, why)
            self._pd_deadline = math.inf
            self._done_flag = self._at_goal(q1, q2, v1, w)
            return
        self._set_phase(t, TRANSITION, why)
        tr = self._transition.plan(t, q2, w, phi, v, [why] if why else [], self.k2)
        self._tr = tr
        self._run(tr.maneuver, tr.note)
        if tr.maneuver is PULSE:
            self._npulse += 1
            rec = tr.pulse.record("pulse", self._npulse, t, q1, v1, q2, w, phi, self.goal,
                                  self.k2, self._holding)
            self.pulses.append(rec)
            self._cmd = ActiveCommand(rec, self.k2)

    def _measure(self, t, why, duration):
        """Coast (PD on q1) for ``duration`` s averaging the projected passive state
        (:mod:`.measurement`), then decide on the averages."""
        self._set_phase(t, CONTRACTION, why)
        self._meas = PassiveMeasurement(t, duration, self.q2d, why)
        self._run(MEASURE, (why + "; " if why else "") + (
            f"averaging the passive state over {duration:.3g} s (noisy sensors)"))

    def _measured(self, t, q1, q2, v1, w):
        """One sample of the measurement coast; at its end, the decision."""
        m = self._meas
        averaged = m.add(t, *self.goal.projected(q1, q2, v1, w, self.k2))
        if averaged is None:
            return
        p2, pw = averaged
        # The state whose projection is the averaged one, with q1 as it is now.
        s = math.sin(p2) / self.k2
        self._decide(t, q1, p2 - s * (self.q1d - q1), v1, pw + s * v1,
                     (m.why + "; " if m.why else "") +
                     f"passive state averaged over {m.samples} samples", measured=True)

    def _start_iteration(self, t, q1, q2, v1, w, phi, v, why, brake=False):
        """One iteration of eqs. (20)-(22) from the sampled state (``brake``: one that
        stops q2, :meth:`ContractionPlanner.brake`): "" if started, else why not."""
        if brake:
            plan, why_not = self._contraction.brake(phi, v, q2, self.k2,
                                                    self.tuning.pulse_period)
        else:
            plan, why_not = self._contraction.size(phi, v, q2, self.k2,
                                                   self._gamma if self._contracting else 1.0,
                                                   not self._contracting)
        if plan is None:
            return why_not
        # Merged re-alignment: the iteration also brings q1 from (q1k, q1k') to (q1d, 0)
        # with a smooth quintic, so that no q1 offset is left for a final re-alignment
        # (whose passive effect through unknown friction would come after the last
        # iteration). Its first-order passive effect is the one the projection expects.
        T = plan.period
        self._k += 1
        self._contracting = True
        rec = plan.record("contraction", self._k, t, q1, v1, q2, w, phi, self.goal, self.k2,
                          self._holding)
        self.iterations.append(rec)
        self._cmd = ActiveCommand(rec, self.k2, X=self.q1d - q1 - v1 * T, V=-v1 * T,
                                  phi0=phi, v0=v)
        self._set_phase(t, HOLD if self._holding else CONTRACTION, why)
        self._run(STEER, "; ".join([n for n in [why] if n] + plan.notes))
        return ""

    # ------------------------------------------------------------------ the tick
    def update(self, time: float, q, qdot) -> ControlOutput:
        """One control tick: the effort for the state ``q`` (m, rad), ``qdot`` (m/s,
        rad/s), both shape (2,), measured at ``time`` (s)."""
        try:
            t = float(time)
            q1 = float(q[0])
            q2 = float(q[1])
            v1 = float(qdot[0])
            w = float(qdot[1])
            bad = not (math.isfinite(t) and math.isfinite(q1) and math.isfinite(q2)
                       and math.isfinite(v1) and math.isfinite(w))
        except (TypeError, ValueError, IndexError):
            bad = True
        if bad:
            return self._output(0.0, 0.0, self.q1d, _NAN, 0.0, _NAN,
                                "invalid state (non-finite or malformed): zero effort")
        start = "start"
        if self._t_last is not None and t < self._t_last - 1e-9:
            self.reset()
            start = "time went backwards: restarted"
        self._t_last = t
        if self._w_filter.enabled:
            v1 = self._v1_filter(t, v1, self._a_last)
            w = self._w_filter(t, w, self._w_accel_last)
        if not self._started:
            self._started = True
            self._set_phase(t, ALIGNMENT)
            self._decide(t, q1, q2, v1, w, start + (": " + self.goal_note
                                                    if self.goal_note else ""))
        # End-of-maneuver checks: re-plan (_decide) when the maneuver is over. Inline:
        # the 1 kHz path makes no call it does not need.
        man = self._maneuver
        if man is STEER or man is PULSE:
            if t - self._cmd.t0 >= self._cmd.T - 1e-9:
                kind = "iteration" if man is STEER else "pulse"
                self._finish_command(t, q1, q2, v1, w)
                self._decide(t, q1, q2, v1, w, f"end of {kind}")
        elif man is PD:
            phase, name = self._phase, self._phase_name
            if phase is HOLD:
                p2, pw = self.goal.projected(q1, q2, v1, w, self.k2)
                if (abs(wrap_angle(p2 - self.q2d)) > self.hold_tolerance
                        or abs(pw) > self.hold_velocity_tolerance):
                    self._decide(t, q1, q2, v1, w)
                else:
                    self._done_flag = self._at_goal(q1, q2, v1, w)
            elif self._align.aligned(q1, v1, phase is REALIGNMENT):
                self._decide(t, q1, q2, v1, w, f"end of {name}")
            elif t > self._pd_deadline:
                self._decide(t, q1, q2, v1, w, f"{name} cut short: q2 is closing in "
                             f"on q2d", skip_align=True)
            elif t - self._pd_t0 > self._align.time_max and not self._align.misaligned(q1, v1):
                self._decide(t, q1, q2, v1, w, f"{name} stopped after "
                             f"{self._align.time_max:.3g} s within the re-alignment "
                             f"tolerances (q1 error {self.q1d - q1:.1e} m, q1' {v1:.1e} m/s)",
                             skip_align=True)
        elif man is COAST_REGION or man is COAST_WINDOW or man is SPIN:
            why = self._transition.over(self._tr, t, q1, q2, v1, w, self.k2)
            if why:
                self._decide(t, q1, q2, v1, w, why)
        elif man is MEASURE:
            self._measured(t, q1, q2, v1, w)
        elif man is WAIT:
            if abs(math.sin(q2)) >= 1e-6 or abs(w) >= 1e-6 or self._align.misaligned(q1, v1):
                self._decide(t, q1, q2, v1, w, "state changed")
        # The command of this tick.
        man = self._maneuver
        compiled = self._pfl_model is not None
        if man is STEER or man is PULSE:
            a, r1, rv1, r2, rv2 = (command_tick(t, self.control_period, self._cmd.params)
                                   if compiled else self._cmd.evaluate(t, self.control_period))
        elif man is PD:
            a = self._align.acceleration(q1, v1, self._phase is REALIGNMENT)
            r1, rv1 = self.q1d, 0.0
            if self._phase is HOLD:
                r2, rv2 = self.q2d, 0.0
            else:
                r2 = rv2 = _NAN
        elif man is SPIN:
            a, rv1 = self._transition.spin_down(q1, q2, v1, w)
            r1, r2, rv2 = self.q1d, _NAN, _NAN
        else:
            # Coasting or waiting: the paper's a = 0. The PD term is 0 while q1 stays at
            # q1d (friction-free robot); with friction it keeps q1 from drifting.
            a = self._align.acceleration(q1, v1, False)
            r1, rv1, r2, rv2 = self.q1d, 0.0, _NAN, _NAN
        # The effort is held for a tick: evaluate the PFL at mid-tick (O(dt^2) instead of
        # O(dt) error, which matters when q2 spins and the centrifugal term turns).
        h = 0.5 * self.control_period
        est = self._estimator
        lim = self.effort_limit
        v = np.empty(7) if compiled else None     # the output vector, filled by the kernel
        if compiled:
            f, w_accel, sm, saturated = steering_effort(
                v, q2, v1, w, a, r1, r2, rv1, rv2, h, self.k2, est.passive_friction, lim,
                self._pfl_model)
        else:
            if h > 0.0:
                f = self.model.pfl_force(q2 + h * w, v1 + h * a,
                                         w + h * math.sin(q2) * a / self.k2, a)
            else:
                f = self.model.pfl_force(q2, v1, w, a)
            sm = math.sin(q2 + h * w)
            w_accel = sm * a / self.k2 + est.passive_friction * w
            saturated = f > lim or f < -lim
            f = (lim if f > 0.0 else -lim) if saturated else f
        # Held over the next tick: q1'' = a through the PFL and the reduced passive dynamics
        # (k2_estimator) for q2'' — the velocity filters' predictions.
        self._a_last = a
        self._w_accel_last = w_accel
        if self.adapt_k2:
            dt = self.control_period
            est.x += sm * a * dt
            est.z += w * dt
            est.wq += sm * v1 * dt
        note = self._note
        if saturated:
            self.saturated_ticks += 1
            est.ok = False
            note = (note + "; " if note else "") + "effort saturated"
        if f > self.peak_effort or -f > self.peak_effort:
            self.peak_effort = abs(f)
        if a > self.peak_acceleration or -a > self.peak_acceleration:
            self.peak_acceleration = abs(a)
        return self._output(f, a, r1, r2, rv1, rv2, note, v)

    def _output(self, f, a, r1, r2, rv1, rv2, note, v=None):
        if v is None:   # (else steering_effort wrote it)
            v = np.array((f, 0.0, a, r1, r2, rv1, rv2))  # one array, four views: 1 kHz path
        return ControlOutput(
            effort=v[0:2], acceleration=v[2:3], reference_position=v[3:5],
            reference_velocity=v[5:7],
            phase=self._phase_name, iteration=self._k, done=self._done_flag, note=note,
            extras={"maneuver": self._maneuver_name})
