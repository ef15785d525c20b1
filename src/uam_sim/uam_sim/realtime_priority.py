"""SCHED_FIFO for the one thread that runs the 1 kHz loop, bounded by a CPU budget.

As in ros2_control's controller manager, only the control thread gets a real-time
priority: the simulator's loop thread (``sim_loop``) in sim_node and control_loop, the
executor thread that answers ``/joint_states`` in a separate controller_node. Everything
else (the executor of sim_node, DDS threads, law builders, the supervisor, the recorder,
signal handling) stays under the normal scheduler.

A FIFO thread that never sleeps owns its core: two of them on a 2-core machine leave
nothing for the rest, not even for the handling of SIGINT. So the thread measures its own
CPU time over a window of wall time, and when it used more than its ``budget`` (a
fraction of one core) it goes back to the normal scheduler and says so: on a machine too
slow to hold the period, the loop then degrades like any other process instead of
starving the machine.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Callable

from uam_sim.parameters import ParameterSpec

#: The parameters of every node that runs the 1 kHz loop (sim_node, controller_node).
REALTIME_PRIORITY_PARAMETER = ParameterSpec(
    "realtime_priority", "int", 0, "",
    "SCHED_FIFO priority (1-99) of the thread that runs the 1 kHz loop (not of the whole "
    "process); 0: normal scheduler (needs CAP_SYS_NICE, else a warning)", min=0, max=99)
REALTIME_BUDGET_PARAMETER = ParameterSpec(
    "realtime_budget", "float", 0.8, "cores",
    "CPU share of one core the SCHED_FIFO loop thread may use, measured over 1 s of wall "
    "time; above it the thread returns to the normal scheduler with a warning",
    min=0.05, max=1.0)

#: Wall time over which the loop thread's CPU share is measured, s.
BUDGET_WINDOW = 1.0


class RealtimeThread:
    """SCHED_FIFO for the calling thread, given up when its CPU share exceeds a budget.

    Every method is called on the thread concerned (Linux applies ``sched_setscheduler``
    with pid 0 to the calling thread only; ``time.thread_time`` is that thread's CPU time).

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority 1..99; 0 leaves the thread under the normal scheduler.
    budget : float
        Largest CPU share (fraction of one core) the thread may use over ``window``.
    window : float
        Wall time of one budget measurement, s.
    steady, cpu : callable
        Wall (steady) clock and the thread's CPU clock, s; injectable for tests.
    """

    def __init__(self, priority: int, budget: float = 0.8, window: float = BUDGET_WINDOW,
                 steady: Callable[[], float] = time.monotonic,
                 cpu: Callable[[], float] = time.thread_time):
        self.priority = int(priority)
        self.budget = float(budget)
        self.window = float(window)
        self._steady = steady
        self._cpu = cpu
        #: "normal" (never asked), "fifo", "refused" (kernel said no), "demoted" (over budget)
        self.state = "normal"
        self.thread_id: int | None = None
        self.measured_share = 0.0
        self._mark: tuple[float, float] | None = None

    def enter(self) -> str:
        """Put the calling thread under SCHED_FIFO; returns what was done ("" if nothing)."""
        if self.priority <= 0:
            return ""
        self.thread_id = threading.get_native_id()
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
        except PermissionError:
            self.state = "refused"
            return (f"realtime_priority {self.priority}: SCHED_FIFO refused (needs "
                    f"CAP_SYS_NICE or an rtprio limit); running under the normal scheduler")
        self.state = "fifo"
        self._mark = (self._steady(), self._cpu())
        return (f"SCHED_FIFO priority {self.priority} on thread {self.thread_id} "
                f"({threading.current_thread().name}), budget {self.budget:g} of a core")

    def check(self) -> str | None:
        """Measure the share once a window has passed; over budget, leave SCHED_FIFO.

        Cheap enough for every period (two clock reads). Returns the warning when the
        thread was demoted by this call, else None.
        """
        if self.state != "fifo":
            return None
        now = self._steady()
        start, cpu_start = self._mark
        elapsed = now - start
        if elapsed < self.window:
            return None
        used = self._cpu()
        self.measured_share = (used - cpu_start) / elapsed
        self._mark = (now, used)
        if self.measured_share <= self.budget:
            return None
        self.leave()
        self.state = "demoted"
        return (f"realtime loop used {self.measured_share:.0%} of a core over the last "
                f"{elapsed:.1f} s (budget {self.budget:.0%}): the machine cannot hold the "
                f"period; back to the normal scheduler so that it does not starve the rest")

    def leave(self) -> None:
        """Back to the normal scheduler (on the thread that entered)."""
        if self.state == "fifo":
            try:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass
            self.state = "normal"


def current_policy() -> str:
    """The calling thread's scheduling policy: "fifo", "other" or another name."""
    policy = os.sched_getscheduler(0)
    return {os.SCHED_FIFO: "fifo", os.SCHED_OTHER: "other"}.get(policy, str(policy))


def log_realtime(logger, message: str, warning: bool) -> None:
    """Say what :class:`RealtimeThread` did on ``logger`` (one call site per severity, as
    rclpy wants)."""
    if not message:
        return
    if warning:
        logger.warn(message)
    else:
        logger.info(message)


def ensure_normal_scheduler() -> None:
    """Put the calling thread under the normal scheduler.

    For worker threads (a law builder): a thread inherits the policy of the one that
    starts it, and a plan search under SCHED_FIFO would hold a core for its whole length.
    """
    if os.sched_getscheduler(0) != os.SCHED_OTHER:
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass
