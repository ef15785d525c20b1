"""child_processes: started in a session of their own, stopped by process group with
escalation, none left behind whatever happens to the runner."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from uam_experiments.child_processes import (ChildProcesses, descendants, left_running, run,
                                     snapshot)

from conftest import wait_for

#: A child that ignores SIGINT and SIGTERM (a node stuck the way issue 11 saw them).
STUBBORN = textwrap.dedent("""
    import signal, sys, threading
    signal.signal(signal.SIGINT, lambda *_: print('got SIGINT', flush=True))
    signal.signal(signal.SIGTERM, lambda *_: print('got SIGTERM', flush=True))
    print('ready', flush=True)
    threading.Event().wait()
""")
#: Exits with code 3 on SIGINT.
POLITE = textwrap.dedent("""
    import signal, sys, threading
    signal.signal(signal.SIGINT, lambda *_: sys.exit(3))
    print('ready', flush=True)
    threading.Event().wait(60)
""")
#: Ignores SIGINT and SIGTERM without a word (its stdout may be gone by then).
SILENT = textwrap.dedent("""
    import signal, threading
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    print('ready', flush=True)
    threading.Event().wait()
""")
#: Starts a silent stubborn grandchild in its process group, prints its pid, and exits
#: on SIGINT (leaving the grandchild behind).
PARENT_OF_STUBBORN = textwrap.dedent(f"""
    import subprocess, sys, threading
    grandchild = subprocess.Popen([sys.executable, '-c', {SILENT!r}],
                                  stdout=subprocess.PIPE, text=True)
    assert grandchild.stdout.readline().strip() == 'ready'
    print('grandchild', grandchild.pid, flush=True)
    try:
        threading.Event().wait(60)
    except KeyboardInterrupt:
        sys.exit(0)
""")
#: A runner: starts a stubborn child through ChildProcesses, prints its pid, waits; on
#: SIGINT/SIGTERM exits with 128 + the signal once its children are stopped.
RUNNER = textwrap.dedent(f"""
    import sys, threading, time
    from uam_experiments.child_processes import ChildProcesses, Interrupted
    grace = float(sys.argv[1])
    try:
        with ChildProcesses(sys.argv[2], sigint_grace=grace, sigterm_grace=grace) as kids:
            child = kids.start([sys.executable, '-c', {STUBBORN!r}], 'stubborn')
            deadline = time.monotonic() + 10
            while 'ready' not in child.output() and time.monotonic() < deadline:
                time.sleep(0.01)
            print('child', child.pid, flush=True)
            threading.Event().wait(60)
    except Interrupted as stop:
        print('stopped', child.stopped_with, child.returncode, flush=True)
        sys.exit(stop.exit_code)
""")


def alive(pid: int) -> bool:
    """``pid`` exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except FileNotFoundError:
        return False


def first_pid(text: str, label: str) -> int | None:
    found = re.search(rf"^{label} (\d+)$", text, re.M)
    return int(found.group(1)) if found else None


def start_runner(log, tmp_path, grace):
    """The RUNNER script with a stubborn child (SIGINT grace ``grace`` s), its output in
    ``log``; returns (runner, the child's pid) once the child is up."""
    with open(log, "wb") as out:
        runner = subprocess.Popen([sys.executable, "-c", RUNNER, grace, str(tmp_path)],
                                  stdout=out, stderr=subprocess.STDOUT)
    try:
        assert wait_for(lambda: first_pid(log.read_text(), "child"), 10), log.read_text()
    except AssertionError:
        runner.kill()
        runner.wait(timeout=10)
        raise
    return runner, first_pid(log.read_text(), "child")


@pytest.fixture
def children(tmp_path):
    kids = ChildProcesses(tmp_path, sigint_grace=0.5, sigterm_grace=0.5, handle_signals=False)
    yield kids
    kids.stop_all()


