"""The benchmark leaves nothing running: a realtime configuration that fails stops its
stack before the next one starts (issue 11: sim_node and controller_node stayed at
SCHED_FIFO 50 through the rest of `make bench`)."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

from uam_experiments.child_processes import descendants

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import common  # noqa: E402
import realtime_loop  # noqa: E402

#: Stands in for a node: says it is up and ignores SIGINT and SIGTERM, as the stuck
#: nodes did; the recorder's stand-in exits at once instead.
STUB = textwrap.dedent("""
    import signal, sys, threading
    name = sys.argv[1]
    if name == 'recorder_node':
        sys.exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    print(name, 'is up', flush=True)
    threading.Event().wait()
""")


@pytest.mark.parametrize("layout", ["separate", "composed"])
def test_a_realtime_configuration_that_fails_stops_its_stuck_stack(tmp_path, monkeypatch,
                                                                   layout):
    stub = tmp_path / "stub.py"
    stub.write_text(STUB)

    def fake_executable(package, name):
        wrapper = tmp_path / name
        wrapper.write_text(f"#!/bin/sh\nexec {sys.executable} {stub} {name} \"$@\"\n")
        wrapper.chmod(0o755)
        return str(wrapper)
    monkeypatch.setattr(realtime_loop, "executable", fake_executable)
    children = common.Children(tmp_path / "logs")
    children.sigint_grace = children.sigterm_grace = 0.3
    with pytest.raises(RuntimeError, match="recorder_node.* exited"):
        realtime_loop.run(children, seconds=1.0, realtime_priority=0, layout=layout)
    assert children.running() == []
    assert [p for p in descendants() if str(tmp_path) in p.command] == []
    assert children.children == []   # stopped, and forgotten
