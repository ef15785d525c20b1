"""The supervisor's phase state machine (no rclpy; time is passed in).

Phases (``uam_msgs/msg/SupervisorState.PHASE_*``)::

    idle --goal--> alignment -> transition -> contraction <-> realignment   (steering)
                   tracking                                                (CT, DFL)
         ... --goal reached--> done --> hold (holding the goal; the next goal may start)
    idle --goal--> swingup -> catch -> balance (gravity arms) --goal reached--> done
         --> balance (the law keeps balancing)
         ... --cancel / timeout / no law--> hold
         any --actuator fault--> fault --> (the law for the robot as it is) ...
         any --states or controller lost--> fault (goal aborted; safe state)
         any --state set by /sim/reset--> hold (goal aborted)
         fault --faults cleared--> hold or idle (the nominal robot again)

The machine decides and returns :class:`Action` objects; the node carries them
out (sends ``/controller/command``, finishes the action goal, publishes). Law
phases are mirrored from ``/controller/status``: the steering law sequences
its own alignment/transition/contraction (it must, to be deterministic in
lockstep), and the supervisor follows, reports, and decides when the goal is
met, failed, or must change law.

After a fault the robot is what :mod:`~uam_control.supervisor.actuator_health` makes
of the reports (lost and stuck joints passive, derated ones with a reduced limit), and
the law is :func:`~uam_control.supervisor.law_selection.choose_law`'s for it: spare
working actuators are idled into a designed pattern, a stuck joint whose effort
nothing balances leaves no goal to reach (the robot is held).
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from uam_control.laws.law_request import LawRequest
from uam_control.laws.registry import MOVING_START_STRETCH
from uam_control.supervisor.actuator_health import (OK, effective_from_health,
                                                    health_from_report)
from uam_control.supervisor.goal_settings import GoalSettings, RegulateSettings
from uam_control.supervisor.law_selection import LawChoice, choose_law, describe, \
    unbalanced_stuck
from uam_common.robot_spec import RobotSpec

__all__ = ["Phase", "Goal", "Action", "Errors", "PhaseMachine", "position_error",
           "goal_reached_message"]


class Phase(enum.StrEnum):
    """A supervisor phase; the value is what ``/supervisor/state.phase`` carries
    (``uam_msgs/msg/SupervisorState.PHASE_*``), and a member equals that string."""

    IDLE = "idle"
    ALIGNMENT = "alignment"
    TRANSITION = "transition"
    CONTRACTION = "contraction"
    REALIGNMENT = "realignment"
    TRACKING = "tracking"
    SWINGUP = "swingup"
    CATCH = "catch"
    BALANCE = "balance"
    HOLD = "hold"
    DONE = "done"
    FAULT = "fault"


#: Phases in which a law has stopped for good (it brakes until it is replaced).
GAVE_UP = frozenset({"singular_hold", "tracking_lost"})

#: ``ControllerStatus.phase`` values that map one to one onto supervisor phases.
_MIRRORED = {"alignment": Phase.ALIGNMENT, "transition": Phase.TRANSITION,
             "contraction": Phase.CONTRACTION, "realignment": Phase.REALIGNMENT,
             "tracking": Phase.TRACKING, "regulation": Phase.TRACKING,
             "open_loop": Phase.TRACKING, "swingup": Phase.SWINGUP, "catch": Phase.CATCH,
             "balance": Phase.BALANCE}


@dataclass(frozen=True)
class Goal:
    """An accepted goal.

    Attributes
    ----------
    kind : {"regulate", "track"}
    position : tuple of float
        Robot order, m or rad.
    position_tolerance, velocity_tolerance : float
        Per joint, m or rad and m/s or rad/s.
    timeout : float
        s of sim time from acceptance.
    duration : float
        T of a planned motion, s: a track goal's (the fastest that fits for a goal sent
        with 0), or for a DFL regulate goal the motion time its trial plan found (0 for
        the other laws).
    compensator_start, compensator_end : tuple
        DFL end values or empty.
    open_loop : bool
    accepted_at : float
        Sim time of acceptance, s.
    plan_start : tuple
        Rest configuration the first plan starts from (empty: measured).
    """

    kind: str
    position: tuple
    position_tolerance: float
    velocity_tolerance: float
    timeout: float
    duration: float = 0.0
    compensator_start: tuple = ()
    compensator_end: tuple = ()
    open_loop: bool = False
    accepted_at: float = 0.0
    plan_start: tuple = ()


@dataclass
class Action:
    """Something for the node to do.

    kind is one of ``"command"`` (send ``request`` to the controller),
    ``"finish"`` (end the active goal with ``success`` and ``message``),
    ``"log"`` (say ``message`` at ``level``).
    """

    kind: str
    request: LawRequest | None = None
    success: bool = False
    message: str = ""
    level: str = "info"


@dataclass
class Errors:
    position: np.ndarray
    velocity: np.ndarray

    @property
    def norm(self) -> float:
        return float(math.sqrt(float(self.position @ self.position) +
                               float(self.velocity @ self.velocity)))


@functools.lru_cache(maxsize=64)
def _hinges(joint_types: tuple) -> np.ndarray:
    return np.array([i for i, kind in enumerate(joint_types) if kind == "hinge"], dtype=int)


def position_error(robot: RobotSpec, goal, q) -> np.ndarray:
    """goal - q, with hinge errors wrapped to [-pi, pi)."""
    e = np.asarray(goal, dtype=float) - np.asarray(q, dtype=float)
    hinges = _hinges(tuple(robot.joint_types))
    if hinges.size:
        e[hinges] = (e[hinges] + math.pi) % (2.0 * math.pi) - math.pi
    return e


def goal_reached_message(t: float, position_error_max: float, velocity_max: float) -> str:
    """The message of a goal reached at sim time ``t`` (s) with the largest position error
    (m or rad) and speed (m/s or rad/s) then."""
    return (f"goal reached at t = {t:.3f} s: |e| = {position_error_max:.2e}, "
            f"|v| = {velocity_max:.2e}")


@dataclass
class PhaseMachine:
    """Supervisor phases for one robot.

    Parameters
    ----------
    robot : RobotSpec
        The robot as built.
    goal_settings : GoalSettings
        When a goal counts as reached (``settle_time``, ``long_settle_time``).
    regulate : RegulateSettings
        Motion times of a regulate goal's planned motion.
    """

    robot: RobotSpec
    goal_settings: GoalSettings = field(default_factory=GoalSettings)
    regulate: RegulateSettings = field(default_factory=RegulateSettings)
    phase: Phase = Phase.IDLE
    goal: Goal | None = None
    failed: list = field(default_factory=list)       # joints with a fault, in report order
    health: dict = field(default_factory=dict)       # joint name -> ActuatorHealth
    active_law: str = "idle"
    iteration: int = 0
    sequence: int = 0
    message: str = ""
    errors: Errors | None = None
    _within_since: float | None = None
    _law_done: bool = False
    _corrections: int = 0               # DFL correction motions of the goal so far
    _off_since: float | None = None     # the law done, the robot out of tolerance since
    _law_started: float = 0.0
    _last_time: float = 0.0
    _in_force: LawRequest | None = None

    # ------------------------------------------------------------ queries
    @property
    def effective(self) -> RobotSpec:
        """The robot as it is after the isolated faults: lost and stuck joints passive,
        derated joints actuated with limit ``fraction * effort_limit``."""
        return effective_from_health(self.robot, self.health)

    @property
    def stuck(self) -> dict:
        """Stuck joints -> the constant effort they deliver, N or N m."""
        return {n: h.stuck_effort for n, h in self.health.items() if h.state == "stuck"}

    @property
    def passive_joints(self) -> list:
        """The joints the law in force treats as passive (idled ones included)."""
        if self._in_force is not None:
            return list(self._in_force.passive_joints)
        return [n for n, a in zip(self.robot.joint_names, self.effective.actuated) if not a]

    def choose(self, goal_kind: str) -> LawChoice:
        """The law for a ``goal_kind`` goal on the robot as it is."""
        return choose_law(goal_kind, self.effective, self.stuck)

    def _actuation(self, idled=()) -> tuple[tuple, tuple, tuple]:
        """``(passive_joints, derated_joints, delivered_fractions)`` of a request."""
        effective = self.effective
        passive = tuple(n for n, a in zip(self.robot.joint_names, effective.actuated)
                        if not a or n in idled)
        derated = [(n, h.fraction) for n, h in self.health.items()
                   if h.state == "derated" and n not in passive]
        return passive, tuple(n for n, _ in derated), tuple(f for _, f in derated)

    def _goal_law(self, law: str) -> str:
        g = self.goal
        return "dfl_open_loop" if law == "dfl_tracking" and g is not None and g.open_loop else law

    def _request(self, law: str, t: float, idled=()) -> LawRequest:
        self.sequence += 1
        g = self.goal
        duration = 0.0
        goal = ()
        xi0 = xi1 = ()
        if g is not None and law not in ("hold", "brake", "idle"):
            goal = g.position
            xi0, xi1 = g.compensator_start, g.compensator_end
            if g.kind == "track":
                duration = g.duration
            elif law.startswith("dfl"):
                # (the goal's trial plan's: the default, or the shortest that fits)
                duration = g.duration or self.regulate.regulate_dfl_duration
            else:
                duration = self.regulate.regulate_duration
            if g.kind == "track" and law in ("dfl_tracking", "dfl_open_loop"):
                # After a switch, the rest of the motion gets the time that is left
                # (at least 2 s: a plan needs room).
                duration = max(g.duration - (t - g.accepted_at), 2.0)
        if g is not None and law.startswith("dfl") and t > g.accepted_at + 1e-9:
            # From the moving state of a switch the controller may stretch the motion
            # (MOVING_START_STRETCH): the goal is given that long, and the settling after.
            needed = (t - g.accepted_at) + max(MOVING_START_STRETCH) * duration + \
                self.goal_settings.long_settle_time + 5.0
            if g.timeout < needed:
                self.goal = g = replace(g, timeout=needed)
        law = self._goal_law(law)
        # Only the goal's first plan may start from a given configuration; a plan made
        # after a switch starts where the robot is.
        plan_start = g.plan_start if (g is not None and t <= g.accepted_at + 1e-9) else ()
        self.active_law = law
        self._law_started = t
        passive, derated, fractions = self._actuation(idled)
        self._in_force = LawRequest(law, tuple(goal), float(duration), tuple(xi0), tuple(xi1),
                                    passive, self.sequence, tuple(plan_start), derated,
                                    fractions)
        return self._in_force

    # ------------------------------------------------------------ events
    def start_goal(self, goal: Goal, t: float) -> list[Action]:
        """Accept ``goal`` (already validated) at sim time ``t``."""
        choice = self.choose(goal.kind)
        law = choice.law
        if law is None:
            return [Action("finish", success=False, message=choice.reason)]
        self.goal = goal
        self.iteration = 0
        self._within_since = None
        self._corrections = 0
        self._off_since = None
        self.phase = {"iterative_steering": Phase.ALIGNMENT,
                      "elbow_steering": Phase.ALIGNMENT,
                      "swingup": Phase.SWINGUP}.get(law, Phase.TRACKING)
        self._law_done = False
        self.message = f"{goal.kind} goal accepted: {law}" + (
            f" ({choice.reason})" if choice.idled else "")
        return [Action("command", request=self._request(law, t, choice.idled)),
                Action("log", message=self.message)]

    def cancel(self, t: float, why: str = "goal canceled") -> list[Action]:
        """Cancel the goal: hold the actuated joints where they are."""
        actions = [Action("command", request=self._request("hold", t))]
        if self.goal is not None:
            actions.append(Action("finish", success=False, message=why))
        self.goal = None
        self.phase = Phase.HOLD
        self.message = why
        return actions

    def on_controller_status(self, law: str, phase: str, iteration: int,
                             goal_reached: bool, t: float, sequence: int | None = None,
                             note: str = "") -> list[Action]:
        """Mirror the law's phase while a goal runs; returns what to do.

        ``sequence`` (the command in force) answered with a ``hold`` that was not asked
        for means the controller could not build the law for the robot as it is (e.g. no
        plan from the moving state after a fault) and holds instead: the goal ends,
        saying so (``note``: the controller's reason, when known).
        """
        if (self.goal is not None and sequence is not None and sequence == self.sequence
                and law == "hold" and self.active_law not in ("hold", "brake", "idle")):
            refused = self.active_law
            self.active_law = "hold"
            why = f": {note}" if note else ""
            actions = self.cancel(t, f"the controller could not run {refused} for the "
                                     f"{self._described()} robot{why}; holding")
            if self.failed:
                self.phase = Phase.FAULT
            return actions + [Action("log", message=self.message, level="error")]
        if (self.goal is None and law == "swingup" == self.active_law
                and self.phase in (Phase.SWINGUP, Phase.CATCH, Phase.BALANCE)):
            # After its goal a gravity arm's law keeps balancing, and swings up again
            # when pushed out: the phase still says which.
            self.phase = _MIRRORED.get(phase, self.phase)
            return []
        # Until the controller reports the law the supervisor asked for, its phases belong
        # to the previous law (the switch after a fault takes a few ticks to land).
        if self.goal is None or law != self.active_law or self.phase == Phase.DONE:
            return []
        if sequence is not None and sequence != self.sequence:
            return []   # ... and so do those of a request of the same law it replaced
        self.iteration = int(iteration)
        self._law_done = bool(goal_reached)
        if phase in GAVE_UP:
            # The law stopped for good (DFL singular, or lost its plan) and brakes: waiting
            # for the goal's timeout would only hide why.
            gave_up = self.active_law
            actions = self.cancel(t, f"{gave_up} gave up ({phase})"
                                     f"{': ' + note if note else ''}; holding")
            return actions + [Action("log", message=self.message, level="error")]
        mirrored = _MIRRORED.get(phase)
        if mirrored is not None:
            self.phase = mirrored
        return []

    def on_state(self, t: float, q, qdot) -> list[Action]:
        """Check the goal against the measured state; returns what to do."""
        self._last_time = t
        if self.goal is None:
            self.errors = None
            return []
        g = self.goal
        e = position_error(self.robot, g.position, q)
        v = -np.asarray(qdot, dtype=float)
        self.errors = Errors(e, v)
        within = bool((np.abs(e) <= g.position_tolerance).all() and
                      (np.abs(v) <= g.velocity_tolerance).all())
        time_ok = g.kind != "track" or t >= g.accepted_at + g.duration - 1e-9
        # The law must agree that it is at its goal (a steering law passes through the
        # tolerance band in mid-iteration, with the motion still going on), unless the
        # errors stayed within the tolerance for much longer (sensor noise can keep a law
        # from calling itself done at its own, tighter, tolerance).
        if within and time_ok:
            if self._within_since is None:
                self._within_since = t
            settle = (self.goal_settings.settle_time if self._law_done
                      else self.goal_settings.long_settle_time)
            if t - self._within_since >= settle - 1e-9:
                self.phase = Phase.DONE
                self.message = goal_reached_message(t, np.max(np.abs(e)), np.max(np.abs(v)))
                self.goal = None
                return [Action("finish", success=True, message=self.message)]
        else:
            self._within_since = None
        correction = self._correction(t, within)
        if correction:
            return correction
        if t - g.accepted_at > g.timeout:
            why = (f"timeout: goal not reached within {g.timeout:.1f} s (max |e| "
                   f"{np.max(np.abs(e)):.2e})")
            return self.cancel(t, why)
        return []

    def _correction(self, t: float, within: bool) -> list[Action]:
        """A DFL motion ended off the goal: plan the next one from the state now.

        At rest the passive links keep whatever velocity the motion left them (no
        friction, and the linearisation at rest conserves ``qdot_u - B qdot_a``), so the
        base cannot remove a residual drift by holding: only another motion can.
        """
        r = self.regulate
        if (self.goal.kind != "regulate" or self.active_law != "dfl_tracking"
                or not self._law_done or within):
            self._off_since = None
            return []
        if self._off_since is None:
            self._off_since = t
        if (t - self._off_since < r.regulate_dfl_correction_wait - 1e-9
                or self._corrections >= r.regulate_dfl_corrections):
            return []
        choice = self.choose("regulate")
        if choice.law != "dfl_tracking":
            return []
        self._corrections += 1
        self._off_since = None
        self._law_done = False
        e = self.errors
        self.message = (f"DFL motion ended off the goal (max |e| {np.max(np.abs(e.position)):.2e}, "
                        f"|v| {np.max(np.abs(e.velocity)):.2e}): correction "
                        f"{self._corrections} of {r.regulate_dfl_corrections}, planned from here")
        return [Action("command", request=self._request("dfl_tracking", t, choice.idled)),
                Action("log", message=self.message)]

    def after_done(self) -> None:
        """The node calls this once it has reported ``done``: the robot holds the goal."""
        if self.phase == Phase.DONE:
            # (a gravity arm's law keeps balancing: the upright has no other hold)
            self.phase = Phase.BALANCE if self.active_law == "swingup" else Phase.HOLD

    def on_fault(self, reports, t: float) -> list[Action]:
        """Actuators failed: switch to the law for the robot as it now is.

        Parameters
        ----------
        reports : sequence of FaultReport
            One group isolated together (objects with ``joint_name``, ``kind``,
            ``delivered_fraction``, ``stuck_effort``); a report that says again what
            is known of its joint changes no law (a refined stuck effort is kept and
            said: it is what the robot must live with).
        t : float
            Sim time, s.
        """
        changed, refined = [], []
        for report in reports:
            name = report.joint_name
            new = health_from_report(report)
            limit = float(self.robot.effort_limit[self.robot.index(name)])
            old = self.health.get(name, OK)
            if old.same_as(new, limit):
                if new.state == "stuck" and new.stuck_effort != old.stuck_effort:
                    self.health[name] = new
                    refined.append(name)
                continue
            self.health[name] = new
            changed.append(name)
            if name not in self.failed:
                self.failed.append(name)
        why = unbalanced_stuck(self.effective, self.stuck)
        if not changed:
            if not refined:
                return []
            what = ", ".join(f"{n} {self.health[n].describe()}" for n in refined)
            self.message = f"actuator fault re-estimated ({what})" + (f": {why}" if why else "")
            return [Action("log", message=self.message, level="warn")]
        what = ", ".join(f"{n} {self.health[n].describe()}" for n in changed)
        now = f"the robot is now {self._described()}"
        self.phase = Phase.FAULT
        if self.goal is None:
            self.message = f"actuator fault ({what}): {now}; " + (f"{why}; " if why else "") \
                + "holding"
            return [Action("command", request=self._request("hold", t)),
                    Action("log", message=self.message, level="error")]
        choice = self.choose(self.goal.kind)
        if choice.law is None:
            actions = self.cancel(t, f"actuator fault ({what}): {choice.reason}; goal given "
                                     f"up, holding")
            self.phase = Phase.FAULT
            return actions + [Action("log", message=self.message, level="error")]
        idled = f" ({choice.reason})" if choice.idled else ""
        if self._unchanged(choice):
            # The law in force already treats the robot so (e.g. the joint was idled):
            # re-planning from a moving state would only disturb the motion.
            self.message = f"actuator fault ({what}): {now}; {choice.law} continues{idled}"
            return [Action("log", message=self.message, level="error")]
        self.message = f"actuator fault ({what}): {now}; switching to {choice.law}{idled}"
        request = self._request(choice.law, t, choice.idled)
        self._within_since = None
        self._law_done = False
        return [Action("command", request=request),
                Action("log", message=self.message, level="error")]

    def _described(self) -> str:
        derated = [f"{n} at {100.0 * h.fraction:.0f} %" for n, h in self.health.items()
                   if h.state == "derated"]
        return describe(self.effective) + (f" ({', '.join(derated)} of its effort)"
                                           if derated else "")

    def _unchanged(self, choice: LawChoice) -> bool:
        """The law in force is ``choice`` for the robot as it is now."""
        r = self._in_force
        if r is None or r.law != self._goal_law(choice.law):
            return False
        passive, derated, fractions = self._actuation(choice.idled)
        return (set(r.passive_joints) == set(passive) and
                dict(zip(r.derated_joints, r.delivered_fractions)) == dict(zip(derated,
                                                                               fractions)))

    def on_reset(self, t: float, why: str) -> list[Action]:
        """The robot's state was set (``/sim/reset``), not reached.

        A running goal is aborted: its plan, its errors and the law's iterations refer
        to a motion the robot is no longer on, and whoever set the state is better told
        than surprised by a law that carries on from somewhere else. The robot holds
        where it now is; with no goal, a law still in force (a hold, or the last goal's
        law holding its goal) is replaced by a hold captured at the new state, which
        would otherwise pull the robot back to where it was before the reset.
        """
        if self.goal is not None:
            actions = self.cancel(t, f"aborted: {why}; holding")
            return actions + [Action("log", message=self.message, level="warn")]
        if self.active_law in ("idle", "brake"):
            self.message = why   # nothing to re-capture, but /supervisor/state says so
            return []
        self.message = f"{why}; holding the new state"
        return [Action("command", request=self._request("hold", t)),
                Action("log", message=self.message)]

    def clear_faults(self, t: float) -> list[Action]:
        """The failed actuators were repaired: the robot is the nominal one again.

        The node calls this only with no goal running. A hold is captured again with
        every actuator (the law in force treated the failed ones as passive).
        """
        cleared, self.failed = list(self.failed), []
        self.health = {}
        said = (f"actuator faults of {cleared} cleared: the robot is {describe(self.robot)} "
                f"again" if cleared else "no actuator fault to clear")
        # (a lost stack stays lost, and its message says so: on_health keys on it)
        lost = self.phase == Phase.FAULT and self.message.startswith("lost")
        # Any law still in force (a hold, a fault-tolerant law holding its goal) treats the
        # failed joints as passive: a hold is captured again with every actuator.
        recapture = bool(cleared) and not lost and self.active_law not in ("idle", "brake")
        if self.phase == Phase.FAULT and not lost:
            self.phase = Phase.HOLD if recapture else Phase.IDLE
        if not lost:
            self.message = said
        actions = []
        if recapture:
            actions.append(Action("command", request=self._request("hold", t)))
        return actions + [Action("log", message=said, level="warn" if cleared else "info")]

    def on_health(self, states_ok: bool, controller_ok: bool, t: float) -> list[Action]:
        """Joint states or the controller are lost: abort the goal, go to the safe state."""
        if states_ok and controller_ok:
            return []
        what = "joint states" if not states_ok else "controller status"
        if self.phase == Phase.FAULT and self.goal is None and self.message.startswith("lost"):
            return []
        actions = []
        if controller_ok:
            # The controller still runs: have it brake (the simulator's watchdog covers the
            # case where the controller is gone).
            actions.append(Action("command", request=self._request("brake", t)))
        if self.goal is not None:
            actions.append(Action("finish", success=False,
                                  message=f"aborted: lost {what}; robot in safe state"))
        self.goal = None
        self.phase = Phase.FAULT
        self.message = f"lost {what}: goal aborted, robot to safe state"
        actions.append(Action("log", message=self.message, level="error"))
        return actions
