"""Shared fixtures: isolated ROS domains, installed executables, process cleanup.

Every test that touches ROS gets its own ROS_DOMAIN_ID (a block of ids starting
at UAM_TEST_DOMAIN_BASE, set by scripts/test.sh) and LOCALHOST discovery;
every process a test starts runs in its own session and is stopped (SIGINT,
SIGTERM, then SIGKILL of its process group) when the test ends, and a test that
leaves a process running fails (``nothing_left_running``).
"""

from __future__ import annotations

import itertools
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from uam_experiments.child_processes import ChildProcesses, left_running, snapshot

REPO = Path(__file__).resolve().parents[1]
# UAM_INSTALL_DIR: test another install tree (e.g. a private colcon --install-base).
INSTALL = Path(os.environ.get("UAM_INSTALL_DIR", REPO / "install"))
CONFIG = REPO / "config"
DOMAIN_BLOCK = 25
#: The largest ROS_DOMAIN_ID DDS accepts (Fast DDS maps ids to ports up to 232); a test
#: on a larger one dies in rclpy.init and takes the pytest process with it, silently.
MAX_DOMAIN_ID = 232
_domains = itertools.count()

sys.path.insert(0, str(Path(__file__).resolve().parent))


def pytest_configure(config):
    # Computed plans (the gravity arms' swing-up) are kept in a directory of the test
    # session's own, shared by the nodes it starts, and removed after it.
    if "UAM_CACHE_DIR" not in os.environ:
        config._uam_cache = tempfile.mkdtemp(prefix="uam-test-cache-")
        os.environ["UAM_CACHE_DIR"] = config._uam_cache
    base = int(os.environ.get("UAM_TEST_DOMAIN_BASE", "40"))
    if not 0 <= base <= MAX_DOMAIN_ID - DOMAIN_BLOCK + 1:
        raise pytest.UsageError(
            f"UAM_TEST_DOMAIN_BASE={base}: the tests use ROS_DOMAIN_ID base .. base + "
            f"{DOMAIN_BLOCK - 1}, which must stay within 0 .. {MAX_DOMAIN_ID}; choose a base "
            f"of at most {MAX_DOMAIN_ID - DOMAIN_BLOCK + 1}")


def pytest_unconfigure(config):
    cache = getattr(config, "_uam_cache", None)
    if cache:
        shutil.rmtree(cache, ignore_errors=True)
        os.environ.pop("UAM_CACHE_DIR", None)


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
    """Processes started by one test; all of them are gone when it ends.

    A thin layer over :class:`uam_experiments.child_processes.ChildProcesses`: each process in
    a session of its own with a parent-death signal, stopped SIGINT -> SIGTERM ->
    SIGKILL by process group.
    """

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.children = ChildProcesses(log_dir, sigint_grace=3.0, sigterm_grace=2.0,
                                       handle_signals=False)

    def start(self, argv, env: dict | None = None, name: str | None = None):
        name = name or Path(str(argv[0])).name
        log = self.log_dir / f"{name}-{len(self.children.children)}.log"
        return self.children.start(argv, name, env=env, log_path=log)

    @staticmethod
    def output(proc) -> str:
        return Path(proc.log_path).read_text(errors="replace")

    @staticmethod
    def stop(proc, sig=signal.SIGINT, timeout: float = 5.0):
        """Send `sig` (to the process only), wait up to `timeout` s; returns the exit
        code (None if it is still alive: :meth:`close` stops it)."""
        if proc.poll() is None:
            proc.send_signal(sig)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                return None
        return proc.returncode

    def close(self) -> dict:
        """Stop every process (and its process group); their exit codes by name."""
        return self.children.stop_all()


@pytest.fixture
def processes(tmp_path, ros_domain):
    group = ProcessGroup(tmp_path)
    yield group
    group.close()


#: Seconds a process the test started gets to exit after the test before it counts as
#: left behind (one stopped on the test's last line may still be shutting down).
LEFT_BEHIND_GRACE = 3.0


@pytest.fixture(autouse=True)
def nothing_left_running():
    """Fail a test that leaves a process running: a descendant of this process, or a
    member of a process group a test started, alive after the test and not before it.

    What is found is killed (so that the next tests are not disturbed) and named.
    """
    before = snapshot()
    yield
    left = left_running(before, LEFT_BEHIND_GRACE)
    if left:
        for info in left:
            try:
                os.kill(info.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        pytest.fail(f"the test left {len(left)} process(es) running (now killed): "
                    + "; ".join(map(str, left)), pytrace=False)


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
