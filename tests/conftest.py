"""Shared fixtures: isolated ROS domains, installed executables, process cleanup.

Every test that touches ROS gets its own ROS_DOMAIN_ID (a block of ids starting
at UAM_TEST_DOMAIN_BASE, set by scripts/test.sh) and LOCALHOST discovery;
every process a test starts runs in its own session and is stopped (SIGINT,
then SIGKILL of its process group) when the test ends, so none is left behind.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# UAM_INSTALL_DIR: test another install tree (e.g. a private colcon --install-base).
INSTALL = Path(os.environ.get("UAM_INSTALL_DIR", REPO / "install"))
CONFIG = REPO / "config"
DOMAIN_BLOCK = 25
_domains = itertools.count()

sys.path.insert(0, str(Path(__file__).resolve().parent))


def executable(package: str, name: str) -> Path:
    """The file `ros2 run package name` runs."""
    return INSTALL / package / "lib" / package / name


def wait_for(predicate, timeout: float, interval: float = 0.02) -> bool:
    """Poll `predicate` until it is true or `timeout` seconds of wall time pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())


@pytest.fixture
def ros_domain() -> int:
    """A ROS_DOMAIN_ID of this test's own, also exported to child processes."""
    base = int(os.environ.get("UAM_TEST_DOMAIN_BASE", "40"))
    domain = base + next(_domains) % DOMAIN_BLOCK
    old = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    yield domain
    for key, value in old.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


class ProcessGroup:
    """Processes started by one test; all of them are gone when it ends."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.procs: list[tuple[subprocess.Popen, Path]] = []

    def start(self, argv, env: dict | None = None, name: str | None = None) -> subprocess.Popen:
        name = name or Path(str(argv[0])).name
        log = self.log_dir / f"{name}-{len(self.procs)}.log"
        full_env = dict(os.environ)
        full_env.update(env or {})
        full_env.setdefault("PYTHONUNBUFFERED", "1")
        with open(log, "wb") as out:
            proc = subprocess.Popen([str(a) for a in argv], stdout=out, stderr=subprocess.STDOUT,
                                    env=full_env, start_new_session=True)
        proc.log_path = log
        self.procs.append((proc, log))
        return proc

    @staticmethod
    def output(proc) -> str:
        return Path(proc.log_path).read_text(errors="replace")

    @staticmethod
    def stop(proc, sig=signal.SIGINT, timeout: float = 5.0):
        """Send `sig`, wait up to `timeout` s; returns the exit code (None if still alive)."""
        if proc.poll() is None:
            proc.send_signal(sig)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                return None
        return proc.returncode

    def close(self):
        for proc, _ in self.procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 3.0
        for proc, _ in self.procs:
            try:
                proc.wait(timeout=max(0.05, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
            # The whole group: a node may have children of its own.
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            try:
                proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                pass


@pytest.fixture
def processes(tmp_path, ros_domain):
    group = ProcessGroup(tmp_path)
    yield group
    group.close()


@pytest.fixture
def ros_node(ros_domain):
    """An rclpy node in a context of this test's domain, and a way to spin it.

    Yields ``(node, spin_until)`` where ``spin_until(predicate, timeout)``
    spins the node until `predicate()` holds or `timeout` s pass.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    node = rclpy.create_node(f"uam_test_{os.getpid()}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin_until(predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            executor.spin_once(timeout_sec=0.02)
        return bool(predicate())

    yield node, spin_until
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)
