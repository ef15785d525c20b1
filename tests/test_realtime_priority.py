"""realtime_priority puts every thread of a node's process under SCHED_FIFO, or says why not."""

import os
import subprocess
import sys
import textwrap

import pytest

PROBE = textwrap.dedent("""
    import os, sys, threading, time
    from uam_sim.realtime_priority import apply_realtime_priority
    early = threading.Thread(target=time.sleep, args=(10,), daemon=True)
    early.start()                       # a thread that exists before (like DDS's)
    applied, message = apply_realtime_priority(int(sys.argv[1]))
    late = []
    t = threading.Thread(target=lambda: late.append(os.sched_getscheduler(0)))
    t.start(); t.join()                  # a thread started after (like the sim loop)
    policies = set()
    for tid in os.listdir('/proc/self/task'):
        try:
            policies.add(os.sched_getscheduler(int(tid)))
        except ProcessLookupError:
            pass                         # the joined thread, not yet reaped
    print(applied, sorted(policies), late, os.sched_getparam(0).sched_priority)
    print(message)
""")


def _probe(priority: int, preexec=None):
    out = subprocess.run([sys.executable, "-c", PROBE, str(priority)], capture_output=True,
                         text=True, timeout=30, preexec_fn=preexec)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def _can_use_fifo() -> bool:
    try:
        os.sched_get_priority_max(os.SCHED_FIFO)
        probe = subprocess.run([sys.executable, "-c",
                                "import os; os.sched_setscheduler(0, os.SCHED_FIFO, "
                                "os.sched_param(1))"], capture_output=True, timeout=30)
        return probe.returncode == 0
    except OSError:
        return False


@pytest.mark.timeout(60)
def test_priority_zero_leaves_the_normal_scheduler():
    first, message = _probe(0)
    assert first.startswith("False")
    assert f"[{os.SCHED_OTHER}]" in first
    assert message == ""


@pytest.mark.timeout(60)
@pytest.mark.skipif(not _can_use_fifo(), reason="this machine refuses SCHED_FIFO")
def test_every_thread_before_and_after_gets_fifo_at_the_priority():
    first, message = _probe(42)
    assert first == f"True [{os.SCHED_FIFO}] [{os.SCHED_FIFO}] 42"
    assert "SCHED_FIFO priority 42" in message


def test_refusal_is_reported_and_changes_nothing(monkeypatch):
    # What an unprivileged user gets (no CAP_SYS_NICE, RLIMIT_RTPRIO 0): EPERM.
    from uam_sim import realtime_priority

    def refuse(*_):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(realtime_priority.os, "sched_setscheduler", refuse)
    before = os.sched_getscheduler(0)
    applied, message = realtime_priority.apply_realtime_priority(42)
    assert not applied
    assert "refused" in message and "normal scheduler" in message
    assert os.sched_getscheduler(0) == before
