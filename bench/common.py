"""Shared pieces of the benchmark scripts: isolated domains, processes, statistics."""

from __future__ import annotations

import json
import os
import random
import time
from pathlib import Path

import numpy as np

from uam_experiments.child_processes import ChildProcesses

REPO = Path(__file__).resolve().parents[1]
INSTALL = Path(os.environ.get("UAM_INSTALL_DIR", REPO / "install"))


def executable(package: str, name: str) -> str:
    return str(INSTALL / package / "lib" / package / name)


def isolate() -> int:
    """Give this benchmark its own ROS domain (children inherit it)."""
    domain = int(os.environ.get("UAM_BENCH_DOMAIN", random.randint(120, 200)))
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return domain


class Children(ChildProcesses):
    """Processes started by a benchmark (:class:`uam_experiments.child_processes.ChildProcesses`):
    each in a session of its own with a parent-death signal, stopped SIGINT -> SIGTERM
    -> SIGKILL by process group; as a context manager a SIGINT or SIGTERM of the
    benchmark stops them too."""

    def __init__(self, log_dir: Path):
        super().__init__(log_dir)

    def start(self, argv, name: str, env=None, nice: int = 0):
        return super().start(argv, name, env=env, nice=nice)

    @property
    def procs(self) -> list:
        return self.children

    def wait_up(self, proc, timeout=30.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if "is up" in proc.output():
                return
            if proc.poll() is not None:
                raise RuntimeError(f"{proc.name} exited: {proc.output()}")
            time.sleep(0.05)
        raise RuntimeError(f"{proc.name} did not come up")

    def stop(self, *children, **graces) -> dict:
        """Stop ``children`` (all if none) and forget those that are gone."""
        codes = super().stop(*children, **graces)
        self.children[:] = [c for c in self.children if c.running()]
        return codes


def percentiles(values, unit_scale=1.0) -> dict:
    values = np.asarray(values, dtype=float) * unit_scale
    if values.size == 0:
        return {"n": 0}
    return {"n": int(values.size), "p50": float(np.percentile(values, 50)),
            "p99": float(np.percentile(values, 99)), "max": float(values.max()),
            "mean": float(values.mean())}


def write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (from /proc), s."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks
