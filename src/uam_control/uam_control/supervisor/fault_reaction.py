"""What the supervisor does about actuator faults and about states set by a reset (no rclpy).

:class:`FaultReaction` owns the fault pipeline
(:class:`~uam_control.faults.fault_supervision.FaultSupervision`, absent with
``fault_detection.enabled`` false) and the
:class:`~uam_control.faults.state_jump.StateJumpDetector`. The node hands it the
streams; it answers with the :class:`~uam_control.supervisor.phase_machine.Action`
objects to carry out and the faults to publish. A group of faults isolated together
is one event: the law that takes over is the one for all of them.

A state is known to be set (``/sim/reset``) from the states themselves (a jump, or a
sim time that goes back) or from ``/sim/reset_event``, which may come after the first
states of the new start: a reset event already seen in the states (a restart within
``reset_detection.settle`` after its time) does not restart the observer twice.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from uam_common.robot_spec import RobotSpec
from uam_common.settings import settings_from
from uam_control.faults.fault_detection import FaultReport
from uam_control.faults.fault_monitor import FaultMonitor
from uam_control.faults.fault_settings import fault_settings_from
from uam_control.faults.fault_supervision import FaultSupervision
from uam_control.faults.state_jump import ResetDetectionSettings, StateJumpDetector
from uam_control.models.model_settings import ModelSettings
from uam_control.supervisor.phase_machine import Action, PhaseMachine

__all__ = ["FaultReaction"]


class FaultReaction:
    """Fault detection, the switch to the law for the remaining robot, and state resets.

    Parameters
    ----------
    machine : PhaseMachine
    supervision : FaultSupervision or None
        None: no fault detection (resets are still told apart from motions).
    reset : ResetDetectionSettings, optional
    """

    def __init__(self, machine: PhaseMachine, supervision: FaultSupervision | None,
                 reset: ResetDetectionSettings | None = None):
        self.machine = machine
        self.supervision = supervision
        self.reset = reset or ResetDetectionSettings()
        self.jumps = StateJumpDetector(self.reset)
        self.reset_count_seen = 0
        self._first_state_time: float | None = None
        self._restarts_since_event: list[float] = []   # since the last /sim/reset_event

    @classmethod
    def from_parameters(cls, robot: RobotSpec, machine: PhaseMachine,
                        values: Mapping[str, Any]) -> "FaultReaction":
        """Built from the supervisor's validated parameters ``values`` (ValueError naming
        a ``fault_detection.*`` field that does not fit the robot).

        The observer runs on the robot as the controller believes it (``model.*``), in
        the closed forms (checked against MuJoCo's model in the tests; ~4 us per
        evaluation where the generic model takes ~40 us).
        """
        detection, pairing = fault_settings_from(values, validate=False)
        detection.checked(robot.joint_names)   # refused at start-up even when disabled
        reset = settings_from(ResetDetectionSettings, values, "reset_detection.",
                              validate=False)
        supervision = None
        if pairing.enabled:
            believed = settings_from(ModelSettings, values, "model.",
                                     validate=False).believed(robot)
            monitor = FaultMonitor(believed, detection)
            supervision = FaultSupervision(monitor, pairing)
        return cls(machine, supervision, reset)

    # ------------------------------------------------------------ streams
    def state_jump(self, t: float, q, qdot) -> str | None:
        """Why the state at ``t`` cannot follow the last one (it was set), or None."""
        if self._first_state_time is None:
            self._first_state_time = t
        return self.jumps.check(t, q, qdot)

    def on_state(self, t: float, q, qdot, arrival: float | None = None
                 ) -> tuple[list[Action], list[tuple[FaultReport, str]]]:
        """Feed a state (``arrival``: DDS receive time, s).

        Returns
        -------
        actions : list of Action
            To carry out, in order (the reports logged, the law switch).
        faults : list of (FaultReport, str)
            The faults handed over now and the law that takes over, to publish.
        """
        if self.supervision is None:
            return [], []
        actions = [Action("log", message=f"FAULT: {report.message()}", level="error")
                   for report in self.supervision.on_state(t, q, qdot, arrival)]
        group = self.supervision.ready_group(t)
        if not group:
            return actions, []
        actions += self.machine.on_fault(group, t)
        return actions, [(report, self.machine.active_law) for report in group]

    def on_command(self, stamp: float, effort: np.ndarray, received: float,
                   arrival: float | None) -> None:
        """An /effort_command in robot order (``received``: steady s, ``arrival``: DDS s)."""
        if self.supervision is not None:
            self.supervision.on_command(stamp, effort, received, arrival)

    def law_switched(self, t: float) -> None:
        if self.supervision is not None:
            self.supervision.law_switched(t)

    # ------------------------------------------------------------ resets
    def state_was_set(self, t: float, q, qdot, why: str, since: float | None = None
                      ) -> list[Action]:
        """The state at ``t`` was set, not reached: the observer starts again there (a
        mismatch flagged since sim time ``since`` is forgotten), a running goal ends."""
        if self.supervision is not None:
            self.supervision.restart(t, q, qdot, settle=self.reset.settle, since=since)
        self._restarts_since_event.append(t)
        return ([Action("log", message=f"{why}; fault observer restarted at t = {t:.6f} s",
                        level="warn")]
                + self.machine.on_reset(t, why))

    def reset_event(self, count: int, t_reset: float, have_state: bool) -> bool:
        """``/sim/reset`` number ``count`` set the state at sim time ``t_reset``; True when
        the node must restart there (the states have not shown it yet)."""
        first = self.reset_count_seen == 0
        if count <= self.reset_count_seen:
            return False
        self.reset_count_seen = count
        seen = any(t_reset - 1e-9 <= t <= t_reset + self.reset.settle
                   for t in self._restarts_since_event)
        self._restarts_since_event = []
        if not have_state or seen:
            return False
        # (transient local: a reset from before this node took any state is not news)
        return not (first and t_reset < self._first_state_time)

    def clear_faults(self, t: float, q, qdot) -> str:
        """The actuators were repaired: the reports are forgotten and the observer
        starts again at the state ``(t, q, qdot)`` (if any); returns what was done."""
        if self.supervision is None:
            return ""
        if q is not None:
            self.supervision.restart(t, q, qdot, settle=self.reset.settle, forget_reports=True)
        else:
            self.supervision.monitor.forget_faults()
        return "; fault observer restarted"

    # ------------------------------------------------------------ reporting
    @property
    def residuals(self) -> tuple[list[float], list[float]] | None:
        """``(residuals, thresholds)``, N or N m, robot order; None without detection."""
        if self.supervision is None:
            return None
        monitor = self.supervision.monitor
        return monitor.residual.tolist(), monitor.thresholds.tolist()

    def diagnostic_values(self) -> dict:
        s = self.supervision
        return {"fdi_samples": s.samples if s else 0,
                "fdi_paused_samples": s.paused_samples if s else 0,
                "fdi_state_gaps": s.gaps if s else 0,
                "fdi_restarts": s.restarts if s else 0,
                # exact (lockstep) or as fault_detection.command_lag/pairing_margin say
                "fdi_pairing": ("exact" if s.exact else f"lag {s.command_lag}") if s else "",
                # Actuators asked for too little effort to be checked now: a fault on one
                # of them is isolated once its effort is next demanded.
                "fdi_unchecked": ",".join(s.monitor.detector.unchecked) if s else "",
                "state_resets_seen": self.jumps.jumps,
                "sim_reset_count": self.reset_count_seen}
