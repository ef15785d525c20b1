"""The controller's tick logic: fixed rate, law switching, output guard (no rclpy).

:class:`ControllerCore` is what ``controller_node`` calls for every
``/joint_states`` message. It answers every state with a command (so that a
lockstep simulator always gets one), but evaluates the law only at its fixed
rate in sim time: between two ticks the last effort is held and re-sent with
the new stamp. A state that repeats the previous stamp (the simulator
re-publishing while it waits) gets the same command again, and the law is not
run twice for one instant.

Every effort that leaves the core is finite and within the limits of the
robot as the active law treats it (zero on passive and failed joints); a law
that returns something else is replaced by the brake for that tick, with a
note saying why. On a derated joint (an actuator that delivers a fraction f of
what it is sent, ``LawRequest.derated_joints``) the law plans within
``f * limit`` and the core sends ``output / f``, within the actuator's own
limit, so that the delivered effort is the one the law asked for.

A new law is built when the first state after its request arrives. Building
takes from microseconds (hold) to ~0.1 s (a DFL plan searched from a moving
state). With ``build_in_background`` (realtime) it is built on a worker
thread while the running law keeps answering every state, already within the
limits of the robot the new law is for (zero on newly failed joints), so that a
realtime simulator does not brake for want of commands; without it (lockstep,
offline) the switch happens at a state that does not depend on machine speed.
"""

from __future__ import annotations

import threading
import time as _time
from dataclasses import dataclass, replace
from typing import Callable

import math

import numpy as np

from uam_control.laws.safe.safe_laws import BrakeLaw
from uam_control.laws.control_law import ControlLaw, ControlOutput
from uam_control.laws.law_request import LawRequest, delivered_gain, validate_request
from uam_control.estimation.model_calibration import ModelCalibration
from uam_control.estimation.position_filter import PositionFilter
from uam_common.robot_spec import RobotSpec

#: Laws rebuilt (re-planned from the moving state) when the model calibration has moved
#: since they were built: a DFL plan is the model's, and one made with masses 10 % off
#: leaves the plant within a second (docs/laws.md).
REBUILT_ON_CALIBRATION = ("dfl_tracking",)

LawFactory = Callable[[RobotSpec, RobotSpec, LawRequest, float, np.ndarray, np.ndarray],
                      ControlLaw]


@dataclass
class Tick:
    """The answer to one state.

    Attributes
    ----------
    stamp : float
        Sim time of the state answered, s (the command carries it).
    effort : ndarray, shape (n,)
        N or N m, robot order, as sent: the law's output within the limits of the
        robot as it treats it, divided by the delivered fraction on derated joints.
    output : ControlOutput
        The law's output of the last evaluation (held between ticks).
    evaluated : bool
        The law ran for this state (False: held or repeated).
    compute_time : float
        Wall time of the law evaluation, s (0 when not evaluated).
    saturated : bool
        An effort was clipped this tick.
    """

    stamp: float
    effort: np.ndarray
    output: ControlOutput
    evaluated: bool
    compute_time: float
    saturated: bool


