"""Child processes that are never left behind (no rclpy).

Every runner, benchmark and test that starts nodes starts them through
:class:`ChildProcesses`:

* each child runs in a session (and so a process group) of its own, so that a
  Ctrl-C at the terminal reaches only the runner, which then stops the children in
  its own order, and so that a stop reaches whatever the child started too;
* each child gets a parent-death signal (Linux ``PR_SET_PDEATHSIG``, SIGKILL by
  default): if the runner dies without cleaning up (SIGKILL, a crash), the kernel
  ends the child;
* :meth:`ChildProcesses.stop` escalates SIGINT -> grace -> SIGTERM -> grace ->
  SIGKILL, to the whole process group, and waits until the group is empty; a
  second SIGINT or SIGTERM of the runner while it stops skips to SIGKILL;
* used as a context manager, it turns SIGINT, SIGTERM and SIGHUP of the runner
  into :class:`Interrupted` (a ``KeyboardInterrupt``), so that ``finally`` blocks
  and the manager's exit run; an ``atexit`` hook stops whatever is still running
  when the interpreter exits.

:func:`process_table`, :func:`descendants` and :func:`group_members` list
processes from ``/proc``, for tests that check nothing was left running.

The parent-death signal is sent when the *thread* that started the child exits:
start children from a thread that lives as long as they should (the main thread).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import signal
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

#: Seconds a child has to exit after SIGINT before it gets SIGTERM.
SIGINT_GRACE = 5.0
#: Seconds after SIGTERM before SIGKILL.
SIGTERM_GRACE = 2.0
#: Seconds to wait for a SIGKILLed group to disappear (a process in uninterruptible
#: sleep dies only when the sleep ends).
SIGKILL_WAIT = 5.0
#: Poll period of the waits, s.
POLL = 0.01

_PR_SET_PDEATHSIG = 1
try:
    # Resolved here, in the parent: a forked child must not load libraries (another
    # thread may have held the loader's lock at the fork).
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _prctl = None

#: Process groups started by any ChildProcesses of this process.
_started_groups: set[int] = set()
#: Every ChildProcesses of this process, for the exit hook (kept, not weak: a manager
#: dropped while its children run must still stop them).
_managers: "list[ChildProcesses]" = []


class Interrupted(KeyboardInterrupt):
    """The runner got SIGINT, SIGTERM or SIGHUP while it managed children.

    Attributes
    ----------
    signum : int
        The signal; ``exit_code`` is the shell's 128 + signum.
    """

    def __init__(self, signum: int):
        super().__init__(f"{signal.Signals(signum).name}")
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


@dataclass(frozen=True)
class ProcessInfo:
    """One line of the process table (from ``/proc/PID/stat``)."""

    pid: int
    ppid: int
    pgid: int
    state: str
    start_ticks: int
    command: str

    @property
    def key(self) -> tuple[int, int]:
        """(pid, start time): a pid that was reused is another process."""
        return (self.pid, self.start_ticks)

    @property
    def alive(self) -> bool:
        """Not a zombie (a zombie has exited and only waits to be reaped)."""
        return self.state not in ("Z", "X")

    def __str__(self) -> str:
        return f"pid {self.pid} ({self.command}, state {self.state}, pgid {self.pgid})"


def _read_process(pid: int, with_command: bool = True) -> ProcessInfo | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return None
    comm_end = stat.rfind(")")
    fields = stat[comm_end + 2:].split()
    command = ""
    if with_command:
        try:
            raw = Path(f"/proc/{pid}/cmdline").read_bytes()
            command = raw.replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            pass
    command = command or stat[stat.find("(") + 1:comm_end]
    return ProcessInfo(pid=pid, ppid=int(fields[1]), pgid=int(fields[2]), state=fields[0],
                       start_ticks=int(fields[19]), command=command[:200])


def process_table(with_commands: bool = True) -> dict[int, ProcessInfo]:
    """Every process visible in ``/proc``, by pid (``command``: the command line, or
    only the executable's name without ``with_commands``)."""
    table = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            info = _read_process(int(entry), with_commands)
            if info is not None:
                table[info.pid] = info
    return table


def descendants(pid: int | None = None, table: Mapping[int, ProcessInfo] | None = None,
                include_zombies: bool = False) -> list[ProcessInfo]:
    """Children of ``pid`` (default: this process), their children, and so on.

    A process whose parent died is re-parented (to init or a subreaper) and is no longer
    found here: :func:`group_members` finds it by its process group.
    """
    pid = os.getpid() if pid is None else pid
    table = process_table() if table is None else table
    children: dict[int, list[ProcessInfo]] = {}
    for info in table.values():
        children.setdefault(info.ppid, []).append(info)
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), ()):
            found.append(child)
            todo.append(child.pid)
    return [p for p in found if include_zombies or p.alive]


