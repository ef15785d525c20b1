"""uam_control runs on a robot PC without the simulator: no MuJoCo, no uam_sim.

The environment shadows ``mujoco`` and ``uam_sim`` with packages whose import fails,
ahead of everything else on ``PYTHONPATH``; every module of uam_control must still
import, and controller_node and supervisor_node must answer joint states (here from
the test, standing in for a real robot's driver) with effort commands and accept a goal.
"""

import math
import os
import subprocess
import sys

import pytest

from conftest import executable, wait_for

RELIABLE = 10
UNAVAILABLE = ("mujoco", "uam_sim")


@pytest.fixture
def no_mujoco_env(tmp_path):
    """os.environ with PYTHONPATH led by packages that raise ImportError on import."""
    shadow = tmp_path / "shadow"
    for name in UNAVAILABLE:
        (shadow / name).mkdir(parents=True)
        (shadow / name / "__init__.py").write_text(
            f"raise ImportError('{name} is not installed on this machine (test shadow)')\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(shadow), env.get("PYTHONPATH", "")])
    return env


IMPORT_EVERY_MODULE = """
import importlib, pkgutil, sys
import uam_control
failed = []
for info in pkgutil.walk_packages(uam_control.__path__, "uam_control."):
    try:
        importlib.import_module(info.name)
    except Exception as error:
        failed.append(f"{info.name}: {type(error).__name__}: {error}")
print("modules", len(list(pkgutil.walk_packages(uam_control.__path__, "uam_control."))))
print("loaded", sorted(m for m in sys.modules if m.split(".")[0] in ("mujoco", "uam_sim")))
print("\\n".join(failed))
sys.exit(1 if failed else 0)
"""


@pytest.mark.timeout(120)
def test_every_module_of_uam_control_imports_where_mujoco_and_uam_sim_cannot(no_mujoco_env):
    check = subprocess.run([sys.executable, "-c", "import mujoco"], env=no_mujoco_env,
                           capture_output=True, text=True, timeout=60)
    assert check.returncode != 0 and "test shadow" in check.stderr, check.stderr
    out = subprocess.run([sys.executable, "-c", IMPORT_EVERY_MODULE], env=no_mujoco_env,
                         capture_output=True, text=True, timeout=100)
    assert out.returncode == 0, out.stdout + out.stderr
    lines = out.stdout.splitlines()
    assert int(lines[0].split()[1]) > 30, out.stdout
    assert lines[1] == "loaded []", out.stdout


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_controller_and_supervisor_answer_states_with_commands_without_mujoco(
        processes, ros_node, no_mujoco_env):
    from rclpy.action import ActionClient
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from uam_msgs.action import Regulate
    from uam_msgs.msg import ControllerStatus, SupervisorState

    node, spin_until = ros_node
    nodes = {"controller_node": ["-p", "robot:=pr", "-p", "use_sim_time:=true"],
             "supervisor_node": ["-p", "robot:=pr", "-p", "use_sim_time:=true"]}
    procs = [processes.start([executable("uam_control", name), "--ros-args", *args],
                             env=no_mujoco_env, name=name) for name, args in nodes.items()]
    for proc in procs:
        assert wait_for(lambda: "is up" in processes.output(proc) or proc.poll() is not None,
                        timeout=60), processes.output(proc)
        assert proc.poll() is None, processes.output(proc)

    commands, statuses, states = [], [], []
    node.create_subscription(JointState, "/effort_command", commands.append, RELIABLE)
    node.create_subscription(ControllerStatus, "/controller/status", statuses.append, RELIABLE)
    node.create_subscription(SupervisorState, "/supervisor/state", states.append, RELIABLE)
    state_pub = node.create_publisher(JointState, "/joint_states", RELIABLE)
    clock_pub = node.create_publisher(Clock, "/clock", RELIABLE)
    sent = {"k": 0}

    def publish_state():
        # A robot at rest at q = (0, 0.3), one sample every 10 ms of (its own) time (not
        # q2 = 0, where no input moves q2 and a goal that moves it is refused).
        k = sent["k"] = sent["k"] + 1
        stamp = ros_time(k * 0.01)
        clock_pub.publish(Clock(clock=stamp))
        msg = JointState(name=["q1", "q2"], position=[0.0, 0.3], velocity=[0.0, 0.0],
                         effort=[0.0, 0.0])
        msg.header.stamp = stamp
        state_pub.publish(msg)

    node.create_timer(0.01, publish_state)
    assert spin_until(lambda: len(commands) >= 20 and any(
        s.joint_states_ok and s.controller_ok for s in states), 60), \
        f"{len(commands)} commands, {len(states)} supervisor states"
    answered = {(c.header.stamp.sec, c.header.stamp.nanosec) for c in commands}
    assert len(answered) >= 20
    assert all(list(c.name) == ["q1"] and all(map(math.isfinite, c.effort)) for c in commands)

    client = ActionClient(node, Regulate, "/regulate")
    assert spin_until(client.server_is_ready, 30)
    future = client.send_goal_async(Regulate.Goal(positions=[1.0, 0.5]))
    assert spin_until(future.done, 30)
    assert future.result().accepted
    assert spin_until(lambda: any(s.law == "iterative_steering" for s in statuses), 30), \
        sorted({s.law for s in statuses})
    for proc in procs:
        assert proc.poll() is None, processes.output(proc)


def ros_time(seconds: float):
    from builtin_interfaces.msg import Time
    nanoseconds = int(round(seconds * 1e9))
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)
