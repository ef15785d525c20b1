"""SCHED_FIFO goes to the control thread only, and leaves it when the thread exceeds its budget."""

import os
import subprocess
import sys
import textwrap

import pytest

from uam_common.realtime_priority import RealtimeThread

PROBE = textwrap.dedent("""
    import os, sys, threading, time
    from uam_common.realtime_priority import RealtimeThread, ensure_normal_scheduler
    early = threading.Thread(target=time.sleep, args=(10,), daemon=True)
    early.start()                       # a thread that exists before (like DDS's)
    result = {}
    def control():
        rt = RealtimeThread(int(sys.argv[1]))
        result["message"] = rt.enter()
        result["state"] = rt.state
        result["control"] = os.sched_getscheduler(0)
        result["priority"] = os.sched_getparam(0).sched_priority
        inherited = []
        worker = threading.Thread(target=lambda: (inherited.append(os.sched_getscheduler(0)),
                                                  ensure_normal_scheduler(),
                                                  inherited.append(os.sched_getscheduler(0))))
        worker.start(); worker.join()
        result["worker"] = inherited
    t = threading.Thread(target=control); t.start(); t.join()
    print(result["state"], result["control"], result["priority"], result["worker"],
          os.sched_getscheduler(0), os.sched_getscheduler(early.native_id))
    print(result["message"])
""")


def _probe(priority: int):
    out = subprocess.run([sys.executable, "-c", PROBE, str(priority)], capture_output=True,
                         text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def can_use_fifo() -> bool:
    try:
        probe = subprocess.run([sys.executable, "-c",
                                "import os; os.sched_setscheduler(0, os.SCHED_FIFO, "
                                "os.sched_param(1))"], capture_output=True, timeout=30)
        return probe.returncode == 0
    except OSError:
        return False


FIFO = os.SCHED_FIFO
OTHER = os.SCHED_OTHER


@pytest.mark.timeout(60)
def test_priority_zero_leaves_every_thread_under_the_normal_scheduler():
    first, message = _probe(0)
    assert first == f"normal {OTHER} 0 [{OTHER}, {OTHER}] {OTHER} {OTHER}"
    assert message == ""


@pytest.mark.timeout(60)
@pytest.mark.skipif(not can_use_fifo(), reason="this machine refuses SCHED_FIFO")
def test_only_the_control_thread_gets_fifo_and_a_worker_it_starts_can_leave_it():
    first, message = _probe(42)
    # control thread FIFO 42; its worker inherits FIFO and leaves it; main and an
    # earlier thread stay normal
    assert first == f"fifo {FIFO} 42 [{FIFO}, {OTHER}] {OTHER} {OTHER}"
    assert "SCHED_FIFO priority 42" in message


def test_refusal_is_reported_and_changes_nothing(monkeypatch):
    # What an unprivileged user gets (no CAP_SYS_NICE, RLIMIT_RTPRIO 0): EPERM.
    from uam_common import realtime_priority

    def refuse(*_):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(realtime_priority.os, "sched_setscheduler", refuse)
    before = os.sched_getscheduler(0)
    rt = RealtimeThread(42)
    message = rt.enter()
    assert rt.state == "refused"
    assert "refused" in message and "normal scheduler" in message
    assert os.sched_getscheduler(0) == before
    assert rt.check() is None


class FakeClocks:
    def __init__(self):
        self.wall = 0.0
        self.cpu = 0.0


def fake_thread(monkeypatch, budget):
    """A RealtimeThread on fake clocks: its sleeps advance the wall clock."""
    from uam_common import realtime_priority
    calls = []
    monkeypatch.setattr(realtime_priority.os, "sched_setscheduler",
                        lambda pid, policy, param: calls.append(policy))
    clocks = FakeClocks()
    sleeps = []

    def sleep(seconds):
        sleeps.append(seconds)
        clocks.wall += seconds
    rt = RealtimeThread(50, budget=budget, window=1.0, steady=lambda: clocks.wall,
                        cpu=lambda: clocks.cpu, sleep=sleep, horizon=0.02)
    rt.enter()
    return rt, clocks, calls, sleeps


def run_periods(rt, clocks, period, work, seconds):
    """Periods of ``work`` s of CPU each, sleeping to the next deadline when there is time."""
    end = clocks.wall + seconds
    warnings = []
    while clocks.wall < end and rt.state == "fifo":
        start = clocks.wall
        clocks.wall += work
        clocks.cpu += work
        warning = rt.check()
        if warning:
            warnings.append(warning)
        idle = period - (clocks.wall - start)
        if idle > 0:
            clocks.wall += idle
    return warnings


def test_a_thread_within_its_budget_keeps_fifo_and_is_never_paced(monkeypatch):
    rt, clocks, calls, sleeps = fake_thread(monkeypatch, budget=0.8)
    assert run_periods(rt, clocks, period=0.001, work=0.0005, seconds=5.0) == []
    assert rt.state == "fifo" and calls == [FIFO] and sleeps == []
    assert rt.measured_share == pytest.approx(0.5, abs=0.02)


def test_a_loop_that_overruns_is_paced_to_its_budget_at_once(monkeypatch):
    # 3 ms of work per 1 ms period: without pacing a core would be taken whole.
    rt, clocks, calls, sleeps = fake_thread(monkeypatch, budget=0.8)
    run_periods(rt, clocks, period=0.001, work=0.003, seconds=0.5)
    assert rt.state == "fifo" and sleeps              # not a whole window yet: paced only
    assert clocks.cpu / clocks.wall <= 0.8 + 0.01     # the rest got a fifth of the core


def test_a_thread_paced_through_a_window_returns_to_the_normal_scheduler(monkeypatch):
    rt, clocks, calls, sleeps = fake_thread(monkeypatch, budget=0.8)
    warnings = run_periods(rt, clocks, period=0.001, work=0.003, seconds=5.0)
    assert rt.state == "demoted" and calls == [FIFO, OTHER]
    assert 1.0 <= clocks.wall <= 1.1                  # after one window
    (warning,) = warnings
    assert "needed 100% of a core" in warning and "budget 80%" in warning
    assert rt.check() is None                         # once demoted, it says nothing more
