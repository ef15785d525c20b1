"""The simulator's loop: pacing, lockstep gating, command intake and watchdog (no rclpy).

:class:`SimLoop` owns a :class:`~uam_sim.engine.SimEngine` and is driven by
one thread of the node (``run``), while command callbacks and services call
in from the executor thread; one lock guards the engine.

Time modes
----------
``realtime``
    Every ``period`` of the steady clock, the loop advances ``steps`` physics
    steps and publishes. A late period is not caught up beyond one period:
    the loop re-anchors and counts an overrun.
``lockstep``
    The loop publishes state ``k`` (stamp ``t_k``) and waits until a valid
    command stamped ``t_k`` arrives, then steps. Results do not depend on
    machine load. While waiting it re-publishes state ``k`` every
    ``resend_period`` (so a controller that subscribes late gets it).

Watchdog (both modes, steady clock)
-----------------------------------
Once a command has been accepted, if no valid command arrives for
``command_timeout`` the actuated joints are braked
(``SimEngine.brake``) and, in lockstep, the loop keeps stepping paced to
the wall clock so that the robot really comes to rest. A fresh valid
command releases the brake. Before the first command ever, the robot holds a
zero command (lockstep waits for it without stepping).
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from uam_sim.effort_command import REASONS, CommandRejected, validate_effort_command
from uam_sim.engine import SimEngine
from uam_common.realtime_priority import RealtimeThread
from uam_common.realtime_rate import RateMonitor, RateReport, not_applicable


@dataclass
class StateSample:
    """What one /joint_states message carries (arrays in robot order)."""

    time: float               # s, sim time
    position: np.ndarray      # m or rad, with sensor noise
    velocity: np.ndarray      # m/s or rad/s, with sensor noise
    effort: np.ndarray        # N or N m, applied by the actuators (0 on passive joints)


@dataclass
class LoopStats:
    """Counters reported on /diagnostics."""

    steps: int = 0
    published: int = 0
    accepted: int = 0
    rejected: Counter = field(default_factory=Counter)
    last_rejection: str = ""
    overruns: int = 0
    watchdog_trips: int = 0
    lockstep_waits: int = 0
    duplicates: int = 0
    periods: int = 0             # published periods stepped
    on_time_periods: int = 0     # ... whose command answered the state they started from
    supervisor_waits: int = 0
    supervisor_timeouts: int = 0
    resets: int = 0              # states set by reset()


class SimLoop:
    """Drive a SimEngine in realtime or lockstep mode.

    Parameters
    ----------
    engine : SimEngine
    steps_per_publish : int
        Physics steps between two published states.
    mode : {"realtime", "lockstep"}
    command_timeout, max_command_age, brake_damping, resend_period : float
        See :mod:`uam_sim.sim_parameters`.
    position_noise, velocity_noise : float
        Standard deviations of the published sensor noise.
    rng : numpy.random.Generator
    steady : callable
        Steady clock in s (``time.monotonic``); injectable for tests.
    supervisor_lag, supervisor_timeout : float
        Lockstep: how far (s of sim time) the sim may run ahead of the supervisor's
        reported progress, and how long (steady s) it waits for a silent one.
    """

    def __init__(self, engine: SimEngine, steps_per_publish: int, mode: str,
                 command_timeout: float, max_command_age: float, brake_damping: float,
                 resend_period: float = 0.1, position_noise: float = 0.0,
                 velocity_noise: float = 0.0, rng: np.random.Generator | None = None,
                 steady: Callable[[], float] = time.monotonic,
                 supervisor_lag: float = float("inf"), supervisor_timeout: float = 1.0):
        self.engine = engine
        self.steps = steps_per_publish
        self.period = steps_per_publish * engine.physics_dt
        self.mode = mode
        self.command_timeout = command_timeout
        self.max_command_age = max_command_age
        self.brake_damping = brake_damping
        self.resend_period = resend_period
        self.position_noise = position_noise
        self.velocity_noise = velocity_noise
        self.rng = rng or np.random.default_rng(0)
        self.steady = steady
        self.stats = LoopStats()
        self.lock = threading.Lock()
        self._wake = threading.Condition(self.lock)
        self._stop = threading.Event()
        self._last_valid_steady: float | None = None  # steady time of the last valid command
        self._command_stamp: float | None = None      # stamp of the command in force
        self.braking = False
        self._last_publish_steady = -float("inf")
        self._published_at: deque = deque(maxlen=64)   # (stamp, steady) of recent states
        # The loop thread appends while the command callback reads: a deque iterated while
        # it is mutated raises (it once killed the realtime simulator).
        self._published_lock = threading.Lock()
        self.latencies: deque = deque(maxlen=1_000_000)  # s, state published -> command in
        self.supervisor_lag = supervisor_lag
        self.supervisor_timeout = supervisor_timeout
        self._supervisor_stamp: float | None = None
        self._supervisor_seen_steady = -float("inf")
        self._supervisor_gone = False
        self._step_pending = False
        self._pending_since = 0.0
        #: Realtime, controller in this process (``control_loop``): called on the loop
        #: thread with every state right after it is published; it hands its command to
        #: :meth:`on_command` before the next step, as ros2_control's read -> update ->
        #: write does.
        self.answer_in_process: Callable[[StateSample], None] | None = None
        #: Realtime: the loop thread's SCHED_FIFO and its CPU budget (set by the node).
        self.realtime = RealtimeThread(0)
        #: Realtime: called on the loop thread with what the scheduler did,
        #: ``(message, warning)``.
        self.on_realtime_note: Callable[[str, bool], None] = lambda message, warning: None
        #: Realtime: periods done against the target, over a window of wall time.
        self.rate = RateMonitor(1.0 / self.period)
        #: Called after every advance, with the lock held, on the thread that stepped (the
        #: node syncs its viewer there). Not from ``publish``: lockstep states are
        #: published with the lock held, so a publish callback that took the lock would
        #: deadlock.
        self.on_step: Callable[[], None] | None = None

    # ------------------------------------------------------------ commands
    def on_command(self, names, efforts, stamp: float,
                   publish: Callable[[StateSample], None] | None = None) -> str | None:
        """Take one /effort_command; returns None if accepted, else the rejection message.

        Called from the executor thread (from the loop thread with an in-process
        controller, ``answer_in_process``). A rejected command changes nothing:
        the last good one stays in force until the watchdog. In lockstep, an
        accepted command for the current state advances the simulation at
        once and ``publish`` is called with the new state.
        """
        state = None
        with self.lock:
            now = self.engine.time
            try:
                effort = validate_effort_command(self.engine.spec, names, efforts, stamp, now,
                                                 self.max_command_age)
                if self.mode == "lockstep" and self._command_stamp is not None and \
                        stamp == self._command_stamp:
                    # The answer to a re-published state we already stepped on: nothing
                    # to do, and nothing wrong with it.
                    self.stats.duplicates += 1
                    return None
                if self.mode == "lockstep" and abs(stamp - now) > 0.25 * self.engine.physics_dt:
                    # In lockstep only the command for the current state counts.
                    raise CommandRejected(
                        "stale", f"header.stamp: {stamp:.6f} s is not the stamp of the current "
                        f"state ({now:.6f} s)", field="header.stamp")
            except CommandRejected as rejection:
                self.stats.rejected[rejection.reason] += 1
                self.stats.last_rejection = str(rejection)
                return str(rejection)
            self.engine.set_command(effort)
            self._command_stamp = stamp
            self._last_valid_steady = self.steady()
            self._record_latency(stamp, self._last_valid_steady)
            self.stats.accepted += 1
            if self.braking:
                self.engine.brake(None)
                self.braking = False
            if self.mode == "lockstep" and not self._stop.is_set():
                if self._supervisor_lags():
                    self.stats.supervisor_waits += 1
                    self._step_pending = True  # stepped by on_supervisor_progress
                    self._pending_since = self.steady()
                else:
                    state = self._advance()
            self._wake.notify_all()
            # (with the lock held: the states of every thread leave in the order of their
            # times, see _run_lockstep)
            if state is not None and publish is not None:
                self._publish(publish, state)
        return None

    # ------------------------------------------------------------ supervisor sync
    def _supervisor_lags(self) -> bool:
        """Lockstep: would the next step put the sim too far ahead of the supervisor?

        The supervisor reports the sim time it has processed; while it is more than
        ``supervisor_lag`` behind, the step waits, so that its decisions (a law switch
        after a fault) land within that much sim time whatever the machine load. A
        supervisor that never reported, or stopped for ``supervisor_timeout`` (steady),
        is not waited for.
        """
        if self._supervisor_stamp is None or self._supervisor_gone:
            return False
        return self.engine.time - self._supervisor_stamp > self.supervisor_lag

    def on_supervisor_progress(self, stamp: float,
                               publish: Callable[[StateSample], None] | None = None) -> None:
        """The supervisor has processed the states up to ``stamp`` (s of sim time)."""
        state = None
        with self.lock:
            if stamp > self.engine.time + 0.25 * self.engine.physics_dt:
                return  # progress through states from before a reset of the sim time
            self._supervisor_stamp = stamp if self._supervisor_stamp is None else max(
                self._supervisor_stamp, stamp)
            self._supervisor_seen_steady = self.steady()
            if self._supervisor_gone:
                self._supervisor_gone = False
            if self._step_pending and not self._supervisor_lags() and not self._stop.is_set():
                self._step_pending = False
                state = self._advance()
            if state is not None and publish is not None:
                self._publish(publish, state)

    def _release_if_supervisor_gone(self) -> StateSample | None:
        """Lock held: stop waiting for a supervisor that went quiet; returns a new state."""
        if self._step_pending and self.steady() - self._pending_since > self.supervisor_timeout:
            self._supervisor_gone = True
            self.stats.supervisor_timeouts += 1
            self._step_pending = False
            return self._advance()
        return None

    def _record_latency(self, stamp: float, now: float) -> None:
        """State-to-command latency: publication of the state stamped ``stamp`` to the
        arrival of its command, both on this process's steady clock (s)."""
        with self._published_lock:
            for t, published in reversed(self._published_at):
                if abs(t - stamp) <= 0.25 * self.engine.physics_dt:
                    self.latencies.append(now - published)
                    return
                if t < stamp:
                    return

    def rejection_counts(self) -> dict[str, int]:
        return {reason: self.stats.rejected.get(reason, 0) for reason in REASONS}

    # ------------------------------------------------------------ watchdog
    def _check_watchdog(self) -> None:
        """Engage the brake when valid commands stopped (lock held)."""
        if self.braking or self._last_valid_steady is None or self._step_pending:
            return  # (a step waiting for the supervisor has its command: time stands still)
        if self.answer_in_process is not None and self._command_stamp is not None and \
                abs(self._command_stamp - self.engine.time) <= 0.25 * self.engine.physics_dt:
            return  # in-process: the command answers this very state (the loop stalled)
        if self.steady() - self._last_valid_steady > self.command_timeout:
            self.engine.brake(self.brake_damping)
            self.braking = True
            self.stats.watchdog_trips += 1

    def watchdog_age(self) -> float | None:
        """Steady seconds since the last valid command (None before the first)."""
        with self.lock:
            if self._last_valid_steady is None:
                return None
            return self.steady() - self._last_valid_steady

    # ------------------------------------------------------------ state
    def sample(self) -> StateSample:
        """The current state with sensor noise (lock held by the caller or not needed)."""
        q = self.engine.q
        qdot = self.engine.qdot
        if self.position_noise > 0.0:
            q = q + self.rng.normal(0.0, self.position_noise, q.shape)
        if self.velocity_noise > 0.0:
            qdot = qdot + self.rng.normal(0.0, self.velocity_noise, qdot.shape)
        return StateSample(self.engine.time, q, qdot, self.engine.applied_effort)

    def _advance(self) -> StateSample:
        # On time: the command in force answers the state this step starts from.
        if self._command_stamp is not None and \
                abs(self._command_stamp - self.engine.time) <= 0.25 * self.engine.physics_dt:
            self.stats.on_time_periods += 1
        self.stats.periods += 1
        self.engine.step(self.steps)
        self.stats.steps += self.steps
        if self.on_step is not None:
            self.on_step()
        return self.sample()

    # ------------------------------------------------------------ running
    def stop(self) -> None:
        self._stop.set()
        with self.lock:
            self._wake.notify_all()

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def run(self, publish: Callable[[StateSample], None]) -> None:
        """Loop until :meth:`stop`; ``publish`` is called outside the lock in realtime and
        with it held in lockstep (see :meth:`_run_lockstep`): it must not take the lock."""
        with self.lock:
            first = self.sample()
        self._publish(publish, first)
        if self.mode == "realtime" and self.answer_in_process is not None:
            self.answer_in_process(first)   # the first step, too, with its own command
        if self.mode == "realtime":
            self._run_realtime(publish)
        else:
            self._run_lockstep(publish)

    def rate_report(self) -> RateReport:
        """Whether the realtime loop holds its period (n/a in lockstep)."""
        if self.mode != "realtime":
            return not_applicable(1.0 / self.period)
        return self.rate.report()

    def _run_realtime(self, publish) -> None:
        entered = self.realtime.enter()
        self.on_realtime_note(entered, self.realtime.state == "refused")
        self.rate.restart()
        next_deadline = self.steady() + self.period
        try:
            self._realtime_periods(publish, next_deadline)
        finally:
            self.realtime.leave()

    def _realtime_periods(self, publish, next_deadline: float) -> None:
        while not self._stop.is_set():
            delay = next_deadline - self.steady()
            if delay > 0:
                time.sleep(delay)
            elif delay < -self.period:
                self.stats.overruns += 1
                next_deadline = self.steady()
            next_deadline += self.period
            with self.lock:
                self._check_watchdog()
                state = self._advance()
            self._publish(publish, state)
            if self.answer_in_process is not None:
                self.answer_in_process(state)
            self.rate.record()
            demoted = self.realtime.check()
            if demoted is not None:
                self.on_realtime_note(demoted, True)

    def _run_lockstep(self, publish) -> None:
        """Supervise lockstep: re-publish while waiting, brake and free-run on timeout.

        The steps themselves happen in :meth:`on_command`, on the thread that
        receives the command, so that a lockstep period costs one DDS round
        trip and no thread hand-off.
        """
        # Every lockstep state is published with the lock held: a state sampled by one
        # thread and published after the lock was let go could leave after a newer one
        # stepped by another (seen on a slowed machine: a re-published state behind the
        # newest by a step, which the supervisor took for a reset of the sim time).
        while not self._stop.is_set():
            with self.lock:
                released = self._release_if_supervisor_gone()
                if released is not None:
                    self._publish(publish, released)
                    continue
                self._check_watchdog()
                if self.braking:
                    self._publish(publish, self._advance())
                    delay = self.period
                else:
                    now = self.steady()
                    if now - self._last_publish_steady >= self.resend_period:
                        self._publish(publish, self.sample())
                        delay = 0.0
                    else:
                        delay = self.resend_period - (now - self._last_publish_steady)
                        if self._last_valid_steady is not None:
                            delay = min(delay, self.command_timeout -
                                        (now - self._last_valid_steady) + 1e-4)
                        self._wake.wait(timeout=max(delay, 1e-4))
                        continue
            if delay > 0.0:
                time.sleep(delay)

    def _publish(self, publish, state: StateSample) -> None:
        publish(state)
        self.stats.published += 1
        self._last_publish_steady = self.steady()
        with self._published_lock:
            self._published_at.append((state.time, self._last_publish_steady))

    # ------------------------------------------------------------ services
    def reset(self, q, qdot, reset_time: bool, clear_faults: bool,
              announce: Callable[[int, float], None] | None = None) -> int:
        """Set the state (validated by the engine; raises ValueError naming the field).

        Returns the reset count (1 for the first). ``announce(count, time)`` is called
        with the lock held, once the state is set and before any state of the new start
        is published (``time``: its sim time), so that an announcement on another topic
        leaves before the first state it announces.
        """
        with self.lock:
            t = 0.0 if reset_time else self.engine.time
            self.engine.reset(q, qdot, time=t)
            if clear_faults:
                self.engine.clear_faults()
            self._command_stamp = None
            self._step_pending = False
            if reset_time:
                self._supervisor_stamp = None  # its progress so far is of the old times
            self._last_publish_steady = -float("inf")  # lockstep: publish the new state now
            self.stats.resets += 1
            if announce is not None:
                announce(self.stats.resets, t)
            self._wake.notify_all()
            return self.stats.resets

    def inject_fault(self, joint_name: str, kind: str, fraction: float, at_time):
        with self.lock:
            return self.engine.inject_fault(joint_name, kind, fraction=fraction, at_time=at_time)
