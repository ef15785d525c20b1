"""Whether a realtime loop keeps its period, measured over a window of wall time (no rclpy).

A machine too slow for the 1 kHz loop does not fail: it runs slower, and everything
downstream (fault delays in sim time, time to goal, the supervisor's pairing) quietly
means something else. So the simulator and the controller measure their achieved rate
over the last ``window`` seconds of the steady clock and report a state on
``/diagnostics``: ``ok``, ``behind`` (WARN, below ``warn_ratio`` of the target) or
``overrun`` (ERROR, below ``error_ratio``), which the supervisor and the experiment runner
act on. ``n/a`` where the notion does not apply (lockstep).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

from uam_common.parameters import ParameterSpec

OK, BEHIND, OVERRUN, NOT_APPLICABLE = "ok", "behind", "overrun", "n/a"

#: Declared by sim_node and controller_node.
RATE_MONITOR_PARAMETERS = (
    ParameterSpec("realtime_window", "float", 1.0, "s",
                  "wall time over which the achieved realtime rate is measured",
                  min=0.1, max=60.0),
    ParameterSpec("realtime_warn_ratio", "float", 0.95, "",
                  "achieved / target rate below which /diagnostics warn (behind)",
                  min=0.0, max=1.0),
    ParameterSpec("realtime_error_ratio", "float", 0.8, "",
                  "achieved / target rate below which /diagnostics report ERROR (overrun)",
                  min=0.0, max=1.0),
)


@dataclass(frozen=True)
class RateReport:
    """One judgement of the achieved rate."""

    state: str            # ok, behind, overrun or n/a
    rate_hz: float        # achieved over the window
    target_hz: float
    window_s: float

    @property
    def message(self) -> str:
        if self.state == OVERRUN:
            head = "realtime overrun"
        elif self.state == BEHIND:
            head = "realtime behind"
        else:
            return ""
        return (f"{head}: {self.rate_hz:.0f} Hz of {self.target_hz:.0f} Hz over the last "
                f"{self.window_s:.1f} s")

    def values(self) -> dict:
        """The /diagnostics key-values of this report."""
        return {"realtime_state": self.state, "realtime_rate_hz": self.rate_hz,
                "realtime_target_hz": self.target_hz, "realtime_window_s": self.window_s}


class RateMonitor:
    """Count done periods against a target over a sliding window of wall time.

    ``record`` is called by the loop thread, ``report`` by another (the diagnostics timer):
    both touch the deque with single append/popleft operations only, which CPython makes
    atomic.

    Parameters
    ----------
    target_hz : float or None
        The rate to hold. None: the target is the sum of ``expected`` passed to
        :meth:`record` (a controller that answers states counts the ones it skipped).
    window, warn_ratio, error_ratio : float
        See :data:`RATE_MONITOR_PARAMETERS`.
    steady : callable
        Steady clock, s.
    """

    def __init__(self, target_hz: float | None, window: float = 1.0,
                 warn_ratio: float = 0.95, error_ratio: float = 0.8,
                 steady: Callable[[], float] = time.monotonic):
        if error_ratio > warn_ratio:
            raise ValueError(f"realtime_error_ratio: {error_ratio} must not exceed "
                             f"realtime_warn_ratio {warn_ratio}")
        self.target_hz = target_hz
        self.window = window
        self.warn_ratio = warn_ratio
        self.error_ratio = error_ratio
        self._steady = steady
        self._events: deque = deque()   # (steady time, done, expected)
        self._started = steady()

    def restart(self) -> None:
        """Forget the past (a pause that is not the loop's doing, e.g. before the first state)."""
        self._events.clear()
        self._started = self._steady()

    def record(self, done: int = 1, expected: int = 1) -> None:
        self._events.append((self._steady(), done, expected))

    def report(self) -> RateReport:
        now = self._steady()
        cutoff = now - self.window
        events = self._events
        while events and events[0][0] < cutoff:
            events.popleft()
        snapshot = list(events)
        done = sum(e[1] for e in snapshot)
        elapsed = min(self.window, now - self._started)
        if elapsed < self.window:   # not a whole window yet: nothing to judge
            rate = done / elapsed if elapsed > 0 else 0.0
            return RateReport(OK, rate, self._target(snapshot, elapsed, rate), self.window)
        rate = done / self.window
        target = self._target(snapshot, self.window, rate)
        ratio = rate / target if target > 0 else 1.0
        state = OVERRUN if ratio < self.error_ratio else BEHIND if ratio < self.warn_ratio \
            else OK
        return RateReport(state, rate, target, self.window)

    def _target(self, snapshot, elapsed: float, rate: float) -> float:
        if self.target_hz is not None:
            return float(self.target_hz)
        expected = sum(e[2] for e in snapshot)
        return expected / elapsed if elapsed > 0 else rate


def log_rate_change(logger, previous: str, report: RateReport, consequence: str) -> str:
    """Log a change of the realtime state on a node's ``logger`` (one call site per
    severity, as rclpy wants); ``consequence`` completes the overrun line. Returns the
    new state."""
    if report.state != previous:
        if report.state == OVERRUN:
            logger.error(f"{report.message}: {consequence}")
        elif report.state == BEHIND:
            logger.warn(report.message)
        else:
            logger.info(f"realtime rate {report.state} again ({report.rate_hz:.0f} Hz)")
    return report.state


def not_applicable(target_hz: float) -> RateReport:
    """The report of a loop that has no realtime period to hold (lockstep)."""
    return RateReport(NOT_APPLICABLE, 0.0, target_hz, 0.0)


class StampGaps:
    """How many published states one answered state stands for, from the stamps.

    A controller that takes only the newest state (QoS depth 1) skips the ones that came
    while it was busy; the gap between two answered stamps, in units of the smallest gap
    seen (the publish period), counts them. A stamp that goes back or jumps far ahead (a
    reset of the simulator, a pause) stands for itself alone.
    """

    MAX_GAP_PERIODS = 50

    def __init__(self):
        self._last: float | None = None
        self._spacing = float("inf")

    def expected(self, stamp: float) -> int:
        last, self._last = self._last, stamp
        if last is None:
            return 1
        gap = stamp - last
        if gap <= 0.0:
            return 1   # the same state again (a lockstep re-publication) or a reset
        if gap < self._spacing:
            self._spacing = gap
        periods = round(gap / self._spacing)
        return periods if periods <= self.MAX_GAP_PERIODS else 1
