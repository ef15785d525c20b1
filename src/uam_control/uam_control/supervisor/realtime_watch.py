"""What the supervisor makes of the realtime reports of the simulator and the controller
(no rclpy).

``sim_node`` and ``controller_node`` say on ``/diagnostics`` whether they keep their
period: values ``realtime_state`` (``ok``, ``behind``, ``overrun``, or ``n/a`` in
lockstep, where states come as fast as the round trip allows and there is no period
to keep), ``realtime_rate_hz``, ``realtime_target_hz`` and ``realtime_window_s``.
While either reports ``overrun`` the supervisor refuses goals and aborts the running
one: a law whose period is not kept is not the law that was designed (a steering
pulse lands late, a DFL compensator integrates with the wrong step), and the fault
observer pairs commands with the wrong intervals. ``behind`` only warns. While the
simulator says it runs in lockstep (its ``mode`` value), nothing counts: there the
nodes run as fast as the round trip allows, and a rate below a target means nothing
(a node that cannot tell the mode may still report one). A report
that is not repeated within ``report_timeout`` (steady s) is forgotten, so that a
node that stopped reporting does not block goals for ever (a node that stopped
altogether is caught by the supervisor's stream timeouts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from uam_common.realtime_rate import BEHIND, NOT_APPLICABLE, OK, OVERRUN

__all__ = ["OverrunWatch", "WATCHED_NODES", "watched_node", "OK", "BEHIND", "OVERRUN", "NOT_APPLICABLE",
           "diagnostic_number"]

#: The nodes that report whether they keep their rate (the supervisor and the
#: experiment runner watch them); their /diagnostics status is ``"PACKAGE: NODE"``.
WATCHED_NODES = ("sim_node", "controller_node")


def watched_node(status_name: str) -> str | None:
    """The watched node a /diagnostics status name belongs to, else None.

    Matched on the node part of ``"PACKAGE: NODE"``: the controller must not name the
    simulator's package, and node names are unique in a ROS graph.
    """
    package, separator, node = status_name.rpartition(": ")
    return node if separator and package and node in WATCHED_NODES else None


def diagnostic_number(text) -> float:
    """A /diagnostics value as a float (NaN when missing or not a number)."""
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _number(values: Mapping[str, str], key: str) -> float:
    return diagnostic_number(values.get(key))


@dataclass
class _Report:
    state: str
    text: str
    seen: float


class OverrunWatch:
    """The latest realtime report of each watched node.

    Parameters
    ----------
    report_timeout : float
        Steady s after which a report that was not repeated is forgotten.
    """

    def __init__(self, report_timeout: float = 5.0):
        if not report_timeout > 0.0:
            raise ValueError(f"report_timeout: must be > 0 s, got {report_timeout!r}")
        self.report_timeout = float(report_timeout)
        self._reports: dict[str, _Report] = {}
        #: The simulator's last reported mode is lockstep; None until it reported one
        #: (the controller cannot tell the modes apart: it reports skipped states in
        #: both, so nothing counts before the simulator has said it runs in realtime).
        self.lockstep: bool | None = None

    def on_status(self, name: str, message: str, values: Mapping[str, str],
                  now: float) -> None:
        """One DiagnosticStatus (``values``: its key/value pairs) received at steady ``now``.

        Statuses of other nodes, and those without ``realtime_state``, are ignored; the
        simulator's ``mode`` is remembered (in lockstep nothing counts, see the module
        docstring)
        """
        node = watched_node(name)
        if node is None:
            return
        if node == "sim_node" and "mode" in values:
            lockstep = values["mode"] == "lockstep"
            if lockstep != self.lockstep:
                self._reports.clear()   # (reports made in the other mode)
            self.lockstep = lockstep
        if "realtime_state" not in values:
            return
        state = str(values["realtime_state"])
        if values.get("mode") == "lockstep":
            state = NOT_APPLICABLE
        rate = _number(values, "realtime_rate_hz")
        target = _number(values, "realtime_target_hz")
        window = _number(values, "realtime_window_s")
        if math.isfinite(rate) and math.isfinite(target) and math.isfinite(window):
            text = (f"{node} cannot keep its period: {rate:.0f} Hz of {target:.0f} Hz over "
                    f"the last {window:g} s")
        else:
            text = f"{node} cannot keep its period: {message}"
        if state == BEHIND:
            text = text.replace("cannot keep its period", "falls behind its period")
        self._reports[node] = _Report(state, text, float(now))

    def _fresh(self, state: str, now: float) -> list[str]:
        if self.lockstep is not False:
            return []
        return [r.text for _, r in sorted(self._reports.items())
                if r.state == state and now - r.seen <= self.report_timeout]

    def overruns(self, now: float) -> list[str]:
        """One sentence per node in overrun at steady ``now`` (empty: none)."""
        return self._fresh(OVERRUN, now)

    def behind(self, now: float) -> list[str]:
        """One sentence per node that reports ``behind``."""
        return self._fresh(BEHIND, now)