def group_members(pgids: Iterable[int], table: Mapping[int, ProcessInfo] | None = None,
                  include_zombies: bool = False) -> list[ProcessInfo]:
    """The processes whose process group is one of ``pgids``."""
    pgids = set(pgids)
    table = process_table() if table is None else table
    return [p for p in table.values() if p.pgid in pgids and (include_zombies or p.alive)]


def started_groups() -> set[int]:
    """Process groups started by :class:`ChildProcesses` in this process so far."""
    return set(_started_groups)


def snapshot() -> set[tuple[int, int]]:
    """Keys of the live processes this process answers for: its descendants and the
    members of every process group it started through :class:`ChildProcesses`."""
    table = process_table(with_commands=False)
    return {p.key for p in descendants(table=table) + group_members(started_groups(), table)}


def left_running(before: set[tuple[int, int]], grace: float) -> list[ProcessInfo]:
    """The processes of :func:`snapshot` that were not in ``before`` and are still alive
    after up to ``grace`` s (processes on their way out get that long to go)."""
    deadline = time.monotonic() + grace
    while True:
        table = process_table()
        ours = descendants(table=table) + group_members(started_groups(), table)
        new = {p.key: p for p in ours if p.key not in before}
        if not new or time.monotonic() >= deadline:
            return sorted(new.values(), key=lambda p: p.pid)
        time.sleep(5 * POLL)


def _group_alive(pgid: int) -> bool:
    # Cheap first: the leader's own entry. Only when it is gone scan for the rest.
    leader = _read_process(pgid, with_command=False)
    if leader is not None and leader.alive and leader.pgid == pgid:
        return True
    return bool(group_members([pgid], process_table(with_commands=False)))


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


class Child(subprocess.Popen):
    """A child process: a ``Popen`` with a name, its log file and how it was stopped.

    Attributes
    ----------
    name : str
    log_path : Path or None
        Its stdout and stderr, if they went to a file.
    pgid : int
        Its process group (= its pid: it leads a session of its own).
    stopped_with : str or None
        The last signal :meth:`ChildProcesses.stop` had to send (``"SIGINT"``,
        ``"SIGTERM"``, ``"SIGKILL"``), None if it exited by itself.
    """

    name: str = ""
    log_path: Path | None = None
    pgid: int = 0
    stopped_with: str | None = None

    _gone: bool = False

    def running(self) -> bool:
        """Its process group still has a live process (the child or what it started)."""
        if self._gone:
            return False
        if self.poll() is None or _group_alive(self.pgid):
            return True
        # While the group has members its id stays taken; once it is empty the id may
        # go to an unrelated process: never look (or signal) again.
        self._gone = True
        return False

    def output(self) -> str:
        """Its log so far ("" if it has none)."""
        if self.log_path is None or not Path(self.log_path).exists():
            return ""
        return Path(self.log_path).read_text(errors="replace")


