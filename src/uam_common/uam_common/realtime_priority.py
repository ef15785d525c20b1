"""SCHED_FIFO for the one thread that runs the 1 kHz loop, bounded by a CPU budget.

As in ros2_control's controller manager, only the control thread gets a real-time
priority: the simulator's loop thread (``sim_loop``) in sim_node and control_loop, the
executor thread that answers ``/joint_states`` in a separate controller_node. Everything
else (the executor of sim_node, DDS threads, law builders, the supervisor, the recorder,
signal handling) stays under the normal scheduler.

A FIFO thread that never sleeps owns its core: two of them on a 2-core machine leave
nothing for the rest, not even for the handling of SIGINT (Python runs signal handlers on
the main thread, which then waits for a core). So the thread keeps to a ``budget`` (a
fraction of one core) in two ways:

* **pacing**: every ``PACING_HORIZON`` of wall time it compares its CPU time with the
  budget and, when it used more, sleeps until its share is back at the budget, so that the
  rest of the machine gets at least ``1 - budget`` of the core from the first period on;
* **demotion**: a thread that had to be paced through most of a ``window`` (1 s) cannot
  hold its period within its budget; it goes back to the normal scheduler and says so, and
  the loop then degrades like any other process instead of starving the machine.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Callable

from uam_common.parameters import ParameterSpec

#: The parameters of every node that runs the 1 kHz loop (sim_node, controller_node).
REALTIME_PRIORITY_PARAMETER = ParameterSpec(
    "realtime_priority", "int", 0, "",
    "SCHED_FIFO priority (1-99) of the thread that runs the 1 kHz loop (not of the whole "
    "process); 0: normal scheduler (needs CAP_SYS_NICE, else a warning)", min=0, max=99)
REALTIME_BUDGET_PARAMETER = ParameterSpec(
    "realtime_budget", "float", 0.8, "cores",
    "CPU share of one core the SCHED_FIFO loop thread may use: above it the thread sleeps "
    "(every 20 ms) until it is back at its share; paced through most of 1 s, it returns to "
    "the normal scheduler with a warning",
    min=0.05, max=1.0)

#: Wall time over which the loop thread's CPU share is judged for demotion, s.
BUDGET_WINDOW = 1.0
#: Wall time over which the share is kept to the budget by pacing, s.
PACING_HORIZON = 0.02
#: Fraction of the window's pacing horizons that needed a sleep, above which the thread
#: is demoted.
SATURATED_FRACTION = 0.5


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
                 cpu: Callable[[], float] = time.thread_time,
                 sleep: Callable[[float], None] = time.sleep,
                 horizon: float = PACING_HORIZON):
        self.priority = int(priority)
        self.budget = float(budget)
        self.window = float(window)
        self.horizon = float(horizon)
        self._steady = steady
        self._cpu = cpu
        self._sleep = sleep
        #: "normal" (never asked), "fifo", "refused" (kernel said no), "demoted" (over budget)
        self.state = "normal"
        self.thread_id: int | None = None
        #: CPU share (of one core) over the last window, paced sleeps excluded: what the
        #: loop would have taken.
        self.measured_share = 0.0
        self._window_mark: tuple[float, float] = (0.0, 0.0)  # wall, cpu at the window start
        self._horizon_mark: tuple[float, float] = (0.0, 0.0)
        self._horizons = 0
        self._paced_horizons = 0
        self._paced_time = 0.0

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
        mark = (self._steady(), self._cpu())
        self._window_mark = self._horizon_mark = mark
        return (f"SCHED_FIFO priority {self.priority} on thread {self.thread_id} "
                f"({threading.current_thread().name}), budget {self.budget:g} of a core")

    def check(self) -> str | None:
        """Pace the thread to its budget; once a window has passed, judge it.

        Called on the thread after every period's work (two clock reads when nothing is
        due). Returns the warning when the thread was demoted by this call, else None.
        """
        if self.state != "fifo":
            return None
        now = self._steady()
        start, cpu_start = self._horizon_mark
        elapsed = now - start
        if elapsed < self.horizon:
            return None
        used = self._cpu()
        self._horizons += 1
        # Sleep until used / (elapsed + pause) is the budget.
        pause = (used - cpu_start) / self.budget - elapsed
        if pause > 0.0:
            self._paced_horizons += 1
            self._paced_time += pause
            self._sleep(pause)
            now = self._steady()
        self._horizon_mark = (now, used)
        return self._judge(now, used)

    def _judge(self, now: float, used: float) -> str | None:
        start, cpu_start = self._window_mark
        elapsed = now - start
        if elapsed < self.window:
            return None
        self.measured_share = (used - cpu_start) / max(elapsed - self._paced_time, 1e-9)
        saturated = self._paced_horizons > SATURATED_FRACTION * self._horizons
        self._window_mark = (now, used)
        self._horizons = self._paced_horizons = 0
        self._paced_time = 0.0
        if not saturated:
            return None
        self.leave()
        self.state = "demoted"
        return (f"realtime loop needed {self.measured_share:.0%} of a core over the last "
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
