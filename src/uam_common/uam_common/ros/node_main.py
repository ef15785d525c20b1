"""Entry-point helper shared by every node, in the form of ros2/demos' demo_nodes_py.

SIGINT (Ctrl-C, ``ros2 run`` stopping) and SIGTERM end the spin, the node is
destroyed, the context is shut down and the process exits 0.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from typing import Callable, Optional, Sequence

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def run_node(make_node: Callable[[], Node | Sequence[Node]],
             args: Optional[Sequence[str]] = None,
             executor_factory=SingleThreadedExecutor) -> int:
    """Initialise rclpy, build the node (or the nodes of one process), spin until
    shutdown, clean up.

    Returns
    -------
    int
        0 on a clean shutdown (SIGINT, SIGTERM), 1 if the node failed to start.
    """
    rclpy.init(args=list(args) if args is not None else sys.argv)
    # SIGTERM (process supervisors, the experiment runner) and SIGINT (`ros2 run`,
    # Ctrl-C) only end the spin. The nodes leave the executor while the context is still
    # valid and the context goes last, because the EventsExecutor aborts the process when
    # the context is shut down under nodes it still holds ("Destroying callback manager
    # with callbacks remaining"), and logs a KeyboardInterrupt raised in a callback as FATAL.
    stop = threading.Event()

    def on_signal(*_):
        stop.set()
        for number in (signal.SIGINT, signal.SIGTERM):  # a second one ends the process
            signal.signal(number, signal.SIG_DFL)
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, on_signal)
    nodes: list = []
    executor = None
    code = 0
    try:
        built = make_node()
        nodes = list(built) if isinstance(built, (list, tuple)) else [built]
        executor = _executor_from_environment(executor_factory)
        for node in nodes:
            executor.add_node(node)
        # spin_once, not spin: rclpy 7.1's EventsExecutor.spin() busy-loops without
        # delivering; spin_once works for every executor.
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StartupError as error:  # first: it is a RuntimeError too
        print(f"[{error.node_name}] cannot start: {error}", file=sys.stderr, flush=True)
        code = 1
    except (RCLError, RuntimeError):
        # SIGINT shuts the context down under the executor's feet (a take on a dead
        # subscription raises RCLError or pybind's RuntimeError); only an error while
        # the context is still valid is a real failure.
        if rclpy.ok():
            raise
    finally:
        for node in nodes:
            close = getattr(node, "close", None)
            if close is not None:
                close()
        if executor is not None:
            # Before the nodes' entities go (see above).
            for node in nodes:
                try:
                    executor.remove_node(node)
                except (RCLError, RuntimeError, KeyError, ValueError):
                    pass  # the context is already shut down: nothing to deregister
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _executor_from_environment(default):
    """``UAM_EXECUTOR`` = single (default: ``default``, SingleThreadedExecutor), events
    (rclpy.experimental.EventsExecutor) or multi.

    An environment variable rather than a parameter: the executor exists before the node's
    parameters do, and the benchmark compares them on the same stack. The EventsExecutor
    costs about half the CPU per message here (a 1 kHz echo: 0.30 core instead of
    0.54-0.59) and the suite passed on it in 6 of 7 full runs; in the seventh the
    supervisor saw no /effort_command for 0.7 s at a goal's start while the simulator got
    every one, which is not understood, so it stays opt-in.
    """
    choice = os.environ.get("UAM_EXECUTOR", "single").lower()
    if choice == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if choice == "multi":
        from rclpy.executors import MultiThreadedExecutor
        return MultiThreadedExecutor(num_threads=2)
    return default()


class StartupError(RuntimeError):
    """A node refused to start (bad parameter, missing file); the message says why."""

    def __init__(self, node_name: str, message: str):
        super().__init__(message)
        self.node_name = node_name