class ChildProcesses:
    """Processes started by one runner, benchmark or test; none outlives it.

    Parameters
    ----------
    log_dir : path, optional
        Where ``NAME.log`` of each child goes (its stdout and stderr); without it and
        without ``log_path`` in :meth:`start`, children write to this process's stdout.
    sigint_grace, sigterm_grace : float
        Seconds after SIGINT, then after SIGTERM, before the next signal.
    parent_death_signal : int or None
        What the kernel sends a child when this process dies without stopping it (None:
        nothing).
    handle_signals : bool
        As a context manager, turn SIGINT, SIGTERM and SIGHUP into :class:`Interrupted`
        (main thread only; the previous handlers come back on exit).

    Examples
    --------
    >>> with ChildProcesses("log") as children:               # doctest: +SKIP
    ...     sim = children.start(["sim_node", "--ros-args"], name="sim_node")
    ...     ...
    ... # here sim_node and everything in its process group are gone
    """

    def __init__(self, log_dir: str | os.PathLike | None = None, *,
                 sigint_grace: float = SIGINT_GRACE, sigterm_grace: float = SIGTERM_GRACE,
                 parent_death_signal: int | None = signal.SIGKILL,
                 handle_signals: bool = True):
        self.log_dir = Path(log_dir) if log_dir is not None else None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        self.sigint_grace = sigint_grace
        self.sigterm_grace = sigterm_grace
        self.parent_death_signal = parent_death_signal
        self.handle_signals = handle_signals
        self.children: list[Child] = []
        self._saved_handlers: dict[int, object] = {}
        self._hurry = threading.Event()
        self._lock = threading.RLock()
        _managers.append(self)

    # ------------------------------------------------------------------ start
    def start(self, argv: Sequence, name: str | None = None, *, env: Mapping | None = None,
              log_path: str | os.PathLike | None = None, nice: int = 0,
              cwd: str | os.PathLike | None = None) -> Child:
        """Start ``argv`` in a new session, with the parent-death signal set.

        Parameters
        ----------
        argv : sequence
            Program and arguments (converted with ``str``).
        name : str, optional
            For logs and :meth:`stop` results (default: the program's file name).
        env : mapping, optional
            Added to this process's environment (``PYTHONUNBUFFERED=1`` is set so that
            logs are complete up to a crash).
        log_path : path, optional
            Default ``log_dir/NAME.log``.
        nice : int
            Niceness increment of the child.
        """
        argv = [str(a) for a in argv]
        name = name or Path(argv[0]).name
        if log_path is None and self.log_dir is not None:
            log_path = self.log_dir / f"{name}.log"
        full_env = dict(os.environ)
        full_env.setdefault("PYTHONUNBUFFERED", "1")
        full_env.update({k: str(v) for k, v in (env or {}).items()})
        parent = os.getpid()
        death = self.parent_death_signal

        def in_child() -> None:  # after fork, before exec; the session is new already
            if death is not None and _prctl is not None:
                _prctl(_PR_SET_PDEATHSIG, int(death), 0, 0, 0)
                if os.getppid() != parent:  # the parent died before prctl took effect
                    os.kill(os.getpid(), int(death))
            if nice:
                os.nice(nice)

        out = open(log_path, "wb") if log_path is not None else None
        try:
            with self._lock:
                child = Child(argv, stdout=out, stderr=subprocess.STDOUT if out else None,
                              env=full_env, cwd=cwd, start_new_session=True,
                              preexec_fn=in_child)
                child.name = name
                child.log_path = Path(log_path) if log_path is not None else None
                child.pgid = child.pid
                self.children.append(child)
                _started_groups.add(child.pgid)
        finally:
            if out is not None:
                out.close()  # the child has its own descriptor
        return child

    def by_name(self, name: str) -> Child | None:
        """The last child started as ``name``."""
        return next((c for c in reversed(self.children) if c.name == name), None)

    def running(self) -> list[Child]:
        """Children whose process group still has a live process."""
        return [c for c in self.children if c.running()]

    # ------------------------------------------------------------------- stop
    def stop(self, *children: Child | str, sigint_grace: float | None = None,
             sigterm_grace: float | None = None) -> dict[str, int | None]:
        """Stop ``children`` together (all of them if none is given) and wait for them.

        Each process group gets SIGINT; a group with a live process after
        ``sigint_grace`` s gets SIGTERM, after ``sigterm_grace`` more SIGKILL. A second
        SIGINT or SIGTERM of this process while it waits skips to SIGKILL.

        Returns
        -------
        dict
            ``{name: exit code}`` of each child (negative: the signal that ended it;
            None only if even SIGKILL did not end it within :data:`SIGKILL_WAIT`).
        """
        with self._lock:
            targets = [self.by_name(c) if isinstance(c, str) else c for c in children] \
                if children else list(self.children)
            targets = [c for c in targets if c is not None]
        sigint_grace = self.sigint_grace if sigint_grace is None else sigint_grace
        sigterm_grace = self.sigterm_grace if sigterm_grace is None else sigterm_grace
        restore = self._hurry_on_signals()
        try:
            pending = [c for c in targets if c.running()]
            for sig, wait in ((signal.SIGINT, sigint_grace), (signal.SIGTERM, sigterm_grace),
                              (signal.SIGKILL, SIGKILL_WAIT)):
                if not pending:
                    break
                if self._hurry.is_set() and sig != signal.SIGKILL:
                    continue
                for child in pending:
                    _signal_group(child.pgid, sig)
                    child.stopped_with = sig.name
                pending = self._wait_gone(pending, wait, interruptible=sig != signal.SIGKILL)
        finally:
            restore()
        return {c.name: c.returncode for c in targets}

    def stop_all(self) -> dict[str, int | None]:
        """Stop every child (see :meth:`stop`)."""
        return self.stop()

    def _wait_gone(self, children: list[Child], timeout: float,
                   interruptible: bool) -> list[Child]:
        deadline = time.monotonic() + timeout
        while True:
            pending = [c for c in children if c.running()]
            if not pending or time.monotonic() >= deadline or \
                    (interruptible and self._hurry.is_set()):
                return pending
            self._hurry.wait(POLL) if interruptible else time.sleep(POLL)

    def _hurry_on_signals(self):
        """While stopping, SIGINT/SIGTERM of this process mean: SIGKILL now."""
        self._hurry.clear()
        if threading.current_thread() is not threading.main_thread():
            return lambda: None
        saved = {}

        def hurry(*_):
            self._hurry.set()
        for number in (signal.SIGINT, signal.SIGTERM):
            try:
                saved[number] = signal.signal(number, hurry)
            except (ValueError, OSError):
                pass

        def restore():
            for number, handler in saved.items():
                signal.signal(number, handler if handler is not None else signal.SIG_DFL)
        return restore

    # ------------------------------------------------------- context manager
    def __enter__(self) -> "ChildProcesses":
        if self.handle_signals and threading.current_thread() is threading.main_thread():
            def interrupted(signum, _frame):
                raise Interrupted(signum)
            for number in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                previous = signal.getsignal(number)
                if previous is signal.SIG_IGN:  # e.g. nohup: keep ignoring it
                    continue
                self._saved_handlers[number] = signal.signal(number, interrupted)
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.stop_all()
        finally:
            for number, handler in self._saved_handlers.items():
                signal.signal(number, handler if handler is not None else signal.SIG_DFL)
            self._saved_handlers.clear()


@atexit.register
def _stop_everything_at_exit() -> None:
    for manager in list(_managers):
        if manager.running():
            manager.stop_all()


def run(argv: Sequence, timeout: float, name: str | None = None, *,
        log_path: str | os.PathLike | None = None, env: Mapping | None = None,
        sigint_grace: float = SIGINT_GRACE) -> Child:
    """Run ``argv`` to its end like ``subprocess.run``, but stop it (and its group) with
    the escalation of :meth:`ChildProcesses.stop` on a timeout or an exception.

    Returns
    -------
    Child
        Exited; ``returncode`` is its exit code, ``stopped_with`` says whether it had to
        be stopped (after a timeout: ``TimeoutError`` is raised after the stop).

    Raises
    ------
    TimeoutError
        It did not end within ``timeout`` s (it has been stopped).
    """
    with ChildProcesses(handle_signals=False, sigint_grace=sigint_grace) as children:
        child = children.start(argv, name, env=env, log_path=log_path)
        try:
            child.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            children.stop(child)
            raise TimeoutError(f"{child.name} did not end within {timeout} s; stopped with "
                               f"{child.stopped_with}") from None
    return child
