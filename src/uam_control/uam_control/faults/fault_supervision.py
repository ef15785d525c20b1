"""Feed the fault monitor from the two streams the supervisor sees (no rclpy).

The supervisor learns of a fault only from ``/joint_states`` (positions and
velocities; their effort field is not trusted: a failed drive need not report
its own failure) and ``/effort_command``. The residual update for the state at
``t_k`` needs the command held over ``[t_{k-1}, t_k]``: the command answering
state ``k - 1 - command_lag`` (lag 0 in lockstep, where the simulator steps
only once that command is in; about 1 in realtime, where a command arrives
during the period after its state). The two streams arrive independently, so
states wait in a queue until that command is there.

Lockstep (lag 0): a command is never guessed. With fast-changing efforts (a
steering pulse changes by 10 N per ms) an older command in its place is a
residual of that size, i.e. a false alarm. When the command for an interval
does not come (the controller is silent and the simulator's watchdog brakes,
or it was lost), the monitor is paused and restarted at the next covered state.

Realtime (lag >= 1): which command the simulator held over an interval is
known only to a step or two (it applies a command when it lands; a busy
controller skips states). The latest command stamped at or before the
expected one is taken (within ``max_command_gap``), after a short wait, and
the thresholds grow by ``pairing_margin`` times the command's step change, the
size of the residual a misplaced command makes.

Realtime by arrival (``pair_by_arrival``): when both streams carry their DDS
receive times, the supervisor replays what the simulator did. The simulator
steps the interval ending at state k with the latest command that had reached
it before it stepped, and it received commands about when the supervisor did;
so the command held is the latest one that reached the supervisor before state
k did, skipping those the simulator rejected as stale (stamped more than
``stale_age`` before the newest state that had arrived), and none (the
watchdog braked) when no accepted command came for ``command_timeout``.
In realtime runs commands land 1-5 periods late (up to 20+ under load), so the
stamp rule above misplaces them by that much; by arrival the error is at most
about a period.

A controller stall (no command for longer than the simulator's watchdog
timeout, judged by the supervisor's own receive times) means the simulator
braked meanwhile: the states from the last command before the stall to
``stall_resume`` (0.1 s) after the next one are not fed to the monitor
(``stall_guard``). The margin is that long because a controller that has just
come back from a stall may answer with commands the simulator finds stale (it
keeps braking) for a few more periods. In lockstep (the simulator said so) the simulator waits for each command and
brakes only after its own, much longer, timeout: a stall is then a gap of
:data:`LOCKSTEP_STALL_GUARD`. The same holds in realtime from the very
first command to ``stall_resume`` after it: it jumps from nothing to a full
effort at a time known only to the latency (the simulator may apply it one or
two periods after the supervisor sees it, and a first command can be a 57 N step).

A reset of the robot's state (``/sim/reset``) is not a motion: the node tells
:meth:`FaultSupervision.restart`, which starts the observer again at the new
state, drops the queued states, and does not judge the next ``settle`` s (the
command held across a reset answered the old state: in lockstep the simulator
steps the new state once with the answer to the old one). When the sim time
went back (``reset_time``), the commands stored by stamp are from the old run
and would pair with the new states of the same stamps: they are dropped, once,
by whichever stream goes back first (the commands' stamps going back, or the
restart), so that the new run's commands are kept. (In realtime, where commands
may overtake each other by a few periods, stamps must go back by 0.1 s to count
as a new run; after a shorter rewind the restart alone drops the old commands.)

Faults isolated within ``grouping_window`` of the first are handed over
together: losing both distal actuators of the XYRR robot is one event that
leaves a robot with a controller, two separate events do not.
"""

from __future__ import annotations

import bisect
import math
from collections import deque

import numpy as np

from uam_control.faults.fault_detection import FaultReport
from uam_control.faults.fault_monitor import FaultMonitor
from uam_control.faults.fault_settings import FaultSupervisionSettings

