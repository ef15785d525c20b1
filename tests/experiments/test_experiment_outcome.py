"""The experiment runner's outcome: a realtime overrun is reported as such (not as a
criteria failure), and Ctrl-C stops the stack and exits non-zero, leaving nothing."""

from __future__ import annotations

import json
import signal

import pytest
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from uam_experiments.experiment_runner import (EXIT_CRITERIA_MET, EXIT_CRITERIA_MISSED,
                                           EXIT_REALTIME_OVERRUN, RunOutcome, classify,
                                           realtime_report, worst_overrun)
from uam_experiments.child_processes import descendants

from conftest import CONFIG, executable, wait_for


def status(name, state, rate=None, target=1000.0, window=1.0, level=None):
    values = {"realtime_state": state, "realtime_target_hz": f"{target:.0f}",
              "realtime_window_s": f"{window}", "published_states": "12345"}
    if rate is not None:
        values["realtime_rate_hz"] = f"{rate:.1f}"
    levels = {"ok": DiagnosticStatus.OK, "n/a": DiagnosticStatus.OK,
              "behind": DiagnosticStatus.WARN, "overrun": DiagnosticStatus.ERROR}
    message = (f"realtime {state}: {rate:.0f} Hz of {target:.0f} Hz over the last {window} s"
               if rate is not None else "")
    return DiagnosticStatus(name=name, level=levels[state] if level is None else level,
                            message=message,
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])


SIM = "uam_sim: sim_node"
CONTROLLER = "uam_control: controller_node"


def outcome_with(*statuses, goal_message="") -> RunOutcome:
    outcome = RunOutcome(goal_message=goal_message)
    for t, s in enumerate(statuses):
        report = realtime_report(s, sim_time=float(t))
        if report is not None:
            outcome.realtime_reports.append(report)
    return outcome


def test_only_behind_and_overrun_of_the_simulator_and_the_controller_are_recorded():
    assert realtime_report(status(SIM, "ok", 999.0)) is None
    assert realtime_report(status(SIM, "n/a")) is None
    assert realtime_report(status("uam_control: supervisor_node", "overrun", 300.0)) is None
    report = realtime_report(status(CONTROLLER, "overrun", 312.0), sim_time=4.5)
    assert report == {"node": "controller_node", "state": "overrun", "rate_hz": 312.0,
                      "target_hz": 1000.0, "window_s": 1.0,
                      "message": "realtime overrun: 312 Hz of 1000 Hz over the last 1.0 s",
                      "sim_time": 4.5}
    assert realtime_report(status(SIM, "behind", 950.0))["state"] == "behind"


def test_a_failed_run_after_an_overrun_is_a_realtime_overrun_naming_the_rate():
    outcome = outcome_with(status(SIM, "ok", 1000.0), status(SIM, "behind", 930.0),
                           status(SIM, "overrun", 612.0), status(SIM, "overrun", 312.0),
                           status(CONTROLLER, "overrun", 640.0))
    assert classify(outcome, criteria_met=False) == (
        "realtime_overrun", EXIT_REALTIME_OVERRUN,
        "realtime overrun: sim_node achieved 312 Hz of 1000 Hz")
    assert worst_overrun(outcome)["sim_time"] == 3.0


def test_a_failed_run_with_the_simulator_only_behind_is_a_criteria_failure():
    outcome = outcome_with(status(SIM, "behind", 930.0), status(CONTROLLER, "ok", 1000.0))
    assert classify(outcome, criteria_met=False) == ("criteria_missed", EXIT_CRITERIA_MISSED,
                                                     "CRITERIA MISSED")


def test_a_run_that_meets_its_criteria_succeeds_whatever_was_reported():
    outcome = outcome_with(status(SIM, "overrun", 500.0))
    assert classify(outcome, criteria_met=True)[:2] == ("criteria_met", EXIT_CRITERIA_MET)
    assert worst_overrun(outcome)["rate_hz"] == 500.0   # still in the summary


def test_the_supervisors_abort_message_counts_when_no_node_report_reached_the_runner():
    outcome = outcome_with(goal_message="aborted: realtime overrun: sim_node achieved "
                                        "287 Hz of 1000 Hz over the last 1.0 s")
    assert classify(outcome, criteria_met=False) == (
        "realtime_overrun", EXIT_REALTIME_OVERRUN,
        "realtime overrun: sim_node achieved 287 Hz of 1000 Hz")


def test_the_supervisors_own_wording_of_an_overrun_counts_too():
    outcome = outcome_with(goal_message="controller_node cannot keep its period: 402 Hz of "
                                        "1000 Hz over the last 1 s")
    assert classify(outcome, criteria_met=False)[2] == (
        "realtime overrun: controller_node achieved 402 Hz of 1000 Hz")


def test_a_lockstep_simulator_never_counts_as_overrun():
    report = status(SIM, "overrun", 300.0)
    report.values.append(KeyValue(key="mode", value="lockstep"))
    assert realtime_report(report) is None


def test_an_overrun_report_without_a_rate_still_classifies_and_says_so():
    outcome = outcome_with(status(CONTROLLER, "overrun"))
    assert classify(outcome, criteria_met=False)[2] == (
        "realtime overrun: controller_node achieved ? Hz of 1000 Hz")


def test_an_interrupted_run_is_neither_success_nor_failure_of_the_criteria():
    outcome = outcome_with(status(SIM, "overrun", 300.0))
    outcome.interrupted, outcome.interrupt_exit_code = "SIGTERM", 128 + signal.SIGTERM
    assert classify(outcome, criteria_met=False)[:2] == ("interrupted", 143)


@pytest.mark.ros
@pytest.mark.timeout(180)
def test_ctrl_c_of_the_experiment_stops_every_node_and_exits_130(processes, tmp_path):
    out = tmp_path / "run"
    runner = processes.start([executable("uam_experiments", "experiment"),
                              CONFIG / "experiments" / "pr_setpoint.yaml", "--out", out,
                              "--no-figures"], name="experiment")
    assert wait_for(lambda: "nodes up" in processes.output(runner) or
                    runner.poll() is not None, 90), processes.output(runner)
    nodes = [p for p in descendants(runner.pid) if "/lib/uam_" in p.command]
    assert len(nodes) == 4, nodes
    runner.send_signal(signal.SIGINT)
    assert wait_for(lambda: runner.poll() is not None, 60), processes.output(runner)
    text = processes.output(runner)
    assert runner.returncode == 130, text
    assert "interrupted by SIGINT; the nodes were stopped" in text
    assert not [p for p in nodes if _alive(p.pid)], text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "interrupted"
    assert set(summary["exit_codes"]) == {"recorder_node", "sim_node", "controller_node",
                                          "supervisor_node"}
    assert all(code == 0 for code in summary["exit_codes"].values()), summary


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except FileNotFoundError:
        return False