def test_a_child_that_ignores_sigint_and_sigterm_is_killed_within_the_grace(children):
    child = children.start([sys.executable, "-c", STUBBORN], "stubborn")
    assert wait_for(lambda: "ready" in child.output(), 10), child.output()
    started = time.monotonic()
    codes = children.stop(child)
    elapsed = time.monotonic() - started
    assert codes == {"stubborn": -signal.SIGKILL}
    assert child.stopped_with == "SIGKILL"
    assert 1.0 <= elapsed < 3.0, elapsed   # SIGINT 0.5 s, SIGTERM 0.5 s, then at once
    assert "got SIGINT" in child.output() and "got SIGTERM" in child.output()
    assert not alive(child.pid)


def test_a_child_that_exits_on_sigint_reports_its_exit_code_and_gets_nothing_more(children):
    child = children.start([sys.executable, "-c", POLITE], "polite")
    done = children.start([sys.executable, "-c", "import sys; sys.exit(7)"], "done")
    assert wait_for(lambda: "ready" in child.output(), 10), child.output()
    assert wait_for(lambda: done.poll() is not None, 10)
    assert children.stop_all() == {"polite": 3, "done": 7}
    assert child.stopped_with == "SIGINT"
    assert done.stopped_with is None


def test_a_grandchild_left_in_the_group_is_stopped_too(children):
    child = children.start([sys.executable, "-c", PARENT_OF_STUBBORN], "parent")
    assert wait_for(lambda: first_pid(child.output(), "grandchild"), 10), child.output()
    grandchild = first_pid(child.output(), "grandchild")
    assert os.getpgid(grandchild) == child.pgid
    codes = children.stop(child, sigint_grace=2.0)
    assert codes == {"parent": 0}          # the child itself left on SIGINT ...
    assert child.stopped_with == "SIGKILL"  # ... but its group was not empty
    assert wait_for(lambda: not alive(grandchild), 5)


def test_the_runners_own_sigint_or_sigterm_stops_its_children(tmp_path):
    for sig in (signal.SIGINT, signal.SIGTERM):
        log = tmp_path / f"runner_{sig.name}.log"
        runner, child = start_runner(log, tmp_path, grace="0.3")
        try:
            runner.send_signal(sig)
            assert runner.wait(timeout=10) == 128 + sig, log.read_text()
        finally:
            runner.kill()
            runner.wait(timeout=10)
        assert f"stopped SIGKILL {-signal.SIGKILL}" in log.read_text()
        assert not alive(child)


def test_a_second_sigint_while_stopping_skips_the_grace(tmp_path):
    log = tmp_path / "runner.log"
    runner, child = start_runner(log, tmp_path, grace="60")
    try:
        runner.send_signal(signal.SIGINT)
        # the child's own log says when the runner has begun stopping it
        assert wait_for(lambda: "got SIGINT" in (tmp_path / "stubborn.log").read_text(), 10)
        started = time.monotonic()
        runner.send_signal(signal.SIGINT)
        assert runner.wait(timeout=10) == 128 + signal.SIGINT, log.read_text()
        assert time.monotonic() - started < 5.0   # not the 60 s grace
    finally:
        runner.kill()
        runner.wait(timeout=10)
    assert not alive(child)


def test_children_of_a_runner_killed_with_sigkill_die_with_it(tmp_path):
    log = tmp_path / "runner.log"
    runner, child = start_runner(log, tmp_path, grace="60")
    runner.kill()          # no clean-up in the runner: the parent-death signal
    runner.wait(timeout=10)
    assert wait_for(lambda: not alive(child), 5)


def test_children_still_running_at_interpreter_exit_are_stopped(tmp_path):
    script = textwrap.dedent(f"""
        import sys, time
        from uam_experiments.child_processes import ChildProcesses
        kids = ChildProcesses(sys.argv[1], sigint_grace=0.3, sigterm_grace=0.3,
                              parent_death_signal=None)   # only the exit hook
        child = kids.start([sys.executable, '-c', {STUBBORN!r}], 'stubborn')
        print('child', child.pid, flush=True)
        deadline = time.monotonic() + 10
        while 'ready' not in child.output() and time.monotonic() < deadline:
            time.sleep(0.01)
    """)
    out = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True,
                         text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    assert not alive(first_pid(out.stdout, "child"))


