"""What the supervisor makes of realtime reports on /diagnostics (no ROS)."""

import pytest

from uam_control.supervisor.realtime_watch import OverrunWatch

SIM, CONTROLLER = "uam_sim: sim_node", "uam_control: controller_node"


def values(state, rate="312", mode=None):
    out = {"realtime_state": state, "realtime_rate_hz": rate, "realtime_target_hz": "1000",
           "realtime_window_s": "1.0"}
    if mode is not None:
        out["mode"] = mode
    return out


def test_an_overrun_names_the_node_and_the_rate_until_it_reports_ok_again():
    watch = OverrunWatch(report_timeout=5.0)
    watch.on_status(SIM, "", values("overrun", mode="realtime"), now=0.0)
    assert watch.overruns(0.1) == ["sim_node cannot keep its period: 312 Hz of 1000 Hz over "
                                   "the last 1 s"]
    watch.on_status(CONTROLLER, "", values("overrun", rate="150"), now=0.2)
    assert [t.split(" ")[0] for t in watch.overruns(0.3)] == ["controller_node", "sim_node"]
    watch.on_status(SIM, "", values("ok", mode="realtime"), now=0.4)
    watch.on_status(CONTROLLER, "", values("behind", rate="900"), now=0.4)
    assert watch.overruns(0.5) == []
    assert watch.behind(0.5) == ["controller_node falls behind its period: 900 Hz of 1000 Hz "
                                 "over the last 1 s"]


def test_in_lockstep_nothing_counts_and_other_statuses_are_ignored():
    watch = OverrunWatch()
    watch.on_status(SIM, "", values("n/a", mode="lockstep"), now=0.0)
    watch.on_status(CONTROLLER, "", values("overrun"), now=0.0)   # cannot tell the mode
    watch.on_status("uam_control: supervisor_node", "", values("overrun"), now=0.0)
    assert watch.overruns(0.1) == [] and watch.behind(0.1) == []
    # A report made while the simulator was in lockstep does not count in realtime; a
    # new one does.
    watch.on_status(SIM, "", values("ok", mode="realtime"), now=0.2)
    assert watch.overruns(0.3) == []
    watch.on_status(CONTROLLER, "", values("overrun"), now=0.4)
    assert [t.split(" ")[0] for t in watch.overruns(0.5)] == ["controller_node"]


def test_a_report_that_is_not_repeated_expires():
    watch = OverrunWatch(report_timeout=2.0)
    watch.on_status(SIM, "", values("overrun", mode="realtime"), now=10.0)
    assert watch.overruns(11.9)
    assert watch.overruns(12.1) == []


def test_a_report_without_numbers_says_what_the_node_said():
    watch = OverrunWatch()
    watch.on_status(SIM, "loop stalled", {"realtime_state": "overrun", "mode": "realtime"},
                    now=0.0)
    assert watch.overruns(0.0) == ["sim_node cannot keep its period: loop stalled"]
    with pytest.raises(ValueError, match="report_timeout"):
        OverrunWatch(report_timeout=0.0)


def test_nothing_counts_before_the_simulator_has_said_it_runs_in_realtime():
    # The controller reports skipped states in both modes; only the simulator knows.
    watch = OverrunWatch()
    watch.on_status(CONTROLLER, "", values("overrun"), now=0.0)
    assert watch.overruns(0.1) == []
    watch.on_status(SIM, "", values("ok", mode="realtime"), now=0.2)
    watch.on_status(CONTROLLER, "", values("overrun"), now=0.3)
    assert [t.split(" ")[0] for t in watch.overruns(0.4)] == ["controller_node"]