__all__ = ["FaultSupervision", "ARRIVAL_PAIRING_WINDOW", "LOCKSTEP_STALL_GUARD", "MAX_WAIT",
           "STALL_RESUME"]

#: Pairing by arrival: the held commands whose spread widens the thresholds.
ARRIVAL_PAIRING_WINDOW = 5
#: States kept waiting for their command before the interval is skipped (lockstep; 3 in
#: realtime, where a command is taken by stamp after a short wait).
MAX_WAIT = 50
#: s of sim time after a stalled controller's next command that are not judged.
STALL_RESUME = 0.1
#: s of steady time between two commands that count as a stall in lockstep, where the
#: simulator waits for each command (it brakes only after its lockstep_command_timeout,
#: 2 s by default): on a slow or loaded machine gaps of tens of ms are the normal pace,
#: and the realtime stall_guard would leave most of the run unjudged.
LOCKSTEP_STALL_GUARD = 1.0


class FaultSupervision:
    """Pair states with commands, run the monitor, group the reports.

    Parameters
    ----------
    monitor : FaultMonitor
    settings : FaultSupervisionSettings, optional
        Read here:

        ``grouping_window`` (s of sim time);
        ``max_command_gap`` (s; realtime: the oldest command that may stand in for a
        missing one); ``command_lag`` (intervals between a command's stamp and the
        interval it is held over; 0: lockstep);
        ``pair_by_arrival`` (realtime only, ``command_lag > 0``: pair by the DDS receive
        times given to :meth:`on_command` and :meth:`on_state` as ``arrival``, see the
        module docstring); ``sim_max_command_age`` and ``sim_command_timeout`` (s: the
        simulator's staleness rule and watchdog, replayed by ``pair_by_arrival``);
        ``pairing_window`` (pairing by stamp in realtime: how many of the last commands
        may be the one the simulator held; by arrival the error is about a period and
        the spread of the last :data:`ARRIVAL_PAIRING_WINDOW` held commands is used);
        ``pairing_margin`` (the command taken may not be the one held: the fault torque
        it fakes is at most the spread of the last commands; this many times that spread,
        filtered like the residual, is added to the thresholds; 0 in lockstep, where the
        pairing is exact); ``stall_guard`` (s of steady time between two commands'
        receive times that count as a controller stall).
    """

    def __init__(self, monitor: FaultMonitor, settings: FaultSupervisionSettings | None = None):
        settings = settings or FaultSupervisionSettings()
        self.monitor = monitor
        self.settings = settings
        self.grouping_window = float(settings.grouping_window)
        self.max_command_gap = float(settings.max_command_gap)
        self.max_wait = MAX_WAIT
        self._command_times: list[float] = []
        self._commands: dict[float, np.ndarray] = {}
        self._states: deque = deque()
        self._prev_time: float | None = None
        self.stall_guard = float(settings.stall_guard)
        self.stall_resume = STALL_RESUME
        self.stale_age = float(settings.sim_max_command_age)
        self.command_timeout = float(settings.sim_command_timeout)
        self._arrived: deque = deque(maxlen=4000)   # (arrival, effort) of accepted commands
        self._state_arrivals: deque = deque(maxlen=200)  # (arrival, stamp) of states
        self._newest_command_arrival = -math.inf
        self.stale_commands = 0
        self._last_receive: float | None = None
        self._last_stamp: float | None = None
        self.stalls: list[tuple[float, float]] = []  # sim-time windows not monitored
        self.exact = False
        self._pair(int(settings.command_lag), float(settings.pairing_margin))
        self._running = False
        self.paused_samples = 0
        self.gaps = 0
        self.samples = 0
        self._period: float | None = None  # smallest state interval seen
        self.reports: list[FaultReport] = []
        self._group: list[FaultReport] = []
        self._group_start: float | None = None
        self._newest_state: float | None = None    # sim time of the newest state taken
        self._newest_command: float | None = None  # stamp of the newest command taken
        # After a time reset, which stream went back first (see the module docstring).
        self._commands_restarted = False
        self._awaiting_command_restart = False
        self.restarts = 0

    def _pair(self, command_lag: int, pairing_margin: float, window: int | None = None) -> None:
        self.command_lag = command_lag
        self.pairing_margin = pairing_margin
        self.pair_by_arrival = bool(self.settings.pair_by_arrival) and command_lag > 0
        # realtime: the commands that may be in force (the last pairing_window of them)
        if window is None:
            window = (ARRIVAL_PAIRING_WINDOW if self.pair_by_arrival
                      else int(self.settings.pairing_window))
        self._recent: deque = deque(maxlen=max(2, window))
        self._times: deque = deque(maxlen=command_lag + 1)  # last processed stamps
        # How far back a command's stamp must go to be a new run: in lockstep the stamps
        # only increase; in realtime commands may overtake each other by a few periods.
        self._command_rewind = 1e-9 if command_lag == 0 else 0.1

    def pair_exactly(self, exact: bool) -> bool:
        """Pair states and commands exactly (lockstep: each command answers the state
        before it) or as the settings say; returns whether the pairing changed.

        A change drops the states waiting for their commands and starts the observer
        again at the next state (the reports made stay): what was judged under the
        other pairing is not carried over.
        """
        exact = bool(exact) and bool(self.settings.exact_in_lockstep)
        if exact == self.exact:
            return False
        self.exact = exact
        if exact:
            # Each command answers the state before it; the plant may still apply it up to
            # lockstep_delay_cover periods late: any of the last 1 + N may be the one held.
            cover = int(self.settings.lockstep_delay_cover)
            self._pair(0, 1.0 if cover > 0 else 0.0, window=cover + 1)
            self.stall_guard = max(float(self.settings.stall_guard), LOCKSTEP_STALL_GUARD)
        else:
            self._pair(int(self.settings.command_lag), float(self.settings.pairing_margin))
            self.stall_guard = float(self.settings.stall_guard)
        self._states.clear()
        self._running = False
        self._prev_time = None   # the next state starts the observer, as the first did
        return True

    def on_command(self, stamp: float, effort: np.ndarray, received: float | None = None,
                   arrival: float | None = None) -> None:
        """A commanded effort vector (robot order, 0 on unnamed joints) stamped ``stamp``.

        ``received`` is the steady-clock receive time in s (for stall detection);
        ``arrival`` the DDS receive time in s (for ``pair_by_arrival``).
        """
        if self._newest_command is not None and \
                stamp < self._newest_command - self._command_rewind:
            self._command_stream_restarted()
            self._newest_command = stamp
        self._newest_command = stamp if self._newest_command is None else max(
            self._newest_command, stamp)
        if received is not None:
            if self._last_receive is not None and self._last_stamp is not None and \
                    received - self._last_receive > self.stall_guard:
                self.stalls.append((self._last_stamp, stamp + self.stall_resume))
            elif self._last_receive is None and self.command_lag > 0:
                # The first command: until it lands, the simulator holds nothing (or
                # brakes), and when it lands is known only to the latency, while the
                # first command jumps from zero to a full effort.
                self.stalls.append((-math.inf, stamp + self.stall_resume))
            self._last_receive = received
            self._last_stamp = stamp if self._last_stamp is None else max(self._last_stamp,
                                                                           stamp)
        if self.pair_by_arrival and arrival is not None:
            # The simulator's "now" when this command reached it: the newest state that
            # had reached us before it.
            now = None
            for a, t in reversed(self._state_arrivals):
                if a < arrival:
                    now = t
                    break
            if now is not None and now - stamp > self.stale_age:
                self.stale_commands += 1   # the simulator rejected it: not held
            else:
                self._arrived.append((arrival, np.asarray(effort, dtype=float)))
            self._newest_command_arrival = max(self._newest_command_arrival, arrival)
            return  # (pairing by arrival needs no store by stamp)
        if stamp not in self._commands:
            bisect.insort(self._command_times, stamp)
        self._commands[stamp] = np.asarray(effort, dtype=float)
        if len(self._command_times) > 2000:
            for old in self._command_times[:1000]:
                self._commands.pop(old, None)
            del self._command_times[:1000]

    def _purge_commands(self) -> None:
        self._command_times.clear()
        self._commands.clear()

    def _command_stream_restarted(self) -> None:
        """The commands' stamps went back (a reset of the sim time): what is stored is
        from the old run."""
        self._purge_commands()
        self._last_stamp = None
        if self._awaiting_command_restart:
            self._awaiting_command_restart = False   # the restart came first
        else:
            self._commands_restarted = True

    def restart(self, t: float, q, qdot, settle: float = 0.0, since: float | None = None,
                forget_reports: bool = False) -> None:
        """The robot's state was set (a reset): start again from the state at ``t``.

        Parameters
        ----------
        t : float
            Sim time of the state to start from (s); it may be earlier than the states
            taken so far (the sim time was reset).
        q, qdot : array_like, shape (n,)
            That state.
        settle : float
            s of sim time after ``t`` not judged.
        since : float, optional
            Sim time of the reset when it is learnt of after states of the new start were
            taken (a model mismatch flagged since then is forgotten).
        forget_reports : bool
            Also forget the faults reported (the robot was repaired).
        """
        back = self._newest_state is not None and t < self._newest_state
        self._states.clear()
        self._times.clear()
        self._recent.clear()
        if back:
            self.stalls = []
            self._state_arrivals.clear()
            if self._commands_restarted:
                self._commands_restarted = False     # the commands went back first
            else:
                self._purge_commands()
                self._awaiting_command_restart = True
            if self._group_start is not None:
                self._group_start = -math.inf        # hand them over at once
        if forget_reports:
            self.monitor.forget_faults()
            self.reports = []
            self._group, self._group_start = [], None
        self.monitor.detector.restart(since)
        self._start(t, np.asarray(q, dtype=float), np.asarray(qdot, dtype=float))
        self._newest_state = t
        if settle > 0.0:
            self.stalls.append((t, t + settle))
        self.restarts += 1

    def law_switched(self, t: float, settle: float = 0.05) -> None:
        """A new law starts at sim time ``t``: its first command is a step.

        In realtime the step's timing is known only to a few periods, and a step of tens
        of newtons misplaced by two periods is a residual of several: the stretch
        ``(t, t + settle]`` is not judged. (Lockstep pairs exactly: nothing to do.)
        """
        if self.command_lag > 0:
            self.stalls.append((t, t + settle))

    def _in_stall(self, t: float) -> bool:
        while self.stalls and self.stalls[0][1] < t - 1.0:
            self.stalls.pop(0)  # long past
        return any(start < t <= end for start, end in self.stalls)

    def _latest_before(self, stamp: float):
        """The newest command stamped at or before ``stamp``, within max_command_gap."""
        k = bisect.bisect_right(self._command_times, stamp + 1e-9) - 1
        if k < 0 or stamp - self._command_times[k] > self.max_command_gap:
            return None
        return self._commands[self._command_times[k]]

    def _held_by_arrival(self, arrival: float):
        """The accepted command that had reached us last before ``arrival``, or None
        (none yet, or none for ``command_timeout``: the simulator braked)."""
        held = None
        for a, effort in reversed(self._arrived):
            if a < arrival:
                held = (a, effort)
                break
        if held is None or arrival - held[0] > self.command_timeout:
            return None
        return held[1]

    def on_state(self, t: float, q, qdot, arrival: float | None = None) -> list[FaultReport]:
        """Queue a state; process what can be processed; returns new fault reports.

        ``arrival``: the DDS receive time in s (for ``pair_by_arrival``).
        """
        last = self._states[-1][0] if self._states else self._prev_time
        if last is not None and t <= last:
            return []  # a repeated (lockstep re-publication) or older state
        self._newest_state = t
        by_arrival = self.pair_by_arrival and arrival is not None
        if by_arrival:
            self._state_arrivals.append((arrival, t))
        self._states.append((t, np.asarray(q, dtype=float), np.asarray(qdot, dtype=float),
                             arrival))
        new: list[FaultReport] = []
        while self._states:
            t_k, q_k, v_k, a_k = self._states[0]
            if by_arrival and self._prev_time is not None:
                # Wait until the command stream has gone past this state (a command that
                # arrived just before it may still be queued), or for 3 states at most.
                if self._newest_command_arrival < a_k and len(self._states) <= 3:
                    break
                command = self._held_by_arrival(a_k)
                if command is not None and self._in_stall(t_k):
                    command = None
                self._states.popleft()
                new.extend(self._judge(t_k, q_k, v_k, command))
                continue
            if self._prev_time is None:
                self._start(t_k, q_k, v_k)
                self._states.popleft()
                continue
            key = self._times[0] if len(self._times) == self._times.maxlen else None
            command = None if key is None else self._commands.get(key)
            wait = self.max_wait if self.command_lag == 0 else min(self.max_wait, 3)
            if command is None and key is not None and len(self._states) <= wait:
                break  # wait for it
            if command is None and key is not None and self.command_lag > 0:
                command = self._latest_before(key)
            if command is not None and self._in_stall(t_k):
                command = None  # the simulator may have braked: do not judge this interval
            self._states.popleft()
            new.extend(self._judge(t_k, q_k, v_k, command))
        for report in new:
            self.reports.append(report)
            if self._group_start is None:
                self._group_start = report.isolation_time
            self._group.append(report)
        return new

    def _judge(self, t_k, q_k, v_k, command) -> list[FaultReport]:
        """One interval ending at state k, held ``command`` (None: not judged)."""
        if command is None:
            self.paused_samples += 1
            self._running = False
            self._prev_time = t_k
            self._times.append(t_k)
            self._pending_restart = (t_k, q_k, v_k)
            return []
        interval = t_k - self._prev_time
        if self._running and self._period is not None and interval > 1.5 * self._period:
            # States were lost in between: the commands held over the gap are unknown.
            self.gaps += 1
            self._start(t_k, q_k, v_k)
            return []
        if self._period is None or interval < self._period:
            self._period = interval
        if not self._running:
            self._start(*self._pending_restart)
        extra = None
        if self.exact and self.pairing_margin > 0.0 and not self._recent:
            # A plant that applies commands late holds none (zero) before the first.
            self._recent.append(np.zeros_like(np.asarray(command, dtype=float)))
        self._recent.append(command)
        if self.pairing_margin > 0.0 and len(self._recent) > 1:
            # Any of the last few commands may be the one the simulator held: the
            # residual a misplaced one makes is at most their spread.
            recent = np.array(self._recent)
            spread = recent.max(axis=0) - recent.min(axis=0)
            # (the detector multiplies the bound by its margin; the pairing one is ours)
            extra = self.pairing_margin * spread / self.monitor.detector.settings.bound_margin
        reports = self.monitor.update(t_k, q_k, v_k, command, extra)
        self.samples += 1
        self._prev_time = t_k
        self._times.append(t_k)
        return reports

    def _start(self, t, q, qdot) -> None:
        """The observer starts again at ``(t, q, qdot)``; the detector keeps its history
        (after a gap or a pause) unless the caller restarted it (after a reset)."""
        self.monitor.observer.reset(t, q, qdot)
        self._recent.clear()
        self._prev_time = t
        self._times.append(t)
        self._running = True
        self._pending_restart = (t, q, qdot)

    def ready_group(self, t: float) -> list[FaultReport]:
        """Reports whose grouping window has closed at sim time ``t`` (then cleared)."""
        if self._group_start is None or t - self._group_start < self.grouping_window - 1e-9:
            return []
        group, self._group, self._group_start = self._group, [], None
        return group

    @property
    def running(self) -> bool:
        return self._running
