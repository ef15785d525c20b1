"""Whether the streams the supervisor depends on arrive, and its ``/diagnostics`` status.

No rclpy: times are passed in (steady s for arrivals, sim s for stamps).
"""

from __future__ import annotations

import math

from uam_common.ros.diagnostics import ERROR, OK, WARN
from uam_control.supervisor.actuator_health import describe_health
from uam_control.supervisor.phase_machine import PhaseMachine

__all__ = ["StreamHealth", "diagnostic_status"]


class StreamHealth:
    """When ``/joint_states``, ``/controller/status`` and ``/effort_command`` last came.

    Parameters
    ----------
    state_timeout : float
        Steady s without a joint state before the robot is lost.
    controller_timeout : float
        Sim s the states may advance without a command before the controller is lost.
    controller_steady_timeout : float
        Steady s without a controller status before the controller is lost.
    """

    #: Steady s without commands that, with sim time going on, confirm a silent controller.
    COMMAND_SILENCE = 0.25

    def __init__(self, state_timeout: float, controller_timeout: float,
                 controller_steady_timeout: float):
        self.state_timeout = float(state_timeout)
        self.controller_timeout = float(controller_timeout)
        self.controller_steady_timeout = float(controller_steady_timeout)
        self.last_state_steady: float | None = None
        self.last_status_steady: float | None = None
        self.last_command_time = -math.inf
        self.last_command_steady = -math.inf
        # Steady s this node was stalled in all, and how much of it came before each
        # stream's last message: a silence counts only the time the node ran.
        self.stalled_total = 0.0
        self._stalled_before = {"state": 0.0, "status": 0.0, "command": 0.0}

    def stalled(self, duration: float) -> None:
        """The supervisor did not run for ``duration`` steady s (its executor stalled: a
        busy machine, a trial plan): what arrived meanwhile is still queued, so that time
        is not counted in any stream's silence. (Credited, not a restart of the count: a
        node that stalls often still sees a stream that stopped, and a stall does not
        bring a lost stream back.)"""
        self.stalled_total += max(0.0, float(duration))

    def saw_state(self, now: float) -> None:
        self.last_state_steady = now
        self._stalled_before["state"] = self.stalled_total

    def saw_status(self, now: float) -> None:
        self.last_status_steady = now
        self._stalled_before["status"] = self.stalled_total

    def on_command(self, stamp: float, sim_time: float, now: float) -> None:
        # (a command time ahead of the states is from before a reset of the sim time)
        if stamp > self.last_command_time or self.last_command_time > sim_time + 1.0:
            self.last_command_time = stamp
        self.last_command_steady = now
        self._stalled_before["command"] = self.stalled_total

    def _silence(self, now: float, last: float, stream: str) -> float:
        """Steady s the node ran since ``stream``'s last message at ``last``."""
        return now - last - (self.stalled_total - self._stalled_before[stream])

    def time_was_set(self, t: float) -> None:
        """The sim time was set to ``t`` (a reset): older commands are not in the future."""
        self.last_command_time = min(self.last_command_time, t)

    def states_ok(self, now: float) -> bool:
        return (self.last_state_steady is not None
                and self._silence(now, self.last_state_steady, "state") <= self.state_timeout)

    def controller_ok(self, now: float, sim_time: float) -> bool:
        if self.last_status_steady is None:
            return False
        if self._silence(now, self.last_status_steady, "status") > \
                self.controller_steady_timeout:
            return False
        # Sim time went on without commands, and none came for a while: the controller is
        # not commanding. (Either alone is not enough: a lockstep loop that waits stops both
        # sim time and commands; a busy supervisor may see states before their commands.)
        return not (sim_time - self.last_command_time > self.controller_timeout
                    and self._silence(now, self.last_command_steady, "command")
                    > self.COMMAND_SILENCE)

    def judged(self, now: float, sim_time: float) -> tuple[bool, bool]:
        """``(states_ok, controller_ok)``, a stream never seen yet counting as ok."""
        states_ok = self.states_ok(now) or self.last_state_steady is None
        controller_ok = (self.controller_ok(now, sim_time)
                         or self.last_status_steady is None)
        return states_ok, controller_ok


def diagnostic_status(machine: PhaseMachine, healthy: bool, overrun: str, behind: str,
                      abort_on_overrun: bool) -> tuple[int, str]:
    """``(level, message)`` of the supervisor's status, the worst condition first."""
    if not healthy:
        return ERROR, machine.message
    if overrun and abort_on_overrun:
        return ERROR, f"{overrun}: goals refused"
    if overrun:
        return WARN, overrun
    if machine.failed:
        return WARN, f"actuator faults: {describe_health(machine.health)}; {machine.message}"
    if behind:
        return WARN, behind
    return OK, f"phase {machine.phase}"
