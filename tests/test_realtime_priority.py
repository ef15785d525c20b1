"""SCHED_FIFO goes to the control thread only, and leaves it when the thread exceeds its budget."""

import os
import subprocess
import sys
import textwrap

import pytest

from uam_sim.realtime_priority import RealtimeThread

PROBE = textwrap.dedent("""
    import os, sys, threading, time
    from uam_sim.realtime_priority import RealtimeThread, ensure_normal_scheduler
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
    from uam_sim import realtime_priority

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
    from uam_sim import realtime_priority
    calls = []
    monkeypatch.setattr(realtime_priority.os, "sched_setscheduler",
                        lambda pid, policy, param: calls.append(policy))
    clocks = FakeClocks()
    rt = RealtimeThread(50, budget=budget, window=1.0, steady=lambda: clocks.wall,
                        cpu=lambda: clocks.cpu)
    rt.enter()
    return rt, clocks, calls


def test_a_thread_within_its_budget_keeps_fifo(monkeypatch):
    rt, clocks, calls = fake_thread(monkeypatch, budget=0.8)
    for _ in range(5):
        clocks.wall += 1.0
        clocks.cpu += 0.5
        assert rt.check() is None
    assert rt.state == "fifo" and calls == [FIFO]
    assert rt.measured_share == pytest.approx(0.5)


def test_a_thread_over_its_budget_for_a_window_returns_to_the_normal_scheduler(monkeypatch):
    rt, clocks, calls = fake_thread(monkeypatch, budget=0.8)
    clocks.wall, clocks.cpu = 0.5, 0.5     # busy, but less than a window: not judged yet
    assert rt.check() is None and rt.state == "fifo"
    clocks.wall, clocks.cpu = 1.0, 0.95
    warning = rt.check()
    assert rt.state == "demoted" and calls == [FIFO, OTHER]
    assert "95% of a core" in warning and "budget 80%" in warning
    clocks.wall, clocks.cpu = 5.0, 4.9     # once demoted, it stays so and says nothing more
    assert rt.check() is None and calls == [FIFO, OTHER]