class ControllerCore:
    """Fixed-rate evaluation of the active law for one robot.

    Parameters
    ----------
    robot : RobotSpec
        The robot as built (its own actuation).
    control_rate : float
        Law evaluations per second of sim time, Hz.
    factory : callable
        ``factory(robot, effective_robot, request, time, q, qdot) -> ControlLaw``.
    brake_damping : float
        Damping of the fallback brake, N s/m or N m s/rad.
    clock : callable
        Wall clock for compute times (``time.perf_counter``).
    position_filter_bandwidth : float
        rad/s of the complementary filter the laws see positions through
        (:mod:`uam_control.estimation.position_filter`); 0: raw measurements.
    build_in_background : bool
        Build requested laws on a worker thread (see the module docstring).
    calibration : ModelCalibration or None
        Fed with every state and the effort held before it; every law is built with
        the robot's masses and inertias as it estimates them (None: as believed).
    """

    def __init__(self, robot: RobotSpec, control_rate: float, factory: LawFactory,
                 brake_damping: float = 20.0, clock: Callable[[], float] = _time.perf_counter,
                 position_filter_bandwidth: float = 0.0, build_in_background: bool = False,
                 calibration: ModelCalibration | None = None):
        self.robot = robot
        self.period = 1.0 / float(control_rate)
        self.factory = factory
        self.brake_damping = float(brake_damping)
        self.clock = clock
        self.position_filter = PositionFilter(position_filter_bandwidth)
        self.effective = robot
        self.gain = np.ones(robot.n)   # delivered / sent effort per joint (derating)
        self.request = LawRequest("idle")
        self.law: ControlLaw | None = None
        self._pending: LawRequest | None = None
        self.build_in_background = bool(build_in_background)
        self._build = None  # (request, effective, thread, result box, start stamp, gain)
        self._next_tick = -np.inf
        self._anchor = 0.0
        self._last: Tick | None = None
        self.ticks = 0
        self.missed_deadlines = 0
        self.compute_time_max = 0.0
        self.last_note = ""
        self.switch_log: list[tuple[float, str, str]] = []  # (time, law, note)
        #: Why the hold in force replaced a request that could not be built ("" if none).
        self.fallback_note = ""
        self.calibration = calibration
        #: Joints whose delivered effort equals what is sent (not failed, not derated).
        self._known = np.ones(robot.n, dtype=bool)
        self._law_scales = (1.0, 1.0)   # (mass, inertia) factors the law in force was built with
        self._build_scales = (1.0, 1.0)
        self._replan_scales = None      # the factors a re-plan of the law in force was asked with
        self._rows_checked = 0
        #: Efforts of a law that is not re-planned are multiplied by this: the calibrated
        #: common factor over the one the law was built with (1: none).
        self.effort_scale = 1.0

    # ------------------------------------------------------------ requests
    def request_law(self, request: LawRequest) -> RobotSpec:
        """Validate a request now and apply it at the next state.

        Raises
        ------
        LawError
            Naming the field; the running law is unchanged.
        """
        effective = validate_request(self.robot, request)
        known = self._known_joints(request)
        failed = np.flatnonzero(self._known & ~known)
        if self.calibration is not None and failed.size:
            # An actuator was found failed: its rows of the last moments may hold the fault.
            self.calibration.discard_recent(failed)
        self._known &= known
        self._pending = request
        self._pending_robot = (effective, delivered_gain(self.robot, request))
        self.fallback_note = ""
        return effective

    def _known_joints(self, request: LawRequest) -> np.ndarray:
        names = set(request.passive_joints) | set(request.derated_joints)
        return np.array([n not in names for n in self.robot.joint_names])

    def _law_robot(self) -> tuple[RobotSpec, str, tuple]:
        """The robot the laws are built for (calibrated masses and inertias), a note, and
        the (mass, inertia) factors applied."""
        if self.calibration is None:
            return self.robot, "", (1.0, 1.0)
        estimate = self.calibration.estimate()
        if estimate is None or not estimate.applied:
            return self.robot, "", (1.0, 1.0)
        return (self.calibration.calibrated(self.robot), estimate.describe(),
                (estimate.mass, estimate.inertia))

    def _follow_calibration(self, output: ControlOutput) -> None:
        """Bring the law in force up to a model calibration that moved since it was built.

        A DFL law (:data:`REBUILT_ON_CALIBRATION`, its plan is the model's) is asked for
        again, planned from the state then, when the estimate moved by more than its
        errors. Any other law keeps running, its efforts multiplied by the ratio of the
        common factors: every closed form is homogeneous of degree one in the masses and
        inertias, so the effort a law computes with a model off by a common factor is off
        by that factor (exact but for the friction compensation, which does not scale).
        """
        if self.calibration is None or self.calibration.rows == self._rows_checked:
            return
        self._rows_checked = self.calibration.rows
        estimate = self.calibration.estimate()
        if estimate is None or not estimate.applied:
            return
        built_mass, built_inertia = self._law_scales
        if self.request.law not in REBUILT_ON_CALIBRATION:
            if estimate.common and built_mass == built_inertia:
                self.effort_scale = estimate.mass / built_mass
            return
        if output.phase != "tracking" or self._pending is not None or self._build is not None:
            return
        # (against the last re-plan asked for, if it was refused: not again for nothing)
        ref_mass, ref_inertia = self._replan_scales or self._law_scales
        moved = max(abs(estimate.mass - ref_mass), abs(estimate.inertia - ref_inertia))
        if moved > max(self.calibration.settings.deadband,
                       3.0 * max(estimate.mass_std, estimate.inertia_std)):
            self._pending = self.request
            self._pending_robot = (self.effective, self.gain)
            self._replan_scales = (estimate.mass, estimate.inertia)

    @property
    def law_name(self) -> str:
        return self.request.law

    def _switch(self, request: LawRequest, t: float, q, qdot) -> None:
        effective = validate_request(self.robot, request)
        robot, calibration_note, scales = self._law_robot()
        law = self.factory(robot, validate_request(robot, request), request, t, q, qdot)
        self.request, self.effective, self.law = request, effective, law
        self._law_scales, self._replan_scales = scales, None
        self.effort_scale = 1.0
        self._known = self._known_joints(request)
        self.gain = delivered_gain(self.robot, request)
        self._next_tick = -np.inf  # evaluate the new law at once
        self.switch_log.append((t, request.law, calibration_note))

    def _refused(self, request: LawRequest, error, stamp: float, state) -> None:
        """A request could not be built. If it was a new one (another sequence than the
        law in force: the supervisor's command for a goal) or for another robot than the
        law in force treats (actuators lost, idled or derated), a hold of the robot as
        requested takes over, under the request's sequence, so that the supervisor sees
        its command answered with a hold (and the note) and ends the goal saying why. A
        rebuild of the law in force (a re-plan after the calibration moved) that fails
        leaves that law running."""
        self.last_note = (f"request {request.law} (#{request.sequence}) refused: "
                          f"{type(error).__name__}: {error}")
        self.switch_log.append((stamp, request.law, self.last_note))
        in_force = self.request
        robot_changed = (set(request.passive_joints) != set(in_force.passive_joints) or
                         tuple(request.derated_joints) != tuple(in_force.derated_joints) or
                         tuple(request.delivered_fractions) != tuple(in_force.delivered_fractions))
        rebuild = request.sequence == in_force.sequence
        if (rebuild and not robot_changed) or request.law in ("hold", "brake", "idle"):
            return
        hold = replace(request, law="hold", goal=(), duration=0.0, compensator_start=(),
                       compensator_end=(), plan_start=())
        try:
            self._switch(hold, stamp, *state)
            self.last_note += "; holding the robot as requested"
        except Exception as hold_error:  # noqa: BLE001 - then the brake, which needs no model
            self._switch(replace(hold, law="brake"), stamp, *state)
            self.last_note += f"; hold refused too ({hold_error}): braking the robot as requested"
        self.fallback_note = self.last_note

    def _start_build(self, request: LawRequest, t: float, q, qdot) -> None:
        effective = validate_request(self.robot, request)
        robot, _note, self._build_scales = self._law_robot()
        law_effective = validate_request(robot, request)
        box: dict = {}
        q, qdot = np.array(q, dtype=float), np.array(qdot, dtype=float)

        def work():
            try:
                box["law"] = self.factory(robot, law_effective, request, t, q, qdot)
            except Exception as error:  # noqa: BLE001 - reported by the loop
                box["error"] = error

        thread = threading.Thread(target=work, name=f"build {request.law}", daemon=True)
        self._build = (request, effective, thread, box, t, delivered_gain(self.robot, request))
        thread.start()

    def _finish_build(self, stamp: float) -> None:
        request, effective, thread, box, started, gain = self._build
        if thread.is_alive():
            return
        self._build = None
        if "law" in box:
            self.request, self.effective, self.law = request, effective, box["law"]
            self.gain = gain
            self._law_scales, self._replan_scales = self._build_scales, None
            self.effort_scale = 1.0
            self._known = self._known_joints(request)
            self._next_tick = -np.inf
            self.switch_log.append((stamp, request.law, ""))
            self.last_note = (f"switched to {request.law} (built in the background over "
                              f"{stamp - started:.3f} s of sim time)")
        else:
            self._refused(request, box.get("error"), stamp, self._state)

    @property
    def building(self) -> str:
        """Name of the law being built in the background ("" when none; a finished
        build is taken over at the next state)."""
        if self._build is None or not self._build[2].is_alive():
            return ""
        return self._build[0].law

    # ------------------------------------------------------------ ticks
    def on_state(self, stamp: float, q: np.ndarray, qdot: np.ndarray) -> Tick:
        """Answer the state measured at ``stamp`` (s).

        Raises nothing: a pending request that cannot be built is dropped with
        a note, and the previous law stays in force.
        """
        if self._last is not None and stamp == self._last.stamp:
            return self._last
        if self.calibration is not None:
            held = self._last.effort if self._last is not None else np.zeros(self.robot.n)
            self.calibration.update(stamp, q, qdot, held, self._known)
        q = self.position_filter(stamp, q, qdot)
        self._state = (q, qdot)
        if self._build is not None:
            self._finish_build(stamp)
        if self._pending is not None and self.build_in_background:
            if self.law is None:
                self._switch(LawRequest("idle"), stamp, q, qdot)
            if self._build is None:  # (else the newest request waits for the running build)
                request, self._pending = self._pending, None
                try:
                    self._start_build(request, stamp, q, qdot)
                except Exception as error:  # noqa: BLE001 - a bad request must not stop the loop
                    self._refused(request, error, stamp, (q, qdot))
        if self._pending is not None and not self.build_in_background:
            request, self._pending = self._pending, None
            try:
                self._switch(request, stamp, q, qdot)
                note = self.switch_log[-1][2]
                self.last_note = f"switched to {request.law}" + (f"; {note}" if note else "")
            except Exception as error:  # noqa: BLE001 - a bad request must not stop the loop
                self._refused(request, error, stamp, (q, qdot))
        if self.law is None:
            self._switch(LawRequest("idle"), stamp, q, qdot)
        if stamp + 1e-9 < self._next_tick and self._last is not None:
            held = Tick(stamp, self._last.effort, self._last.output, False, 0.0,
                        self._last.saturated)
            self._last = held
            return held
        # Ticks are anchored at the law's start, t0 + k * period; a state that comes
        # after one or more whole scheduled ticks went by counts them as missed.
        if np.isfinite(self._next_tick):
            self.missed_deadlines += int((stamp - self._next_tick) / self.period + 1e-6)
        else:
            self._anchor = stamp
        k = int((stamp - self._anchor) / self.period + 1e-6) + 1
        self._next_tick = self._anchor + k * self.period
        started = self.clock()
        try:
            output = self.law.update(stamp, q, qdot)
            effort = np.asarray(output.effort, dtype=float)
            if effort.shape != (self.robot.n,) or not math.isfinite(effort.sum()):
                raise ValueError(f"law {self.request.law} returned a bad effort {effort!r}")
            if self.effort_scale != 1.0:
                effort = effort * self.effort_scale
        except Exception as error:  # noqa: BLE001 - the robot must get a safe command
            output = BrakeLaw(self.effective.actuated, self.brake_damping,
                              self.effective.effort_limit).update(stamp, q, qdot)
            output.note = f"law failed ({error}); braking this tick"
            effort = output.effort
        compute = self.clock() - started
        limit, gain = self.effective.effort_limit, self.gain
        if self._build is not None:
            # The law being built is for this robot: no effort on joints it has lost, and
            # its derating is the newest estimate of what the actuators deliver.
            limit = np.minimum(limit, self._build[1].effort_limit)
            gain = self._build[5]
        if self._pending is not None:
            # ... and so is a newer request still waiting for that build to end.
            limit = np.minimum(limit, self._pending_robot[0].effort_limit)
            gain = self._pending_robot[1]
        clipped = np.minimum(np.maximum(effort, -limit), limit)
        saturated = bool((clipped != effort).any())
        if (gain != 1.0).any():
            # The actuator delivers gain * sent: send what makes the delivery the law's.
            actuator = self.robot.effort_limit
            clipped = np.minimum(np.maximum(clipped / gain, -actuator), actuator)
        self.ticks += 1
        self.compute_time_max = max(self.compute_time_max, compute)
        if compute > self.period:
            self.missed_deadlines += 1
        tick = Tick(stamp, clipped, output, True, compute, saturated)
        self._last = tick
        self._follow_calibration(output)
        return tick
