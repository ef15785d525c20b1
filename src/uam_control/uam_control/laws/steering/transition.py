"""The transition of iterative steering: bring the passive state into the contraction region.

Maneuvers (goal frame, module doc of :mod:`.iterative_steering`): *coast* (the paper's
``a = 0``), *pulse* (one command (20) sized for a wanted change of q2' instead of for
contraction) and *spin-down* (q1' made to follow ``kappa cos q2``, which brakes q2' at
every turn). Pulses and spin-down are used only where coasting cannot work: passive
joint at rest or too slow, moving away from the goal, or too fast for the acceleration
budget.

Why pulses, and where they can act: for any motion of q1 that returns to rest where it
started, to second order ``dq2' = -(1/(2 k2^2)) int sin(2 q2) q1'^2 dt``. The passive
velocity can therefore only be *decreased* (goal frame) where ``sin 2 phi > 0`` (the goal
quadrant I' and the opposite one III') and *increased* where ``sin 2 phi < 0`` (II', IV').
A passive joint moving away from the goal coasts (q2 wraps around) into II' or IV', is
reversed there by a pulse and comes back; one at rest gets a pulse in whichever direction
is available where it is, then coasts. On the quadrant boundaries ``q2 = pi/2 + k pi``
the pulse still acts through higher orders, in the direction of ``A sin q2``; on
``q2 = k pi`` at rest nothing acts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from uam_common.angles import wrap_angle
from uam_control.laws.steering import steering_command as sc
from uam_control.laws.steering.command import CommandPlan
from uam_control.laws.steering.contraction import ContractionPlanner
from uam_control.laws.steering.goal import SteeringGoal
from uam_control.laws.steering.records import Maneuver
from uam_control.laws.steering.tuning import SteeringTuning

__all__ = ["Transition", "TransitionPlanner"]

_TWO_PI = 2.0 * math.pi
# Module-level aliases: :meth:`TransitionPlanner.over` runs every tick.
_COAST_REGION, _COAST_WINDOW, _SPIN = Maneuver.COAST_REGION, Maneuver.COAST_WINDOW, Maneuver.SPIN


@dataclass
class Transition:
    """The maneuver chosen at a decision, and its state while it runs.

    Attributes
    ----------
    maneuver : Maneuver
        COAST_REGION, COAST_WINDOW, SPIN, PULSE or WAIT.
    note : str
    start_time : float
        s.
    distance, start_speed : float
        COAST_REGION: goal-frame angle to the region entry (rad) and the speed (rad/s)
        it was started at.
    need, target : float
        COAST_WINDOW: sign of the wanted velocity change (0: coasting at the wanted
        velocity) and the goal-frame velocity aimed for (rad/s).
    spin_sign, spin_exit : float
        SPIN: sign of q2' (stop before it reverses) and the passive speed (rad/s) at
        which the spin-down ends.
    pulse : CommandPlan or None
        PULSE: the sized command; its notes are the record's note.
    progress, last_q2 : float
        COAST_REGION: goal-frame angle travelled (rad), q2 at the last tick (rad).
    """

    maneuver: Maneuver
    note: str
    start_time: float = 0.0
    distance: float = 0.0
    start_speed: float = 0.0
    need: float = 0.0
    target: float = 0.0
    spin_sign: float = 1.0
    spin_exit: float = 0.0
    pulse: Optional[CommandPlan] = None
    progress: float = 0.0
    last_q2: float = 0.0


class TransitionPlanner:
    """Chooses the transition maneuver, sizes pulses and runs the spin-down.

    Parameters
    ----------
    goal : SteeringGoal
    contraction : ContractionPlanner
        For the amplitude budget and the ideal iterations the approach speeds follow.
    tuning : SteeringTuning
    kd : float
        PD damping (1/s) of the spin-down's velocity loop.
    """

    def __init__(self, goal: SteeringGoal, contraction: ContractionPlanner,
                 tuning: SteeringTuning, kd: float):
        self.contraction = contraction
        self.goal = goal
        self.q1d, self.phi_d, self.sigma = goal.q1d, goal.phi_d, goal.sigma
        self.kd = kd
        self.entry_margin = tuning.entry_margin
        self.entry = tuning.entry_margin * goal.phi_d
        self.pulse_window = tuning.pulse_window
        self.pulse_period = tuning.pulse_period
        self.period_min, self.period_max = tuning.period_min, tuning.period_max
        self.period_nominal = tuning.period_nominal
        self.coast_time_max = tuning.coast_time_max
        self.spin_speed = tuning.spin_speed
        self.travel_speed = tuning.travel_speed
        self.acceleration_limit = contraction.acceleration_limit
        self.excursion_limit = tuning.excursion_limit
        self.alpha_window = 0.5 * math.asin(self.pulse_window)

    def plan_speeds(self, k2: float):
        """Goal-frame approach speeds for ``k2`` (m): ``speed_nominal`` (what pulses aim
        for) and the range ``[speed_min, speed_max]`` accepted for coasting into the
        region (rad/s); and whether the reversal route is taken."""
        seq = self.contraction.ideal_iterations(1.0, k2, self.entry_margin)
        a1 = max(x[2] for x in seq)          # peak a scales as v^2, T as 1/v, A as v^0
        T1 = seq[0][0]
        v_amax = math.sqrt(self.acceleration_limit / a1)
        self.speed_max = 0.9 * v_amax
        self.speed_min = T1 / self.period_max
        self.speed_nominal = max(min(T1 / self.period_nominal, 0.6 * v_amax),
                                 1.5 * self.speed_min)
        # Direct last leg, from the end of the III' braking window to the entry, at the
        # approach speed; too long -> the reversal route (see desired_velocity).
        leg = math.pi / 2 + self.alpha_window + self.entry
        app = min(max(self.speed_nominal, 2.0 * leg / self.coast_time_max), 0.8 * self.speed_max)
        self.reverse_route = leg / app > self.coast_time_max

    def final_leg(self, phi: float) -> bool:
        """True when, moving forward from ``phi``, the passive joint can only coast into the
        region (no braking window before the entry, or the reversal route's last leg)."""
        if self.reverse_route:
            return -math.pi / 2 <= phi < self.entry
        return -math.pi / 2 - self.alpha_window <= phi < self.entry

    def approach_speed(self, phi: float) -> float:
        """Speed for the last leg into the region: nominal, raised so that the coast takes
        at most half of ``coast_time_max``, capped by the acceleration budget."""
        dist = (self.entry - phi) % _TWO_PI
        return min(max(self.speed_nominal, 2.0 * dist / self.coast_time_max),
                   0.8 * self.speed_max)

    def desired_velocity(self, phi: float, v: float) -> float:
        """Goal-frame passive velocity the transition aims for at ``phi`` (moving at v).

        Direct route: forward; the approach speed from the last braking window (III') on,
        at least ``travel_speed`` before. Reversal route (goals so close to q2 = k pi that
        the direct last leg, from III', would take longer than ``coast_time_max`` at the
        approach speed): run past the goal, reverse in I', come back through q2 = k pi and
        reverse again in IV' just below it, from where the last leg is short.
        """
        a = self.alpha_window
        entry = self.entry
        app = self.approach_speed(phi)
        travel = max(app, self.travel_speed)
        if not self.reverse_route:
            return app if -math.pi + a <= phi < entry else travel
        if v < 0.0:
            return app if -math.pi / 2 + a < phi < math.pi / 2 else -travel
        if -math.pi / 2 <= phi < entry:
            return app
        if entry <= phi <= math.pi / 2 - a:
            return -travel
        return travel

    def distance_to_window(self, phi: float, v: float, need: float) -> float:
        """Angle to travel, in the direction of v, until ``-need sin 2phi >= window``."""
        a = self.alpha_window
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

    def plan(self, t: float, q2: float, w: float, phi: float, v: float, notes: list,
             k2: float) -> Transition:
        """The maneuver from ``t`` (s) and the passive state (q2, q2' in rad, rad/s;
        ``(phi, v)`` its projected goal-frame form); ``notes`` say why it is planned."""
        tr = self._choose(q2, w, phi, v, notes, k2)
        tr.start_time, tr.last_q2 = t, q2
        return tr

    def over(self, tr: Transition, t: float, q1: float, q2: float, v1: float, w: float,
             k2: float) -> str:
        """Why the coast or spin-down ``tr`` is over at ``t`` (s) and state ``(q, q')``
        (m, rad, m/s, rad/s), or "" while it goes on (called every tick)."""
        man = tr.maneuver
        if man is _COAST_REGION:
            tr.progress += self.sigma * wrap_angle(q2 - tr.last_q2)
            tr.last_q2 = q2
            # Re-plan as well when friction has slowed q2 by 30 %: it may never arrive.
            if (tr.progress >= tr.distance or self.sigma * w <= 0.0
                    or self.sigma * w < 0.7 * tr.start_speed
                    or (t - tr.start_time > self.coast_time_max
                        and not self.final_leg(self.goal.frame(q2, w)[0]))):
                return "end of coast"
        elif man is _COAST_WINDOW:
            phi, v = self.goal.frame(q2, w)
            target = self.desired_velocity(phi, v)
            tg0 = tr.target
            if ((tr.need != 0.0 and -tr.need * math.sin(2.0 * phi) >= self.pulse_window)
                    or abs(target - tg0) > 0.1 * abs(tg0)
                    or t - tr.start_time > self.coast_time_max):
                return "end of coast"
        elif man is _SPIN:
            p2, pw = self.goal.projected(q1, q2, v1, w, k2)
            if (abs(pw) <= tr.spin_exit or pw * tr.spin_sign <= 0.0
                    or abs(q1 - self.q1d) > self.excursion_limit
                    or t - tr.start_time > self.coast_time_max):
                return "end of spin-down"
        return ""

    def _choose(self, q2, w, phi, v, notes, k2) -> Transition:
        # a) Heading for the region at an admissible speed: coast (the paper's transition).
        #    On the final leg coasting is the only way in, however long it takes.
        if v > 0.0 and (not self.reverse_route or self.final_leg(phi)):
            dist = (self.entry - phi) % _TWO_PI
            if self.speed_min <= v <= self.speed_max and (
                    dist / v <= self.coast_time_max or self.final_leg(phi)):
                note = "; ".join(n for n in notes + [f"coasting {dist:.3g} rad into the "
                                                     f"contraction region"] if n)
                return Transition(Maneuver.COAST_REGION, note, distance=dist, start_speed=v)
        target = self.desired_velocity(phi, v)
        dv = target - v
        need = 1.0 if dv > 0.0 else -1.0
        if v * target > 0.0 and abs(dv) < 0.1 * abs(target):
            # Already at the wanted velocity: coast on until it changes.
            return Transition(Maneuver.COAST_WINDOW, "; ".join(
                notes + [f"coasting at the wanted passive velocity "
                         f"{self.sigma * target:.3g} rad/s"]), need=0.0, target=target)
        # b) Spinning fast: brake with q1' synchronised to cos q2 (pulses are too short).
        if abs(v) >= self.spin_speed and need * v < 0.0:
            spin_exit = max(abs(target) if v * target > 0.0 else 0.0, 0.5 * self.spin_speed)
            return Transition(Maneuver.SPIN, "; ".join(
                notes + [f"spin-down: q1' = kappa cos q2 until |q2'| < {spin_exit:.3g} "
                         f"rad/s"]), spin_sign=1.0 if w > 0.0 else -1.0, spin_exit=spin_exit)
        # c) Change the speed with a pulse, here or further on.
        if -need * math.sin(2.0 * phi) >= self.pulse_window:
            return self._pulse(q2, w, phi, v, dv, notes, k2)
        dist = self.distance_to_window(phi, v, need)
        if v != 0.0 and dist / abs(v) <= self.coast_time_max:
            return Transition(Maneuver.COAST_WINDOW, "; ".join(notes + [
                f"coasting {dist:.3g} rad to where a pulse can "
                f"{'raise' if need > 0 else 'lower'} the passive velocity"]),
                need=need, target=target)
        # d) Too slow to get anywhere: pulse in whichever direction is available here.
        if abs(math.sin(q2)) < 1e-6 and abs(w) < 1e-6:
            return Transition(Maneuver.WAIT, "; ".join(notes + [
                "uncontrollable: the passive joint at rest on the prism axis (sin q2 = 0) is "
                "an equilibrium for every input; holding q1"]))
        s2 = math.sin(2.0 * phi)
        if abs(s2) < 1e-3:
            avail = need         # on q2 = pi/2 + k pi: higher orders act either way
        else:
            avail = -1.0 if s2 > 0.0 else 1.0
        notes.append("passive joint (nearly) at rest: pulse to give it velocity")
        return self._pulse(q2, w, phi, v, avail * abs(target) - v, notes, k2)

    def _pulse(self, q2, w, phi, v, dv, notes, k2) -> Transition:
        """A command (20) sized for a goal-frame passive velocity change ``dv``:
        ``dv = -beta A^2 S / (k2^2 T)``, S the path-weighted sin 2phi."""
        T = self.pulse_period
        if abs(w) > 1e-9:
            T = min(T, 0.3 / abs(w))
        T = max(T, self.period_min)
        s2 = sc.path_weighted_sin2(phi, v, T)
        cap = self.contraction.amplitude_cap(T)
        extra = []
        if abs(s2) > 1e-3 and s2 * dv < 0.0:
            A_abs = k2 * math.sqrt(T * abs(dv) / (sc.BETA * abs(s2)))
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
        plan = CommandPlan(T, A, s2, [n for n in notes + extra if n])
        note = "; ".join(n for n in notes + extra + [
            f"pulse: A = {A:.3g} m over {T:.3g} s for a q2' change of "
            f"{self.sigma * dv:.3g} rad/s"] if n)
        return Transition(Maneuver.PULSE, note, pulse=plan)

    def spin_down(self, q1: float, q2: float, v1: float, w: float):
        """The spin-down tick: ``(a, q1' reference)`` (m/s^2, m/s).

        q1' -> kappa cos q2 makes the projected q2' obey ``d/dt w~ = -cos(q2) q2' q1'/k2
        = -kappa cos^2(q2) q2'/k2`` (braking either way), with ``|q1 - q1d| <~
        kappa/|q2'|`` and ``|a| <~ kappa |q2'|``. A slow position loop (0.5 1/s) keeps q1
        around q1d.
        """
        aw = abs(w) if abs(w) > 1e-3 else 1e-3
        kappa = min(0.4 * self.acceleration_limit / aw, 0.25 * self.excursion_limit * aw)
        c, s_ = math.cos(q2), math.sin(q2)
        a = -kappa * s_ * w - 0.5 * v1 + self.kd * (kappa * c + 0.5 * (self.q1d - q1) - v1)
        amax = self.acceleration_limit
        if a > amax:
            a = amax
        elif a < -amax:
            a = -amax
        return a, kappa * c
