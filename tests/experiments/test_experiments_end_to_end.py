"""Experiments through the ROS nodes: criteria met, bags complete, figures drawn."""

import json
import subprocess
import types

import numpy as np
import pytest

from conftest import CONFIG, executable
from uam_experiments import child_processes
from realtime_machine import require_realtime_machine

pytestmark = [pytest.mark.ros, pytest.mark.slow]

EXPECTED_TOPICS = {"/joint_states", "/effort_command", "/clock", "/controller/status",
                   "/controller/command", "/supervisor/state", "/diagnostics"}


def run_experiment(name, out):
    """The experiment CLI to its end (stopped by process group on a timeout); returns
    (exit code and output as ``returncode``, ``stdout``, ``stderr``; summary.json)."""
    log = out.parent / f"{name}.log"
    child = child_processes.run([executable("uam_experiments", "experiment"),
                                 CONFIG / "experiments" / f"{name}.yaml", "--out", out],
                                timeout=1200, name=name, log_path=log)
    text = log.read_text(errors="replace")
    proc = types.SimpleNamespace(returncode=child.returncode, stdout=text, stderr="")
    summary = json.loads((out / "summary.json").read_text())
    return proc, summary


def check_bag(out, summary, sim_time):
    import yaml
    from rosbags.rosbag2 import Reader
    metadata = yaml.safe_load((out / "bag" / "metadata.yaml").read_text())
    assert metadata["rosbag2_bagfile_information"]["storage_identifier"] == "mcap"
    with Reader(out / "bag") as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        # Every message deserializes with the definitions stored in the bag.
        from uam_experiments.bags import read_bag
        bag = read_bag(out / "bag", ["/controller/status", "/faults"])
        assert all(msg.law for _, msg in bag["/controller/status"])
    assert EXPECTED_TOPICS <= set(counts)
    # One state per millisecond of sim time (plus the re-published ones while waiting),
    # one command per state, /clock and the controller status at 100 Hz.
    assert counts["/joint_states"] >= 1000 * sim_time
    assert counts["/effort_command"] >= 1000 * (sim_time - 0.1)
    assert counts["/clock"] == pytest.approx(counts["/joint_states"] / 10, rel=0.05)
    assert counts["/controller/status"] >= 100 * (sim_time - 0.1)
    assert counts == summary["message_counts"]
    return counts


def the_one_faulty_joint(detected, joint, kind):
    """``(first, last)`` report of the one joint reported; the last must be of ``kind``.

    The monitor checks a reported joint again against its report and sends a refined
    report when the joint shows another kind or fraction: on wall-clock timing an early
    fit may say ``partial`` before the loss is plain. The first report carries the delay,
    the last is what the robot is controlled by.
    """
    assert detected, "no fault reported"
    assert {f["joint"] for f in detected} == {joint}, detected
    assert detected[-1]["kind"] == kind, detected
    return detected[0], detected[-1]


@pytest.mark.timeout(1500)
def test_pr_fault_through_the_nodes_detects_isolates_switches_and_reaches_the_set_point(
        tmp_path, ros_domain):
    proc, summary = run_experiment("pr_fault", tmp_path / "pr_fault")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert summary["criteria_met"], summary["criteria"]
    fault, last = the_one_faulty_joint(summary["detected_faults"], "q2", "torque_loss")
    assert 0.0 <= fault["detection_delay_s"] <= 0.05
    assert last["new_law"] == "iterative_steering"
    assert summary["final"]["max_abs_position_error"] < 1e-3
    counts = check_bag(tmp_path / "pr_fault", summary, summary["final"]["time_s"])
    assert counts["/faults"] == len(summary["detected_faults"])
    for figure in ("joint_positions.png", "joint_velocities.png", "acceleration_and_force.png",
                   "residuals.png"):
        assert (tmp_path / "pr_fault" / figure).stat().st_size > 10_000


