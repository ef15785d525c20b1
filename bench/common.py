"""Shared pieces of the benchmark scripts: isolated domains, processes, statistics."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import time
from pathlib import Path

import numpy as np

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


class Children:
    """Processes started by a benchmark; all stopped (by pid) on exit."""

    def __init__(self, log_dir: Path):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs = []

    def start(self, argv, name: str, env=None, nice: int = 0):
        full = dict(os.environ, PYTHONUNBUFFERED="1", **(env or {}))
        out = open(self.log_dir / f"{name}.log", "wb")
        proc = subprocess.Popen([str(a) for a in argv], stdout=out, stderr=subprocess.STDOUT,
                                env=full, start_new_session=True,
                                preexec_fn=(lambda: os.nice(nice)) if nice else None)
        proc.name = name
        proc.log_path = self.log_dir / f"{name}.log"
        self.procs.append(proc)
        return proc

    def wait_up(self, proc, timeout=30.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if "is up" in Path(proc.log_path).read_text(errors="replace"):
                return
            if proc.poll() is not None:
                raise RuntimeError(f"{proc.name} exited: {Path(proc.log_path).read_text()}")
            time.sleep(0.05)
        raise RuntimeError(f"{proc.name} did not come up")

    def stop_all(self):
        for proc in self.procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs:
            try:
                proc.wait(timeout=3)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=3)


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
