"""Put a node's threads under SCHED_FIFO, as ros2_control's controller manager does.

On a loaded 2-core machine the 1 kHz loop (simulator state -> controller command ->
simulator) shares the cores with the supervisor, the recorder and whatever else runs;
under the default scheduler a ready loop thread waits behind them for whole time slices.
A real-time priority lets the loop preempt them (Linux RT throttling still leaves 5 % of
every second to other tasks). Needs CAP_SYS_NICE (root, or ``ulimit -r``); without it the
node says so and runs under the normal scheduler.
"""

from __future__ import annotations

import os
from pathlib import Path

from uam_sim.parameters import ParameterSpec

#: The parameter of every node that runs the 1 kHz loop (sim_node, controller_node).
REALTIME_PRIORITY_PARAMETER = ParameterSpec(
    "realtime_priority", "int", 0, "",
    "SCHED_FIFO priority (1-99) of the node's threads, so that the 1 kHz loop preempts the "
    "other processes; 0: normal scheduler (needs CAP_SYS_NICE, else a warning)",
    min=0, max=99)


def apply_realtime_priority(priority: int) -> tuple[bool, str]:
    """Give every thread of this process SCHED_FIFO at ``priority`` (1..99); 0 does nothing.

    Threads the process starts later inherit the policy from the thread that starts them.

    Returns
    -------
    applied : bool
        False when ``priority`` is 0 or the kernel refused.
    message : str
        What was done, for the node's log ("" when ``priority`` is 0).
    """
    if priority <= 0:
        return False, ""
    param = os.sched_param(priority)
    threads = [int(tid) for tid in os.listdir("/proc/self/task")] if Path(
        "/proc/self/task").is_dir() else [0]
    try:
        for tid in threads:
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            except ProcessLookupError:
                pass  # a thread that ended meanwhile
    except PermissionError:
        return False, (f"realtime_priority {priority}: SCHED_FIFO refused (needs CAP_SYS_NICE or "
                f"an rtprio limit); running under the normal scheduler")
    return True, f"SCHED_FIFO priority {priority} on {len(threads)} thread(s)"


def use_realtime_priority(logger, priority: int) -> bool:
    """:func:`apply_realtime_priority` and say on ``logger`` what it did (warn if refused)."""
    applied, message = apply_realtime_priority(priority)
    if applied:  # (one call site per severity, as rclpy wants)
        logger.info(message)
    elif message:
        logger.warn(message)
    return applied