@pytest.mark.timeout(1500)
def test_xyrr_dfl_through_the_nodes_reaches_the_goal_along_the_plan(tmp_path, ros_domain):
    proc, summary = run_experiment("xyrr_dfl", tmp_path / "xyrr_dfl")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert summary["criteria_met"], summary["criteria"]
    assert summary["final"]["max_abs_position_error"] < 1e-4
    assert summary["output_error_at_T_m"] < 1e-4
    assert summary["link3_rotation_deg"] == pytest.approx(360.0, abs=0.5)
    counts = check_bag(tmp_path / "xyrr_dfl", summary, summary["final"]["time_s"])
    assert counts["/planned_trajectory"] == 1 and counts["/faults"] == 0
    for figure in ("cp4_outputs.png", "cartesian_motion.png", "stroboscopic.png",
                   "stroboscopic_rrrr.png", "output_errors.png"):
        assert (tmp_path / "xyrr_dfl" / figure).stat().st_size > 10_000


def test_a_bad_experiment_file_exits_2_naming_the_field(tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text((CONFIG / "experiments" / "pr_setpoint.yaml").read_text()
                   .replace("name: pr_setpoint", "name: broken")
                   .replace("positions: [0.0, 0.7853981633974483]", "positions: [0.0]"))
    proc = subprocess.run([str(executable("uam_experiments", "experiment")), str(bad), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "experiment.goal.positions" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_nodes_that_cannot_start_exit_1_with_the_reason_in_the_summary(tmp_path):
    # An install tree without the nodes: nothing can be recorded, which must be said as
    # the runner's reason (not as a missing bag's traceback), with the summary kept.
    import os
    env = dict(os.environ, UAM_INSTALL_DIR=str(tmp_path / "empty_install"))
    proc = subprocess.run([str(executable("uam_experiments", "experiment")),
                           str(CONFIG / "experiments" / "pr_setpoint.yaml"), "--out",
                           str(tmp_path / "out"), "--quiet"],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "nothing was recorded" in proc.stderr and "recorder_node" in proc.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["outcome"] == "not_recorded" and summary["criteria_met"] is False


@pytest.mark.timeout(600)
def test_pr_fault_in_realtime_with_the_controller_in_the_simulators_process(
        tmp_path, ros_domain, processes):
    # control_loop: every command answers its state, so the supervisor pairs exactly and
    # the fault is isolated as in lockstep (17 ms / 37 ms there), at 1 kHz of wall clock.
    require_realtime_machine(processes)
    proc, summary = run_experiment("pr_fault_realtime", tmp_path / "pr_fault_realtime")
    if summary.get("outcome") == "realtime_overrun":   # the load changed since the measure
        assert proc.returncode == 3
        pytest.skip(f"the machine did not hold the rate during the run: "
                    f"{summary['outcome_message']}")
    behind = {node: states for node, states in (summary.get("realtime_reports") or {}).items()
              if any(states.values())}
    if proc.returncode != 0 and behind:
        # A loop that fell behind its period stalls the streams the supervisor judges
        # faults on, and it pauses judging across a stall: a late detection then says
        # the machine was loaded, not that the detector is wrong (tests/realtime_machine.py).
        pytest.skip(f"the loop fell behind its rate during the run ({behind}) and the run "
                    f"missed a criterion: {summary['criteria']}")
    if proc.returncode != 0 and summary.get("supervisor_stall_s", 0.0) > 0.0:
        # The supervisor said on /diagnostics that it did not run for a while (its
        # executor starved on a loaded machine): it then judges a backlog, late.
        pytest.skip(f"supervisor_node did not run for {summary['supervisor_stall_s']:.2f} s "
                    f"during the run and the run missed a criterion: {summary['criteria']}")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert summary["criteria_met"], summary["criteria"]
    fault, last = the_one_faulty_joint(summary["detected_faults"], "q2", "torque_loss")
    assert 0.0 <= fault["detection_delay_s"] <= 0.05
    assert last["new_law"] == "iterative_steering"
    # (1 s from the goal's execution, its first feedback: on a loaded machine the
    # supervisor may start it a while after it accepted it)
    started = summary["goal_executing_sim_time_s"]
    assert 0.0 < summary["goal_accepted_sim_time_s"] <= started
    assert 0.9 <= fault["injected_onset"] - started <= 1.1
    assert summary["final"]["max_abs_position_error"] < 1e-3
    assert set(summary["exit_codes"]) == {"control_loop", "supervisor_node", "recorder_node"}
    counts = check_bag(tmp_path / "pr_fault_realtime", summary, 0.0)
    assert counts["/faults"] == len(summary["detected_faults"])
    # The loop steps from the moment it is up; the recorder records from the moment it has
    # matched its publisher (seconds later on a loaded machine, before the goal): from
    # then on, every state of every 1 ms step is in the bag.
    from uam_experiments.bags import read_bag
    states = read_bag(tmp_path / "pr_fault_realtime" / "bag", ["/joint_states"])["/joint_states"]
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in states])
    assert stamps[0] <= summary["goal_accepted_sim_time_s"]
    assert np.max(np.diff(stamps)) <= 1.5e-3, np.max(np.diff(stamps))
    assert len(stamps) == counts["/joint_states"] >= 1000 * (stamps[-1] - stamps[0])


@pytest.mark.timeout(1500)
def test_pendubot_swingup_through_the_nodes_beats_the_leaderboards_best_score(
        tmp_path, ros_domain):
    out = tmp_path / "pendubot_swingup"
    proc, summary = run_experiment("pendubot_swingup", out)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert summary["criteria_met"], summary["criteria"]
    board = summary["leaderboard"]
    assert board["samples"] == 5001 and board["horizon_s"] == pytest.approx(10.0)
    assert board["criteria"]["success"]
    assert board["score_v2"] > board["published_best"]["v2"]["score"]
    assert board["criteria"]["max_tau"] <= 6.0
    phases = [iv["phase"] for iv in summary["supervisor_phases"]]
    assert phases.index("swingup") < phases.index("balance")
    for figure in ("joint_angles.png", "torque.png", "energy.png", "end_effector_height.png"):
        assert (out / figure).stat().st_size > 10_000


@pytest.mark.timeout(1500)
def test_rr_full_losing_its_elbow_motor_near_the_upright_is_caught_by_the_pendubots_lqr(
        tmp_path, ros_domain):
    proc, summary = run_experiment("rr_fault_balance", tmp_path / "rr_fault_balance")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert summary["criteria_met"], summary["criteria"]
    fault, last = the_one_faulty_joint(summary["detected_faults"], "q2", "torque_loss")
    assert 0.0 <= fault["detection_delay_s"] <= 0.05
    assert last["new_law"] == "swingup"
    # (/supervisor/state at 50 Hz may miss the few ms of the fault phase)
    phases = [iv["phase"] for iv in summary["supervisor_phases"]]
    assert phases.index("tracking") < phases.index("catch") < phases.index("balance")
    assert "swingup" not in phases        # caught where it was: no swing-up needed


@pytest.mark.timeout(1500)
def test_rr_horizontal_full_losing_its_elbow_is_steered_to_the_goal_by_elbow_steering(
        tmp_path, ros_domain):
    proc, summary = run_experiment("rr_elbow_fault", tmp_path / "rr_elbow_fault")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert summary["criteria_met"], summary["criteria"]
    fault, last = the_one_faulty_joint(summary["detected_faults"], "q2", "torque_loss")
    assert 0.0 <= fault["detection_delay_s"] <= 0.05
    assert last["new_law"] == "elbow_steering"
    assert summary["contraction_iterations"] >= 3
    assert {"alignment", "transition", "contraction"} <= set(summary["phase_end_times_s"])
    assert summary["final"]["max_abs_position_error"] < 1e-3
    for figure in ("joint_positions.png", "residuals.png"):
        assert (tmp_path / "rr_elbow_fault" / figure).stat().st_size > 10_000


@pytest.mark.timeout(1500)
def test_the_three_link_chain_under_gravity_moves_rest_to_rest_through_the_nodes(
        tmp_path, ros_domain):
    proc, summary = run_experiment("xyrrr_vertical_dfl", tmp_path / "xyrrr_vertical_dfl")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert summary["criteria_met"], summary["criteria"]
    assert summary["output_error_at_T_m"] < 1e-4
    assert summary["final"]["max_abs_position_error"] < 1e-4
    counts = check_bag(tmp_path / "xyrrr_vertical_dfl", summary, summary["final"]["time_s"])
    assert counts["/planned_trajectory"] == 1
    for figure in ("flat_outputs.png", "cartesian_motion.png", "stroboscopic.png",
                   "output_errors.png"):
        assert (tmp_path / "xyrrr_vertical_dfl" / figure).stat().st_size > 10_000