def test_run_stops_a_command_that_overruns_its_timeout(tmp_path):
    before = snapshot()
    started = time.monotonic()
    with pytest.raises(TimeoutError, match="stopped with SIGKILL"):
        run([sys.executable, "-c", STUBBORN], timeout=0.5, name="stubborn",
            log_path=tmp_path / "stubborn.log", sigint_grace=0.3)
    assert time.monotonic() - started < 5.0
    assert left_running(before, grace=0.0) == []


def test_run_returns_the_exit_code_of_a_command_that_ends(tmp_path):
    child = run([sys.executable, "-c", "print('hi'); raise SystemExit(4)"], timeout=30,
                log_path=tmp_path / "out.log")
    assert child.returncode == 4 and child.stopped_with is None
    assert child.output().strip() == "hi"


def test_left_running_names_a_new_process_and_forgets_one_that_exits_in_its_grace():
    before = snapshot()
    lingering = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(0.3)"])
    stuck = subprocess.Popen([sys.executable, "-c", STUBBORN], stdout=subprocess.DEVNULL)
    try:
        left = left_running(before, grace=2.0)
        assert [p.pid for p in left] == [stuck.pid]
        assert "import signal" in left[0].command
    finally:
        stuck.kill()
        stuck.wait(timeout=10)
        lingering.wait(timeout=10)
    assert left_running(before, grace=0.0) == []   # zombies reaped or not: not running


def test_left_running_finds_an_orphan_by_the_process_group_it_was_started_in(children):
    # The child double-forks: its grandchild is re-parented away from this process, so
    # only its process group (the child's, started here) still ties it to the test.
    before = snapshot()
    child = children.start([sys.executable, "-c", textwrap.dedent(f"""
        import subprocess, sys
        g = subprocess.Popen([sys.executable, '-c', {SILENT!r}], stdout=subprocess.PIPE)
        g.stdout.readline()
        print('grandchild', g.pid, flush=True)
    """)], "double_fork")
    assert wait_for(lambda: child.poll() is not None, 10), child.output()
    grandchild = first_pid(child.output(), "grandchild")
    assert grandchild not in {p.pid for p in descendants()}
    assert [p.pid for p in left_running(before, grace=0.0)] == [grandchild]
    children.stop(child)
    assert wait_for(lambda: not alive(grandchild), 5)


def test_a_test_that_leaves_a_process_running_fails_naming_it(tmp_path):
    # The suite's own autouse fixture (tests/conftest.py), in a pytest run of its own.
    from conftest import REPO
    (tmp_path / "conftest.py").write_text(textwrap.dedent(f"""
        import importlib.util
        spec = importlib.util.spec_from_file_location("suite_conftest",
                                                      {str(REPO / 'tests' / 'conftest.py')!r})
        suite = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(suite)
        nothing_left_running = suite.nothing_left_running
    """))
    (tmp_path / "test_leak.py").write_text(textwrap.dedent("""
        import subprocess, sys
        def test_leaks():
            subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])
        def test_cleans_up():
            subprocess.run([sys.executable, '-c', 'pass'], check=True)
    """))
    before = snapshot()
    out = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q",
                          "-c", "/dev/null", str(tmp_path)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, out.stdout + out.stderr
    # (an error at the test's teardown; its body had passed)
    assert "ERROR at teardown of test_leaks" in out.stdout, out.stdout
    assert "2 passed, 1 error" in out.stdout, out.stdout
    assert re.search(r"the test left 1 process\(es\) running \(now killed\): pid \d+ "
                     r"\(\S*python -c import time; time\.sleep\(120\)", out.stdout), out.stdout
    assert left_running(before, grace=2.0) == []   # and it was killed
