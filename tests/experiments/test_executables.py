"""Every executable of DESIGN.md is installed where `ros2 run` finds it, starts, and stops cleanly."""

import signal
import subprocess

import pytest

from conftest import executable, wait_for

NODES = {
    ("uam_sim", "sim_node"): ["-p", "robot:=pr"],
    ("uam_control", "controller_node"): ["-p", "robot:=pr"],
    ("uam_control", "supervisor_node"): ["-p", "robot:=pr"],
    ("uam_experiments", "recorder_node"): [],
    # beyond DESIGN.md: sim_node and controller_node in one process (realtime)
    ("uam_experiments", "control_loop"): ["-p", "robot:=pr"],
}


def test_all_six_executables_are_installed_under_lib_of_their_package():
    for package, name in list(NODES) + [("uam_experiments", "experiment")]:
        path = executable(package, name)
        assert path.is_file(), path
        assert path.stat().st_mode & 0o111, f"{path} is not executable"


@pytest.mark.ros
@pytest.mark.timeout(60)
@pytest.mark.parametrize("package,name", list(NODES), ids=lambda x: str(x))
def test_node_starts_logs_that_it_is_up_and_exits_0_on_sigint_within_2s(
        processes, tmp_path, package, name):
    extra = list(NODES[(package, name)])
    if name == "recorder_node":
        extra = ["-p", f"output_dir:={tmp_path / 'bag'}"]
    proc = processes.start([executable(package, name), "--ros-args", *extra], name=name)
    assert wait_for(lambda: "is up" in processes.output(proc) or proc.poll() is not None,
                    timeout=30), processes.output(proc)
    assert proc.poll() is None, f"{name} exited early:\n{processes.output(proc)}"
    code = processes.stop(proc, signal.SIGINT, timeout=2.0)
    assert code == 0, f"{name} exit code {code}:\n{processes.output(proc)}"


@pytest.mark.timeout(60)
def test_experiment_runner_prints_usage_with_help():
    out = subprocess.run([str(executable("uam_experiments", "experiment")), "--help"],
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    assert "--out" in out.stdout


def test_launch_file_is_installed_and_can_start_every_node():
    # (what it starts in which layout: test_launch_file.py)
    import ast
    from conftest import INSTALL
    path = INSTALL / "uam_experiments" / "share" / "uam_experiments" / "launch" / "uam.launch.py"
    tree = ast.parse(path.read_text())
    executables = {node.values[i].value for node in ast.walk(tree) if isinstance(node, ast.Dict)
                   for i, key in enumerate(node.keys)
                   if isinstance(key, ast.Constant) and key.value == "executable"}
    assert executables == {"control_loop", "sim_node", "controller_node", "supervisor_node",
                           "recorder_node"}


@pytest.mark.timeout(60)
def test_env_sh_puts_the_executables_on_path_once_however_often_it_is_sourced():
    from conftest import REPO
    # (this checkout's directory only: the calling shell may have sourced another one's)
    script = ("source env.sh >/dev/null 2>&1; source env.sh >/dev/null 2>&1; "
              "command -v experiment sim_node controller_node supervisor_node recorder_node; "
              "echo \"$PATH\" | tr ':' '\\n' | grep -cx "
              f"'{REPO.resolve()}/install/uam_experiments/lib/uam_experiments'")
    out = subprocess.run(["bash", "-c", script], cwd=REPO, capture_output=True, text=True,
                         timeout=30)
    lines = out.stdout.split()
    assert len(lines) == 6, out.stdout + out.stderr
    assert lines[0].endswith("install/uam_experiments/lib/uam_experiments/experiment")
    assert lines[1].endswith("install/uam_sim/lib/uam_sim/sim_node")
    assert lines[-1] == "1"
