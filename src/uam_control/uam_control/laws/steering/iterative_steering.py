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
    (ERRATA 4). Maneuvers: *coast* (the paper's ``a = 0``: q2' stays constant; a PD term
    on q1 is added, which is zero unless friction makes q1 drift), *pulse* (one command
    of the form (20) whose amplitude is sized for a wanted change of q2' instead of for
    contraction) and *spin-down* (for |q2'| > ``spin_speed``: q1' made to follow
    ``kappa cos q2``, which brakes q2' at every turn). Pulses and spin-down are used only
    where coasting cannot work: passive joint at rest or too slow, moving away from the
    goal, or too fast for the acceleration budget.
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
    All decisions use the *projected* passive state ``(q2 + sin(q2)(q1d - q1)/k2,
    q2' - sin(q2) q1'/k2)``, the state the passive joint will have once q1 is back at
    ``(q1d, 0)`` (first order of the reduced model), so re-aligning never surprises the
    planner.
``hold``
    Projected passive errors within ``tolerance`` / ``velocity_tolerance`` (q2 modulo
    2 pi) and q1 within the re-alignment tolerances: PD on q1; ``done`` while every error
    is within the tolerances. The contraction goes on until the passive residual is below
    1% of the tolerances, or no admissible iteration is left, so that a residual q2' does
    not carry q2 away during a long hold (nothing brakes it on a friction-free robot).
    The law leaves hold, and re-plans, if q2 drifts beyond ``hold_tolerance`` /
    ``hold_velocity_tolerance``.

Goal frame
----------
Planning is done in the goal frame of :func:`steering_command.goal_frame`:
``phi = wrap(sigma (q2 - S))``, ``v = sigma q2'`` with ``S = pi round(q2d / pi)``; the goal
is ``phi_d = |q2d - S|`` in (0, pi/2) and the reduced model keeps its form. The contraction
region is ``0 < phi < phi_d, v > 0`` (the paper's regions, with q2 and q2d in the same open
quadrant modulo 2 pi). Contraction starts at ``phi >= entry_margin * phi_d``.

Why the transition needs pulses, and where they can act: for any motion of q1 that
returns to rest where it started, to second order ``dq2' = -(1/(2 k2^2)) int sin(2 q2)
q1'^2 dt``. The passive velocity can therefore only be *decreased* (goal frame) where
``sin 2 phi > 0`` (the goal quadrant I' and the opposite one III') and *increased* where
``sin 2 phi < 0`` (II', IV'). A passive joint moving away from the goal coasts (q2 wraps
around) into II' or IV', is reversed there by a pulse and comes back; one at rest gets a
pulse in whichever direction is available where it is, then coasts. On the quadrant
boundaries ``q2 = pi/2 + k pi`` the pulse still acts through higher orders, in the
direction of ``A sin q2``; on ``q2 = k pi`` at rest nothing acts.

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
  a first iteration that would get less than half of its amplitude is not started (the
  passive joint is too fast: the transition slows it down first);
- q2 moving away from the goal, or past it: it coasts on (angles are taken modulo 2 pi)
  to where it can be reversed, and comes back into the region;
- goal on a quadrant boundary (``sin 2 q2d = 0``): no contraction region exists; the goal
  angle is moved ``boundary_margin`` into the nearest open quadrant (:attr:`goal_note`);
- effort beyond ``effort_limit``: clipped, note ``effort saturated`` (the acceleration
  budget normally keeps the PFL force below it);
- time going backwards: the law restarts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from uam_control.laws.control_law import ControlOutput
from uam_common.angles import wrap_angle
from uam_control.laws.steering import steering_command as sc

__all__ = ["IterativeSteering", "IterationRecord", "PhaseRecord"]

ALIGNMENT = "alignment"
TRANSITION = "transition"
CONTRACTION = "contraction"
REALIGNMENT = "realignment"
HOLD = "hold"

# Maneuvers inside the phases (ControlOutput.extras["maneuver"]).
PD = "pd"
COAST_REGION = "coast_to_region"
COAST_WINDOW = "coast_to_window"
PULSE = "pulse"
STEER = "steer"
WAIT = "wait"
SPIN = "spin_down"

_TWO_PI = 2.0 * math.pi
_NAN = float("nan")
_P_COEF, _P1_COEF, _P2_COEF = sc.P_COEF, sc.P1_COEF, sc.P2_COEF
_Q_COEF, _DQ_COEF = sc.Q_COEF, sc.DQ_COEF
_horner = sc._horner


def _polynomial(coef):
    """``coef`` (ascending powers) as a function of x: Horner's rule unrolled into one
    expression of float literals (3x faster than the loop, bit-identical to it)."""
    expr = repr(float(coef[-1]))
    for c in reversed(coef[:-1]):
        expr = f"({expr}) * x + {float(c)!r}"
    return eval(f"lambda x: {expr}")  # noqa: S307 - built from float literals only
# Quintic rest-to-rest blends for the q1 correction merged into an iteration: h1 goes 0 -> 1
# with zero slope and curvature at both ends; h2 has h2(1) = 0, h2'(1) = 1 (and zero
# curvature at both ends), so X h1 + V h2 moves q1 by X and changes q1' by V / T.
_H1, _H1D = (0.0, 0.0, 0.0, 10.0, -15.0, 6.0), (0.0, 0.0, 30.0, -60.0, 30.0)
_H2, _H2D = (0.0, 0.0, 0.0, -4.0, 7.0, -3.0), (0.0, 0.0, -12.0, 28.0, -15.0)
# The shapes evaluated every tick of a command.
_p, _p1, _p2, _q, _dq = (_polynomial(c) for c in (_P_COEF, _P1_COEF, _P2_COEF, _Q_COEF,
                                                     _DQ_COEF))
_h1, _h1d, _h2, _h2d = (_polynomial(c) for c in (_H1, _H1D, _H2, _H2D))


@dataclass
class IterationRecord:
    """One open-loop command of the form (20): a contraction iteration or a pulse.

    Times in s, angles in rad, lengths in m. ``position_error = wrap(q2d - q2k)`` and
    ``velocity_error = -q2k'`` are the passive errors at the start (the paper's
    ``(q2d - q2(kT), -q2'(kT))``); the ``*_end`` fields are filled when the command ends.
    """

    kind: str                 # "contraction" or "pulse"
    index: int                # contraction iteration k = 1, 2, ... (pulses: their count)
    start_time: float
    period: float             # T_k
    amplitude: float          # A_k (m)
    q1k: float
    q1k_dot: float
    q2k: float
    q2k_dot: float
    position_error: float
    velocity_error: float
    q1_error: float           # q1d - q1k
    planned_velocity_change: float
    peak_acceleration: float  # |A| P_MAX / T^2
    in_hold: bool = False
    note: str = ""
    end_time: Optional[float] = None
    q1_end: Optional[float] = None
    q1_dot_end: Optional[float] = None
    q2_end: Optional[float] = None
    q2_dot_end: Optional[float] = None

    @property
    def velocity_ratio(self) -> Optional[float]:
        """``q2'(end) / q2k'`` (ERRATA 2: about eta2 for a contraction iteration)."""
        if self.q2_dot_end is None or self.q2k_dot == 0.0:
            return None
        return self.q2_dot_end / self.q2k_dot

    @property
    def position_ratio(self) -> Optional[float]:
        """Passive position error at the end over the one at the start (ERRATA 3: rho1)."""
        if self.q2_end is None or self.position_error == 0.0:
            return None
        return (self.position_error - (self.q2_end - self.q2k)) / self.position_error


@dataclass
class PhaseRecord:
    """A phase, when it started and ended (None while current), and why it started."""

    phase: str
    start: float
    note: str = ""
    end: Optional[float] = None


def _positive(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


class IterativeSteering:
    """Iterative steering set-point regulation of the P_a R_u robot (a ``ControlLaw``).

    Parameters
    ----------
    model : PRModel
        The controller's own model (PFL, k2); its friction is cancelled by the PFL.
    goal : array_like, shape (2,)
        ``(q1d, q2d)`` in m, rad (q2d modulo 2 pi).
    kp, kd : float
        PD gains of eq. (19) for alignment, coasting and hold (1/s^2, 1/s).
    eta1, eta2 : float
        Contraction parameters of eqs. (21)-(22); checked by
        :func:`steering_command.validate_contraction_rates` (ERRATA 3).
    tolerance, velocity_tolerance : float
        Goal tolerances on ``|q1 - q1d|``, ``|wrap(q2 - q2d)|`` (m, rad) and on ``|q1'|``,
        ``|q2'|`` (m/s, rad/s).
    effort_limit : float
        Prism force bound (N).
    align_tolerance, align_velocity_tolerance : float, optional
        End of (re)alignment; default ``tolerance / 2`` and ``velocity_tolerance``.
    realign_tolerance, realign_velocity_tolerance : float
        Re-alignment triggers at the end of a command (m, m/s); a deferred re-alignment is
        forced beyond 5x these.
    realign_time_fraction : float
        A re-alignment is done only if it fits in this fraction of the time q2 needs to
        reach q2d (otherwise it is deferred: the q1 offset does not disturb the reduced
        passive dynamics), and is cut short after it.
    realign_kp, realign_kd : float
        PD (19) gains of the re-alignment (fast: ERRATA 5; the errors are ~1 mm, so the
        accelerations stay small). Used below 5 cm of error; above, (kp, kd).
    align_speed_limit : float
        PD (19) is applied as ``a = kd (clip(kp/kd (q1d - q1), +-limit) - q1')``, i.e. as
        is unless q1' would exceed the limit (m/s): a long alignment at full speed pumps
        the passive joint (dq2' ~ int sin(2 q2) q1'^2 dt). With 2.5 m/s the paper's 1 m
        alignment is limited only while the error exceeds 0.83 m (peak |a| 30 m/s^2).
    entry_margin : float
        Contraction starts at ``phi >= entry_margin * phi_d`` (ERRATA 4), in (0, 1).
    acceleration_limit : float, optional
        Budget for ``|a|`` (m/s^2); default ``0.8 effort_limit / (m1 + m2)``.
    excursion_limit : float
        Largest planned excursion ``|A| max|P2|`` of q1 during a command (m).
    period_nominal, period_min, period_max : float
        Wanted first ``T_k`` (sets the approach speed that pulses aim for), shortest and
        longest admissible iteration (s).
    pulse_period : float
        Duration of a transition pulse (s); shortened so that q2 moves at most 0.3 rad.
    pulse_window : float
        Pulses are given where ``|sin 2q2| >= pulse_window`` (leverage), in (0, 1).
    coast_time_max : float
        Longest coast accepted before a pulse is preferred (s).
    spin_speed : float
        Above this passive speed (rad/s) the transition brakes by making q1' follow
        ``kappa cos q2`` (a pulse would last only a fraction of a turn).
    travel_speed : float
        Least speed (rad/s) pulses aim for when a braking window still lies between the
        passive joint and the region (the approach speed is set there).
    hold_tolerance, hold_velocity_tolerance : float, optional
        Leave hold beyond these; default 5x the goal tolerances.
    amplitude_sine : {"path", "start"}
        ``"start"``: ``sin 2q2k`` in ``A_k`` exactly as ERRATA 2. ``"path"`` (default): the
        mean of ``sin 2q2`` along the coasting path weighted by ``q1'^2``
        (:func:`steering_command.path_weighted_sin2`); same formula to leading order, but
        it keeps the velocity contraction at eta2 when ``q2k' T_k`` is not small (first
        iterations) and keeps ``A_k`` finite near a region boundary. With ``"start"`` use
        ``entry_margin >= 0.4``: from the default 0.25 the first iteration of ERRATA 2's
        formula over-contracts q2' (ratio ~0) on the paper's example, and it reverses q2'
        below ~0.15 (tests/test_steering_errata.py, ERRATA 4).
    control_period : float
        Tick period (s); each tick holds the *mean* of eq. (20) over the tick, so that
        ``int a = 0`` holds exactly under the zero-order hold. 0 samples a(t) instead.
    q1_limits : (float, float), optional
        Prism range; a command whose planned excursion leaves it has its amplitude reduced.
    boundary_margin : float
        How far a goal on a quadrant boundary is moved inside (rad).
    adapt_k2 : bool
        Estimate k2 online from the passive joint's response (default False: the model's
        k2, as in the paper). For this robot ``q2'' = sin(q2) q1'' / k2`` holds exactly
        (no gravity, no passive friction), so over each interval between two decisions
        ``dq2' = (1/k2) int sin(q2) a dt`` with the commanded ``a``, plus
        ``-(b2/J2) int q2' dt`` with passive friction (and a prism-friction term the PFL
        does not cancel); 1/k2 and the friction terms are a regularised least-squares
        fit over the excited intervals without a saturated tick (``passive_friction_
        estimate`` holds ``-b2/J2``), k2 kept within [0.5, 2] of the model's. It absorbs
        the model's error on k2 and on the PFL gain (a mass or inertia off by 10 %
        shifts k2 by up to 18 %: the contractions then miss q2d and the planner loops),
        and friction does not bias it.
    name : str
        Law name.
    """

    PHASES = (ALIGNMENT, TRANSITION, CONTRACTION, REALIGNMENT, HOLD)

    def __init__(self, model, goal, kp: float = 36.0, kd: float = 12.0, eta1: float = 0.2,
                 eta2: float = 0.5, tolerance: float = 1e-4, velocity_tolerance: float = 2e-5,
                 effort_limit: float = 100.0, *, align_tolerance: Optional[float] = None,
                 align_velocity_tolerance: Optional[float] = None,
                 realign_tolerance: float = 1e-3, realign_velocity_tolerance: float = 1e-3,
                 realign_time_fraction: float = 0.5, realign_kp: float = 400.0,
                 realign_kd: float = 40.0, align_speed_limit: float = 2.5,
                 entry_margin: float = 0.25,
                 acceleration_limit: Optional[float] = None, excursion_limit: float = 2.0,
                 period_nominal: float = 2.0, period_min: float = 0.1,
                 period_max: float = 15.0, pulse_period: float = 1.5,
                 pulse_window: float = 0.5, coast_time_max: float = 30.0,
                 spin_speed: float = 0.8, travel_speed: float = 0.4,
                 hold_tolerance: Optional[float] = None,
                 hold_velocity_tolerance: Optional[float] = None,
                 amplitude_sine: str = "path", control_period: float = 0.001,
                 q1_limits=None, boundary_margin: float = 0.02,
                 adapt_k2: bool = False, name: str = "iterative_steering"):
        self.model = model
        self.name = str(name)
        g = np.asarray(goal, dtype=float).reshape(-1)
        if g.shape != (2,) or not np.all(np.isfinite(g)):
            raise ValueError(f"goal must be 2 finite numbers (q1d, q2d), got {goal!r}")
        self.kp = _positive("kp", kp)
        self.kd = _positive("kd", kd)
        self.realign_kp = _positive("realign_kp", realign_kp)
        self.realign_kd = _positive("realign_kd", realign_kd)
        # Settling time of the re-alignment PD to the align tolerances, ~6 / sqrt(kp)
        # when critically damped; used to decide whether a re-alignment fits.
        self._realign_duration = 6.0 / math.sqrt(self.realign_kp)
        self.align_speed_limit = _positive("align_speed_limit", align_speed_limit)
        # A PD phase that cannot reach the align tolerances (e.g. tick-level ripple while
        # q2 spins) ends after this, once within the re-alignment tolerances.
        self._pd_time_max = 20.0 / math.sqrt(self.kp)
        sc.validate_contraction_rates(eta1, eta2)
        self.eta1, self.eta2 = float(eta1), float(eta2)
        self.tolerance = _positive("tolerance", tolerance)
        self.velocity_tolerance = _positive("velocity_tolerance", velocity_tolerance)
        self.effort_limit = _positive("effort_limit", effort_limit)
        self.align_tolerance = _positive(
            "align_tolerance", self.tolerance / 2 if align_tolerance is None else align_tolerance)
        self.align_velocity_tolerance = _positive(
            "align_velocity_tolerance", self.velocity_tolerance
            if align_velocity_tolerance is None else align_velocity_tolerance)
        self.realign_tolerance = _positive("realign_tolerance", realign_tolerance)
        self.realign_velocity_tolerance = _positive("realign_velocity_tolerance",
                                                    realign_velocity_tolerance)
        self.realign_time_fraction = _positive("realign_time_fraction", realign_time_fraction)
        mu = float(entry_margin)
        if not 0.0 < mu < 1.0:
            raise ValueError(f"entry_margin must be in (0, 1), got {entry_margin!r}")
        self.entry_margin = mu
        if acceleration_limit is None:
            acceleration_limit = 0.8 * self.effort_limit / model.M11
        self.acceleration_limit = _positive("acceleration_limit", acceleration_limit)
        self.excursion_limit = _positive("excursion_limit", excursion_limit)
        self.period_nominal = _positive("period_nominal", period_nominal)
        self.period_min = _positive("period_min", period_min)
        self.period_max = _positive("period_max", period_max)
        if not self.period_min < self.period_nominal < self.period_max:
            raise ValueError("period_min < period_nominal < period_max is required")
        self.pulse_period = _positive("pulse_period", pulse_period)
        pw = float(pulse_window)
        if not 0.0 < pw < 1.0:
            raise ValueError(f"pulse_window must be in (0, 1), got {pulse_window!r}")
        self.pulse_window = pw
        self.coast_time_max = _positive("coast_time_max", coast_time_max)
        self.spin_speed = _positive("spin_speed", spin_speed)
        self.travel_speed = _positive("travel_speed", travel_speed)
        self.hold_tolerance = _positive(
            "hold_tolerance", 5 * self.tolerance if hold_tolerance is None else hold_tolerance)
        self.hold_velocity_tolerance = _positive(
            "hold_velocity_tolerance", 5 * self.velocity_tolerance
            if hold_velocity_tolerance is None else hold_velocity_tolerance)
        if amplitude_sine not in ("start", "path"):
            raise ValueError(f"amplitude_sine must be 'start' or 'path', got {amplitude_sine!r}")
        self.amplitude_sine = amplitude_sine
        cp = float(control_period)
        if not (math.isfinite(cp) and cp >= 0.0):
            raise ValueError(f"control_period must be finite and >= 0, got {control_period!r}")
        self.control_period = cp
        if q1_limits is not None:
            lo, hi = (float(x) for x in q1_limits)
            if not lo < hi:
                raise ValueError(f"q1_limits must be (lo, hi) with lo < hi, got {q1_limits!r}")
            q1_limits = (lo, hi)
        self.q1_limits = q1_limits
        self.boundary_margin = _positive("boundary_margin", boundary_margin)
        if self.boundary_margin >= math.pi / 8:
            raise ValueError(f"boundary_margin must be < pi/8, got {boundary_margin!r}")

        # Goal and goal frame.
        self.q1d = float(g[0])
        q2d = float(g[1])
        S, sigma, phi_d = sc.goal_frame(q2d)
        self.goal_note = ""
        bm = self.boundary_margin
        if phi_d < bm:
            self.goal_note = (f"goal q2d = {q2d:.6g} is within {bm} rad of q2 = {S:.6g} (link "
                              f"along the prism), where no contraction region exists: "
                              f"regulating to q2d = {S + sigma * bm:.6g}")
            phi_d = bm
        elif phi_d > math.pi / 2 - bm:
            self.goal_note = (f"goal q2d = {q2d:.6g} is within {bm} rad of a quadrant boundary "
                              f"q2 = pi/2 + k pi, where contraction needs unbounded "
                              f"accelerations: regulating to "
                              f"q2d = {S + sigma * (math.pi / 2 - bm):.6g}")
            phi_d = math.pi / 2 - bm
        self.S, self.sigma, self.phi_d = S, sigma, phi_d
        self.q2d = S + sigma * phi_d           # the goal actually regulated to
        self.q2d_requested = q2d
        self.k2 = self.k2_model = float(model.k2)
        self.adapt_k2 = bool(adapt_k2)
        self.rho1 = sc.position_contraction_factor(self.eta1, self.eta2)
        self._alpha_window = 0.5 * math.asin(self.pulse_window)
        self._plan_speeds()
        self.reset()

    # ------------------------------------------------------------------ planning constants
    def ideal_iterations(self, v0: float):
        """The iterations ERRATA 3 predicts from the region entry at goal-frame speed
        ``v0``: list of ``(T_k, |A_k|, peak |a|)`` until the passive errors are 1/5 of
        the tolerances (at most 200)."""
        e = (1.0 - self.entry_margin) * self.phi_d
        v = float(v0)
        out = []
        for _ in range(200):
            phi = self.phi_d - e
            T = (1.0 - self.eta1) * e / v
            s2 = (math.sin(2.0 * phi) if self.amplitude_sine == "start"
                  else sc.path_weighted_sin2(phi, v, T))
            A = self.k2 * math.sqrt(T * (1.0 - self.eta2) * v / (sc.BETA * s2))
            out.append((T, A, A * sc.P_MAX / (T * T)))
            e *= self.rho1
            v *= self.eta2
            if e < 0.2 * self.tolerance and v < 0.2 * self.velocity_tolerance:
                break
        return out

    def _plan_speeds(self):
        """Goal-frame approach speeds: ``speed_nominal`` (what pulses aim for) and the
        range ``[speed_min, speed_max]`` accepted for coasting into the region."""
        seq = self.ideal_iterations(1.0)     # peak a scales as v^2, T as 1/v, A as v^0
        a1 = max(x[2] for x in seq)
        T1 = seq[0][0]
        v_amax = math.sqrt(self.acceleration_limit / a1)
        self.speed_max = 0.9 * v_amax
        self.speed_min = T1 / self.period_max
        self.speed_nominal = max(min(T1 / self.period_nominal, 0.6 * v_amax),
                                 1.5 * self.speed_min)
        # Direct last leg, from the end of the III' braking window to the entry, at the
        # approach speed; too long -> the reversal route (see _desired_velocity).
        alpha = 0.5 * math.asin(self.pulse_window)
        leg = math.pi / 2 + alpha + self.entry_margin * self.phi_d
        app = min(max(self.speed_nominal, 2.0 * leg / self.coast_time_max), 0.8 * self.speed_max)
        self._reverse_route = leg / app > self.coast_time_max

    # ------------------------------------------------------------------ public state
    def reset(self):
        """Forget everything; the next :meth:`update` starts over (alignment)."""
        self._started = False
        self._phase = ALIGNMENT
        self._maneuver = PD
        self._note = ""
        self._t_last = None
        self._k = 0                    # contraction iterations started
        self._npulse = 0
        self._contracting = False      # the last command was a contraction iteration
        self._holding = False
        self._aligned_once = False
        self._done_flag = False
        self.iterations: list = []     # IterationRecord, kind "contraction"
        self.pulses: list = []         # IterationRecord, kind "pulse"
        self.phases: list = []         # PhaseRecord
        self.peak_effort = 0.0
        self.peak_acceleration = 0.0
        self.saturated_ticks = 0
        self._cmd = None
        self._cmd_t0 = 0.0
        self._cmd_T = 1.0
        self._cmd_amp = 0.0
        self._cmd_q1k = self._cmd_v1k = self._cmd_q2k = self._cmd_wk = 0.0
        self._cmd_c1 = self._cmd_c2 = 0.0
        self._cmd_X = self._cmd_V = self._cmd_sk = 0.0
        self._coast_t0 = 0.0
        self._coast_need = 0.0
        self._coast_target = 0.0
        self._spin_sign = 1.0
        self._spin_exit = 0.0
        self._gamma = 1.0
        self._it_phi0 = self._it_v0 = 0.0
        self._coast_progress = 0.0
        self._coast_dist = 0.0
        self._coast_last = 0.0
        self._coast_v0 = 0.0
        self._pd_deadline = math.inf
        self._pd_t0 = 0.0
        self._reset_k2_estimate()

    @property
    def phase(self) -> str:
        return self._phase

    @property
    def done(self) -> bool:
        """In hold with every error within the tolerances."""
        return self._done_flag

    @property
    def iteration(self) -> int:
        return self._k

    def phase_times(self):
        """``[(phase, start, end), ...]`` in order (end None for the current phase)."""
        return [(p.phase, p.start, p.end) for p in self.phases]

    # ------------------------------------------------------------------ k2 estimate
    def _reset_k2_estimate(self):
        if self.k2 != self.k2_model:
            self.k2 = self.k2_model
            self._plan_speeds()
        # Regularised least squares of dq2' = g X + c Z + d W over the intervals between
        # decisions: g = 1/k2, c = -b2/J2 (passive friction), d = the prism friction the
        # PFL does not cancel, seen through the coupling. The prior (g0 = 1/k2_model,
        # c = d = 0) counts as a weak measurement: prior std 30 % of g0 and 0.05 1/s for
        # c and d, against a measurement std of 1e-3 rad/s per interval; it decides only
        # the directions the intervals have not excited yet (one alignment alone cannot
        # tell a smaller 1/k2 from friction; the coasts that follow can).
        g0 = 1.0 / self.k2_model
        self._k2_prior = np.array([g0, 0.0, 0.0])
        self._k2_weight = np.diag([(1e-3 / (0.3 * g0)) ** 2, (1e-3 / 0.05) ** 2,
                                   (1e-3 / 0.05) ** 2])
        self._k2_A = self._k2_weight.copy()
        self._k2_b = self._k2_weight @ self._k2_prior
        self._k2_intervals = 0
        self.passive_friction_estimate = 0.0   # c = -b2/J2, 1/s
        self._seg_x = 0.0                  # X = int sin(q2) a dt since the last decision
        self._seg_z = 0.0                  # Z = int q2' dt
        self._seg_wq = 0.0                 # W = int sin(q2) q1' dt
        self._seg_w0 = None                # q2' at the last decision
        self._seg_ok = True                # no saturated tick in the interval

    def _close_k2_interval(self, w):
        """End the interval at a decision; returns a note when the estimate moved."""
        x, z, wq, w0, ok = self._seg_x, self._seg_z, self._seg_wq, self._seg_w0, self._seg_ok
        self._seg_x = self._seg_z = self._seg_wq = 0.0
        self._seg_w0, self._seg_ok = w, True
        if (not self.adapt_k2 or w0 is None or not ok
                or (abs(x) / self.k2_model < 0.01 and abs(z) < 0.05)):
            return ""
        phi = np.array([x, z, wq])
        self._k2_A += np.outer(phi, phi)
        self._k2_b += phi * (w - w0)
        self._k2_intervals += 1
        try:
            g, c, _ = np.linalg.solve(self._k2_A, self._k2_b)
        except np.linalg.LinAlgError:
            return ""
        if not (math.isfinite(g) and g > 0.0):
            return ""
        self.passive_friction_estimate = float(c)
        k2 = min(max(1.0 / g, 0.5 * self.k2_model), 2.0 * self.k2_model)
        if abs(k2 - self.k2) <= 1e-3 * self.k2:
            return ""
        old, self.k2 = self.k2, k2
        self._plan_speeds()
        return (f"k2 = {k2:.4g} m estimated from the passive response over "
                f"{self._k2_intervals} interval(s) (was {old:.4g}, model {self.k2_model:.4g}; "
                f"passive damping {-c:.2g} 1/s)")

    # ------------------------------------------------------------------ helpers
    def _set_phase(self, t, phase, note=""):
        if not self.phases or self.phases[-1].phase != phase:
            if self.phases:
                self.phases[-1].end = t
            self.phases.append(PhaseRecord(phase, t, note))
        self._phase = phase

    def _frame(self, q2, w):
        return sc.to_goal_frame(q2, w, self.S, self.sigma)

    def _at_goal(self, q1, q2, v1, w):
        return (abs(q1 - self.q1d) < self.tolerance
                and abs(wrap_angle(q2 - self.q2d)) < self.tolerance
                and abs(v1) < self.velocity_tolerance and abs(w) < self.velocity_tolerance)

    def _projected(self, q1, q2, v1, w):
        """Passive state once q1 is back at (q1d, 0): ``(q2 + s (q1d - q1)/k2,
        q2' - s q1'/k2)``, ``s = sin q2``.

        First order of the reduced model: ``d/dt (q2' - sin(q2) q1'/k2) = -cos(q2) q2' q1'
        / k2`` is second order, so realigning q1 shifts q2 by ``sin(q2) dq1 / k2`` and q2'
        by ``-sin(q2) q1' / k2``. Every decision and every plan uses this projected state,
        so a re-alignment (or an iteration started with q1 off q1d) changes nothing the
        planner did not expect.
        """
        s = math.sin(q2) / self.k2
        return q2 + s * (self.q1d - q1), w - s * v1

    def _misaligned(self, q1, v1):
        return (abs(q1 - self.q1d) > self.realign_tolerance
                or abs(v1) > self.realign_velocity_tolerance)

    def _aligned(self, q1, v1, realign=False):
        if realign:
            # A re-alignment only has to stop the drift: the planner works on the projected
            # passive state, so a small q1 offset left over does not matter.
            return (abs(q1 - self.q1d) < 0.25 * self.realign_tolerance
                    and abs(v1) < 0.25 * self.realign_velocity_tolerance)
        return (abs(q1 - self.q1d) < self.align_tolerance
                and abs(v1) < self.align_velocity_tolerance)

    def _pd(self, q1, v1, realign):
        """PD (19) toward q1d: the fast re-alignment gains for small errors, else (kp, kd)
        with q1' limited to ``align_speed_limit``; |a| within the acceleration budget."""
        e = self.q1d - q1
        if realign and -0.05 < e < 0.05:
            a = self.realign_kp * e - self.realign_kd * v1
        else:
            vr = self.kp / self.kd * e
            lim = self.align_speed_limit
            if vr > lim:
                vr = lim
            elif vr < -lim:
                vr = -lim
            a = self.kd * (vr - v1)
        amax = self.acceleration_limit
        if a > amax:
            return amax
        if a < -amax:
            return -amax
        return a

    def _finish_command(self, t, q1, q2, v1, w):
        rec = self._cmd
        if rec is not None:
            rec.end_time, rec.q1_end, rec.q1_dot_end = t, q1, v1
            rec.q2_end = rec.q2k + wrap_angle(q2 - rec.q2k)
            rec.q2_dot_end = w
            if rec.kind == "contraction":
                # Advance of q2 over the iteration against the T (w + dw/2) of ERRATA 3,
                # both measured on the projected state; corrects the next T_k.
                p2, pw = self._projected(q1, q2, v1, w)
                phi1, v1p = self._frame(p2, pw)
                predicted = self._cmd_T * 0.5 * (self._it_v0 + v1p)
                if predicted > 0.0:
                    g = wrap_angle(phi1 - self._it_phi0) / predicted
                    self._gamma = min(max(g, 0.6), 1.4)
        self._cmd = None

    def _contractible(self, q2, w):
        """Inside the open region with an admissible (possibly stretched) period."""
        phi, v = self._frame(q2, w)
        if not (v > 0.0 and 0.0 < phi < self.phi_d):
            return False
        T = (1.0 - self.eta1) * (self.phi_d - phi) / v
        return 0.9 * (1.0 + self.eta2) * T >= self.period_min and T <= self.period_max

    # ------------------------------------------------------------------ the planner
    def _decide(self, t, q1, q2, v1, w, why="", skip_align=False):
        """Choose the next phase and maneuver at a decision point: start, end of a
        command, of a coast, of a (re)alignment, drift out of hold. Works on the
        projected passive state (:meth:`_projected`)."""
        self._done_flag = False
        notes = [why] if why else []
        k2_note = self._close_k2_interval(w)
        if k2_note:
            notes.append(k2_note)
        p2, pw = self._projected(q1, q2, v1, w)
        e2 = abs(wrap_angle(p2 - self.q2d))
        passive_ok = e2 < self.tolerance and abs(pw) < self.velocity_tolerance
        if self._holding and (e2 > self.hold_tolerance
                              or abs(pw) > self.hold_velocity_tolerance):
            self._holding = False
            notes.append("left hold: the passive joint drifted")
        misaligned = self._misaligned(q1, v1) and not skip_align
        if not self._holding and passive_ok and not misaligned:
            # Within the tolerances. Keep contracting while it is possible and the residual
            # is above 1% of them: a residual q2' would otherwise carry q2 away during a
            # long hold (nothing brakes it on a friction-free robot).
            settled = (e2 < 0.01 * self.tolerance
                       and abs(pw) < 0.01 * self.velocity_tolerance)
            if settled or not self._contractible(p2, pw):
                self._holding = True
                notes.append("goal reached")
        why = "; ".join(n for n in notes if n)
        phi, v = self._frame(p2, pw)
        if (misaligned and self._contracting and not passive_ok and v > 0.0
                and 0.0 < phi < self.phi_d
                and self._realign_duration > 0.5 * self.realign_time_fraction
                * (self.phi_d - phi) / v
                and abs(q1 - self.q1d) < 5.0 * self.realign_tolerance
                and abs(v1) < 5.0 * self.realign_velocity_tolerance):
            # A re-alignment now would use up the time q2 needs to reach q2d. The q1
            # offset does not disturb the reduced passive dynamics (the plan uses the
            # projected state), so it is deferred to the next iteration end or to hold.
            misaligned = False
            why = (why + "; " if why else "") + "re-alignment deferred (q2 close to q2d)"
        if misaligned:
            phase = HOLD if self._holding else (
                REALIGNMENT if self._aligned_once else ALIGNMENT)
            self._set_phase(t, phase, why)
            self._maneuver = PD
            self._pd_t0 = t
            self._note = (why + "; " if why else "") + (
                f"aligning q1: error {self.q1d - q1:.2e} m, q1' {v1:.2e} m/s")
            # q2 coasts meanwhile: do not use up the time it needs to reach q2d.
            self._pd_deadline = math.inf
            if (self._contracting and not passive_ok and v > 0.0 and 0.0 < phi < self.phi_d
                    and abs(q1 - self.q1d) < 5.0 * self.realign_tolerance
                    and abs(v1) < 5.0 * self.realign_velocity_tolerance):
                self._pd_deadline = t + self.realign_time_fraction * (self.phi_d - phi) / v
            return
        self._aligned_once = True
        # Contraction (eqs. 20-22): inside the region, entered with the margin (ERRATA 4);
        # once contracting, anywhere in the open region.
        lo = 0.0 if self._contracting else self.entry_margin * self.phi_d
        if not self._holding and v > 0.0 and phi > 0.0 and lo <= phi < self.phi_d:
            ok, msg = self._start_iteration(t, q1, q2, v1, w, phi, v, why)
            if ok:
                return
            if msg:
                why = (why + "; " if why else "") + msg
        elif self._contracting and not self._holding:
            why = (why + "; " if why else "") + "left the contraction region" + (
                " (passive joint reversed)" if v <= 0.0 else " (overshoot)")
        self._contracting = False
        if self._holding:
            self._set_phase(t, HOLD, why)
            self._maneuver = PD
            self._pd_deadline = math.inf
            self._note = why
            self._done_flag = self._at_goal(q1, q2, v1, w)
            return
        self._plan_transition(t, q1, q2, v1, w, phi, v, why)

    def _amplitude_cap(self, T):
        cap = min(self.acceleration_limit * T * T / sc.P_MAX, self.excursion_limit / sc.P2_MAX)
        if self.q1_limits is not None:
            lo, hi = self.q1_limits
            room = min(hi - self.q1d, self.q1d - lo)
            cap = min(cap, max(room, 0.0) / sc.P2_MAX)
        return cap

    def _start_iteration(self, t, q1, q2, v1, w, phi, v, why):
        """One iteration of eqs. (20)-(22) from the sampled state: (started, why not)."""
        e = self.phi_d - phi
        gamma = self._gamma if self._contracting else 1.0
        T = (1.0 - self.eta1) * e / (gamma * v)                     # eq. (21)
        notes = []
        if gamma != 1.0:
            notes.append(f"T_k scaled by 1/{gamma:.3f} (measured advance of q2)")
        if T > self.period_max:
            return False, f"T_k = {T:.3g} s > period_max: passive joint too slow"
        dv = -(1.0 - self.eta2) * v                                 # ERRATA 2 target
        if T < self.period_min:
            # Stretch T and ask for the velocity change that still lands at rho1 e.
            Tn = self.period_min
            if Tn > 0.9 * (1.0 + self.eta2) * T:
                return False, f"T_k = {T:.3g} s < period_min and cannot be stretched"
            dv = 2.0 * ((1.0 - self.rho1) * e / Tn - v)
            notes.append(f"T_k = {T:.3g} s stretched to {Tn:.3g} s")
            T = Tn
        if self.amplitude_sine == "path":
            s2 = sc.path_weighted_sin2(phi, v, T)
        else:
            s2 = math.sin(2.0 * phi)
        if not s2 > 1e-6:
            return False, f"sin 2q2k = {s2:.2e}: on a region boundary (ERRATA 4)"
        A_abs = self.k2 * math.sqrt(T * (-dv) / (sc.BETA * s2))     # ERRATA 2
        cap = self._amplitude_cap(T)
        if A_abs > cap:
            if not self._contracting and cap < 0.7 * A_abs:
                return False, (f"|A_1| = {A_abs:.3g} exceeds the budget {cap:.3g}: passive "
                               f"joint too fast to start contracting")
            notes.append(f"|A_k| = {A_abs:.3g} limited to {cap:.3g} by the acceleration/"
                         f"excursion budget: less velocity contraction")
            A_abs = cap
        A = sc.amplitude_sign(q2) * A_abs
        self._it_phi0, self._it_v0 = phi, v
        # Merged re-alignment: the iteration also brings q1 from (q1k, q1k') to (q1d, 0)
        # with a smooth quintic, so that no q1 offset is left for a final re-alignment
        # (whose passive effect through unknown friction would come after the last
        # iteration). Its first-order passive effect is the one the projection expects.
        X = self.q1d - q1 - v1 * T
        Vc = -v1 * T
        self._k += 1
        self._contracting = True
        dv_plan = -sc.BETA * A * A * s2 / (self.k2 * self.k2 * T)
        rec = IterationRecord(
            kind="contraction", index=self._k, start_time=t, period=T, amplitude=A, q1k=q1,
            q1k_dot=v1, q2k=q2, q2k_dot=w, position_error=self.sigma * e, velocity_error=-w,
            q1_error=self.q1d - q1, planned_velocity_change=self.sigma * dv_plan,
            peak_acceleration=A_abs * sc.P_MAX / (T * T), in_hold=self._holding,
            note="; ".join(notes))
        self.iterations.append(rec)
        self._begin_command(t, rec, T, A, q1, v1, q2, w, X, Vc)
        self._set_phase(t, HOLD if self._holding else CONTRACTION, why)
        self._maneuver = STEER
        self._note = "; ".join([n for n in [why] if n] + notes)
        return True, ""

    def _begin_command(self, t, rec, T, amp, q1, v1, q2, w, X=0.0, V=0.0):
        self._cmd = rec
        self._cmd_X, self._cmd_V = X, V
        self._cmd_sk = math.sin(q2) / self.k2
        self._cmd_t0 = t
        self._cmd_T = T
        self._cmd_amp = amp
        self._cmd_q1k, self._cmd_v1k = q1, v1
        self._cmd_q2k, self._cmd_wk = q2, w
        s, c = math.sin(q2), math.cos(q2)
        k2 = self.k2
        self._cmd_c1 = s / k2 * amp                     # first-order passive coefficient
        self._cmd_c2 = s * c / (k2 * k2) * amp * amp    # second-order

    def _final_leg(self, phi):
        """True when, moving forward from ``phi``, the passive joint can only coast into the
        region (no braking window before the entry, or the reversal route's last leg)."""
        if self._reverse_route:
            return -math.pi / 2 <= phi < self.entry_margin * self.phi_d
        return -math.pi / 2 - self._alpha_window <= phi < self.entry_margin * self.phi_d

    def _approach_speed(self, phi):
        """Speed for the last leg into the region: nominal, raised so that the coast takes
        at most half of ``coast_time_max``, capped by the acceleration budget."""
        dist = (self.entry_margin * self.phi_d - phi) % _TWO_PI
        return min(max(self.speed_nominal, 2.0 * dist / self.coast_time_max),
                   0.8 * self.speed_max)

    def _desired_velocity(self, phi, v):
        """Goal-frame passive velocity the transition aims for at ``phi`` (moving at v).

        Direct route: forward; the approach speed from the last braking window (III') on,
        at least ``travel_speed`` before. Reversal route (goals so close to q2 = k pi that
        the direct last leg, from III', would take longer than ``coast_time_max`` at the
        approach speed): run past the goal, reverse in I', come back through q2 = k pi and
        reverse again in IV' just below it, from where the last leg is short.
        """
        a = self._alpha_window
        entry = self.entry_margin * self.phi_d
        app = self._approach_speed(phi)
        travel = max(app, self.travel_speed)
        if not self._reverse_route:
            return app if -math.pi + a <= phi < entry else travel
        if v < 0.0:
            return app if -math.pi / 2 + a < phi < math.pi / 2 else -travel
        if -math.pi / 2 <= phi < entry:
            return app
        if entry <= phi <= math.pi / 2 - a:
            return -travel
        return travel

    def _plan_transition(self, t, q1, q2, v1, w, phi, v, why):
        """Coast into the region, or change the passive velocity (module doc)."""
        self._set_phase(t, TRANSITION, why)
        entry = self.entry_margin * self.phi_d
        notes = [why] if why else []
        # a) Heading for the region at an admissible speed: coast (the paper's transition).
        #    On the final leg coasting is the only way in, however long it takes.
        if v > 0.0 and (not self._reverse_route or self._final_leg(phi)):
            dist = (entry - phi) % _TWO_PI
            if self.speed_min <= v <= self.speed_max and (
                    dist / v <= self.coast_time_max or self._final_leg(phi)):
                self._start_coast(t, q2, dist, notes + [f"coasting {dist:.3g} rad into the "
                                                        f"contraction region"], v)
                return
        target = self._desired_velocity(phi, v)
        dv = target - v
        need = 1.0 if dv > 0.0 else -1.0
        if v * target > 0.0 and abs(dv) < 0.1 * abs(target):
            # Already at the wanted velocity: coast on until it changes.
            self._maneuver = COAST_WINDOW
            self._coast_need = 0.0
            self._coast_t0 = t
            self._coast_target = target
            self._note = "; ".join(notes + [f"coasting at the wanted passive velocity "
                                            f"{self.sigma * target:.3g} rad/s"])
            return
        # b) Spinning fast: brake with q1' synchronised to cos q2 (pulses are too short).
        if abs(v) >= self.spin_speed and need * v < 0.0:
            self._maneuver = SPIN
            self._coast_t0 = t
            self._spin_sign = 1.0 if w > 0.0 else -1.0      # to stop before reversing
            self._spin_exit = max(abs(target) if v * target > 0.0 else 0.0,
                                  0.5 * self.spin_speed)
            self._note = "; ".join(notes + [f"spin-down: q1' = kappa cos q2 until |q2'| < "
                                            f"{self._spin_exit:.3g} rad/s"])
            return
        # c) Change the speed with a pulse, here or further on.
        if -need * math.sin(2.0 * phi) >= self.pulse_window:
            self._start_pulse(t, q1, q2, v1, w, phi, v, dv, notes)
            return
        dist = self._distance_to_window(phi, v, need)
        if v != 0.0 and dist / abs(v) <= self.coast_time_max:
            self._maneuver = COAST_WINDOW
            self._coast_need = need
            self._coast_t0 = t
            self._coast_target = target
            self._note = "; ".join(notes + [
                f"coasting {dist:.3g} rad to where a pulse can "
                f"{'raise' if need > 0 else 'lower'} the passive velocity"])
            return
        # d) Too slow to get anywhere: pulse in whichever direction is available here.
        if abs(math.sin(q2)) < 1e-6 and abs(w) < 1e-6:
            self._maneuver = WAIT
            self._coast_t0 = t
            self._note = "; ".join(notes + [
                "uncontrollable: the passive joint at rest on the prism axis (sin q2 = 0) is "
                "an equilibrium for every input; holding q1"])
            return
        s2 = math.sin(2.0 * phi)
        if abs(s2) < 1e-3:
            avail = need         # on q2 = pi/2 + k pi: higher orders act either way
        else:
            avail = -1.0 if s2 > 0.0 else 1.0
        notes.append("passive joint (nearly) at rest: pulse to give it velocity")
        self._start_pulse(t, q1, q2, v1, w, phi, v, avail * abs(target) - v, notes)

    def _start_coast(self, t, q2, dist, notes, v=0.0):
        self._maneuver = COAST_REGION
        self._coast_v0 = v
        self._coast_t0 = t
        self._coast_progress = 0.0
        self._coast_dist = dist
        self._coast_last = q2
        self._note = "; ".join(n for n in notes if n)

    def _distance_to_window(self, phi, v, need):
        """Angle to travel, in the direction of v, until ``-need sin 2phi >= window``."""
        a = self._alpha_window
        if need > 0:     # sin 2phi <= -window
            wins = ((math.pi / 2 + a, math.pi - a), (-math.pi / 2 + a, -a))
        else:            # sin 2phi >= window
            wins = ((a, math.pi / 2 - a), (-math.pi + a, -math.pi / 2 - a))
        best = math.inf
        for lo, hi in wins:
            if lo <= phi <= hi:
                return 0.0
            if v > 0.0:
                best = min(best, (lo - phi) % _TWO_PI)
            elif v < 0.0:
                best = min(best, (phi - hi) % _TWO_PI)
        return best

    def _start_pulse(self, t, q1, q2, v1, w, phi, v, dv, notes):
        """A command (20) sized for a goal-frame passive velocity change ``dv``:
        ``dv = -beta A^2 S / (k2^2 T)``, S the path-weighted sin 2phi."""
        T = self.pulse_period
        if abs(w) > 1e-9:
            T = min(T, 0.3 / abs(w))
        T = max(T, self.period_min)
        s2 = sc.path_weighted_sin2(phi, v, T)
        cap = self._amplitude_cap(T)
        extra = []
        if abs(s2) > 1e-3 and s2 * dv < 0.0:
            A_abs = self.k2 * math.sqrt(T * abs(dv) / (sc.BETA * abs(s2)))
        else:
            A_abs = 0.5 * cap        # on a boundary: higher orders only
            extra.append("pulse on a quadrant boundary (higher-order effect)")
        if A_abs > cap:
            extra.append(f"pulse amplitude limited to {cap:.3g}")
            A_abs = cap
        if abs(math.cos(q2)) < 0.2:
            # Near q2 = pi/2 + k pi the higher-order kick goes along A sin q2.
            sgn = (1.0 if self.sigma * dv > 0.0 else -1.0) * (1.0 if math.sin(q2) > 0 else -1.0)
        else:
            sgn = sc.amplitude_sign(q2)
        A = sgn * A_abs
        self._npulse += 1
        dv_plan = -sc.BETA * A * A * s2 / (self.k2 * self.k2 * T)
        rec = IterationRecord(
            kind="pulse", index=self._npulse, start_time=t, period=T, amplitude=A, q1k=q1,
            q1k_dot=v1, q2k=q2, q2k_dot=w, position_error=self.sigma * (self.phi_d - phi),
            velocity_error=-w, q1_error=self.q1d - q1,
            planned_velocity_change=self.sigma * dv_plan,
            peak_acceleration=A_abs * sc.P_MAX / (T * T),
            note="; ".join(n for n in notes + extra if n))
        self.pulses.append(rec)
        self._begin_command(t, rec, T, A, q1, v1, q2, w)
        self._maneuver = PULSE
        self._note = "; ".join(n for n in notes + extra + [
            f"pulse: A = {A:.3g} m over {T:.3g} s for a q2' change of "
            f"{self.sigma * dv:.3g} rad/s"] if n)

    # ------------------------------------------------------------------ the tick
    def update(self, time: float, q, qdot) -> ControlOutput:
        """One control tick: the effort for the state measured at ``time`` (s)."""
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
        if not self._started:
            self._started = True
            self._set_phase(t, ALIGNMENT)
            self._decide(t, q1, q2, v1, w, start + (": " + self.goal_note
                                                    if self.goal_note else ""))
        man = self._maneuver
        # --- end-of-maneuver checks (may re-plan) -----------------------------------
        if man is STEER or man is PULSE:
            if t - self._cmd_t0 >= self._cmd_T - 1e-9:
                kind = "iteration" if man is STEER else "pulse"
                self._finish_command(t, q1, q2, v1, w)
                self._decide(t, q1, q2, v1, w, f"end of {kind}")
        elif man is PD:
            if self._phase is HOLD:
                p2, pw = self._projected(q1, q2, v1, w)
                if (abs(wrap_angle(p2 - self.q2d)) > self.hold_tolerance
                        or abs(pw) > self.hold_velocity_tolerance):
                    self._decide(t, q1, q2, v1, w)
                else:
                    self._done_flag = self._at_goal(q1, q2, v1, w)
            elif self._aligned(q1, v1, self._phase is REALIGNMENT):
                self._decide(t, q1, q2, v1, w, f"end of {self._phase}")
            elif t > self._pd_deadline:
                self._decide(t, q1, q2, v1, w, f"{self._phase} cut short: q2 is closing in "
                             f"on q2d", skip_align=True)
            elif t - self._pd_t0 > self._pd_time_max and not self._misaligned(q1, v1):
                self._decide(t, q1, q2, v1, w, f"{self._phase} stopped after "
                             f"{self._pd_time_max:.3g} s within the re-alignment tolerances "
                             f"(q1 error {self.q1d - q1:.1e} m, q1' {v1:.1e} m/s)",
                             skip_align=True)
        elif man is COAST_REGION:
            self._coast_progress += self.sigma * wrap_angle(q2 - self._coast_last)
            self._coast_last = q2
            # (re-plan as well when friction has slowed q2 by 30%: it may never arrive)
            if (self._coast_progress >= self._coast_dist or self.sigma * w <= 0.0
                    or self.sigma * w < 0.7 * self._coast_v0
                    or (t - self._coast_t0 > self.coast_time_max
                        and not self._final_leg(self._frame(q2, w)[0]))):
                self._decide(t, q1, q2, v1, w, "end of coast")
        elif man is COAST_WINDOW:
            phi, v = self._frame(q2, w)
            target = self._desired_velocity(phi, v)
            tg0 = self._coast_target
            if ((self._coast_need != 0.0
                 and -self._coast_need * math.sin(2.0 * phi) >= self.pulse_window)
                    or abs(target - tg0) > 0.1 * abs(tg0)
                    or t - self._coast_t0 > self.coast_time_max):
                self._decide(t, q1, q2, v1, w, "end of coast")
        elif man is SPIN:
            p2, pw = self._projected(q1, q2, v1, w)
            if (abs(pw) <= self._spin_exit or pw * self._spin_sign <= 0.0
                    or abs(q1 - self.q1d) > self.excursion_limit
                    or t - self._coast_t0 > self.coast_time_max):
                self._decide(t, q1, q2, v1, w, "end of spin-down")
        elif man is WAIT:
            if abs(math.sin(q2)) >= 1e-6 or abs(w) >= 1e-6 or self._misaligned(q1, v1):
                self._decide(t, q1, q2, v1, w, "state changed")
        # --- command for this tick ------------------------------------------------------
        man = self._maneuver
        if man is STEER or man is PULSE:
            tau = t - self._cmd_t0
            T = self._cmd_T
            amp = self._cmd_amp
            l = tau / T
            if l > 1.0:
                l = 1.0
            elif l < 0.0:
                l = 0.0
            dt = self.control_period
            if dt > 0.0:
                l1 = (tau + dt) / T
                if l1 > 1.0:
                    l1 = 1.0
                p1 = _p1(l)
                a = amp / T * (_p1(l1) - p1) / dt
            else:
                p1 = _p1(l)
                a = amp / (T * T) * _p(l) if l < 1.0 else 0.0
            p2 = _p2(l)
            r1 = self._cmd_q1k + self._cmd_v1k * tau + amp * p2
            rv1 = self._cmd_v1k + amp / T * p1
            if man is STEER:
                X, V = self._cmd_X, self._cmd_V
                xc = xv = 0.0
                if X != 0.0 or V != 0.0:
                    xc = X * _h1(l) + V * _h2(l)
                    xv = (X * _h1d(l) + V * _h2d(l)) / T
                    if dt > 0.0:
                        a += ((X * _h1d(l1) + V * _h2d(l1)) / T - xv) / dt
                    elif l < 1.0:
                        a += (X * (60.0 * l - 180.0 * l * l + 120.0 * l ** 3)
                              + V * (-24.0 * l + 84.0 * l * l - 60.0 * l ** 3)) / (T * T)
                    r1 += xc
                    rv1 += xv
                c2 = self._cmd_c2
                sk = self._cmd_sk
                r2 = (self._cmd_q2k + self._cmd_wk * tau + self._cmd_c1 * p2
                      + c2 * _q(l) + sk * xc)
                rv2 = (self._cmd_wk + self._cmd_c1 / T * p1 + c2 / T * _dq(l)
                       + sk * xv)
            else:
                r2 = rv2 = _NAN
        elif man is PD:
            a = self._pd(q1, v1, self._phase is REALIGNMENT)
            r1, rv1 = self.q1d, 0.0
            if self._phase is HOLD:
                r2, rv2 = self.q2d, 0.0
            else:
                r2 = rv2 = _NAN
        elif man is SPIN:
            # q1' -> kappa cos q2 makes the projected q2' obey
            # d/dt w~ = -cos(q2) q2' q1'/k2 = -kappa cos^2(q2) q2'/k2 (braking either way),
            # with |q1 - q1d| <~ kappa/|q2'| and |a| <~ kappa |q2'|.
            # A slow position loop (0.5 1/s) keeps q1 around q1d.
            aw = abs(w) if abs(w) > 1e-3 else 1e-3
            kappa = min(0.4 * self.acceleration_limit / aw, 0.25 * self.excursion_limit * aw)
            g = kappa
            c, s_ = math.cos(q2), math.sin(q2)
            a = -g * s_ * w - 0.5 * v1 + self.kd * (g * c + 0.5 * (self.q1d - q1) - v1)
            amax = self.acceleration_limit
            if a > amax:
                a = amax
            elif a < -amax:
                a = -amax
            r1, rv1, r2, rv2 = self.q1d, g * c, _NAN, _NAN
        else:
            # Coasting or waiting: the paper's a = 0. The PD term is 0 while q1 stays at
            # q1d (friction-free robot); with friction it keeps q1 from drifting.
            a = self._pd(q1, v1, False)
            r1, rv1, r2, rv2 = self.q1d, 0.0, _NAN, _NAN
        # The effort is held for a tick: evaluate the PFL at mid-tick (O(dt^2) instead of
        # O(dt) error, which matters when q2 spins and the centrifugal term turns).
        h = 0.5 * self.control_period
        if h > 0.0:
            f = self.model.pfl_force(q2 + h * w, v1 + h * a,
                                     w + h * math.sin(q2) * a / self.k2, a)
        else:
            f = self.model.pfl_force(q2, v1, w, a)
        if self.adapt_k2:
            dt = self.control_period
            sm = math.sin(q2 + h * w)
            self._seg_x += sm * a * dt
            self._seg_z += w * dt
            self._seg_wq += sm * v1 * dt
        note = self._note
        lim = self.effort_limit
        if f > lim or f < -lim:
            f = lim if f > 0.0 else -lim
            self.saturated_ticks += 1
            self._seg_ok = False
            note = (note + "; " if note else "") + "effort saturated"
        if f > self.peak_effort or -f > self.peak_effort:
            self.peak_effort = abs(f)
        if a > self.peak_acceleration or -a > self.peak_acceleration:
            self.peak_acceleration = abs(a)
        return self._output(f, a, r1, r2, rv1, rv2, note)

    def _output(self, f, a, r1, r2, rv1, rv2, note):
        v = np.array((f, 0.0, a, r1, r2, rv1, rv2))  # one array, four views: the 1 kHz path
        return ControlOutput(
            effort=v[0:2], acceleration=v[2:3], reference_position=v[3:5],
            reference_velocity=v[5:7],
            phase=self._phase, iteration=self._k, done=self._done_flag, note=note,
            extras={"maneuver": self._maneuver})
