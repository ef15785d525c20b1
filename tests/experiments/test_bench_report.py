"""bench/report.py on synthetic results: floors' spread, ratios, the table (nothing is timed)."""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import report  # noqa: E402


def floors(scale: float = 1.0, when: str = "2026-12-13 11:18:00") -> dict:
    """Floors as bench/run_all.py's floors_section writes them; ``scale`` > 1 is a slower
    machine (times up, rates down)."""
    return {"mujoco_steps_per_second": {"pr": 172000.0 / scale, "xyrr": 151000.0 / scale},
            "ping_pong_us": {"single": {"n": 3000, "p50": 400.0 * scale, "p99": 900.0 * scale,
                                        "floor_steps_per_second": 2500.0 / scale},
                             "events": {"n": 3000, "p50": 250.0 * scale, "p99": 600.0 * scale,
                                        "floor_steps_per_second": 4000.0 / scale}},
            "python_floor_us": {"tick_us": 5.0 * scale, "pure_python_us": 2.0 * scale,
                                "numpy_us": 3.0 * scale},
            "measured_at": when, "load_average": [0.4, 0.3, 0.2]}


def results(end_scale: float = 1.0) -> dict:
    return {
        "date": "2026-12-13 11:18:00",
        "floors": floors(1.0),
        "floors_end": floors(end_scale, "2026-12-13 11:30:00"),
        "compute_time_per_tick_us": {
            "iterative_steering": {"n": 100, "p50": 10.0, "p99": 25.0, "max": 40.0, "mean": 11.0},
            "dfl_tracking": {"n": 100, "p50": 40.0, "p99": 150.0, "max": 200.0, "mean": 45.0}},
        "offline_runner_pr_setpoint": {
            "with_fault_detection": {"sim_s": 20.0, "wall_s": 2.0, "realtime_factor": 10.0,
                                     "goal_success": True},
            "without_fault_detection": {"sim_s": 20.0, "wall_s": 1.0, "realtime_factor": 20.0,
                                        "goal_success": True}},
        "lockstep_pr_setpoint": {
            "single": {"executor": "single", "realtime_priority": 0, "criteria_met": True,
                       "sim_seconds_per_wall_second": 0.625, "steps_per_second": 625.0},
            "events_fifo": {"executor": "events", "realtime_priority": 50, "criteria_met": True,
                            "sim_seconds_per_wall_second": 1.0, "steps_per_second": 1000.0}},
        "realtime_1khz": {
            "composed_single": {"executor": "single", "layout": "composed",
                                "achieved_rate_hz": 996.0, "on_time_fraction": 1.0,
                                "latency_us": {"n": 10, "p50": 200.0, "p99": 900.0,
                                               "max": 4000.0},
                                "cpu_fraction_per_node": {"control_loop": 0.7,
                                                          "supervisor_node": 0.65},
                                "fault_reports": 0},
            "events": {"executor": "events", "achieved_rate_hz": 900.0,
                       "on_time_fraction": None, "latency_us": {"n": 0},
                       "cpu_fraction_per_node": {}, "fault_reports": 0}},
        "robustness": {"pr_setpoint": {"noise": {"success_fraction": 0.5}}},
    }


def test_floor_values_flatten_and_skip_failures():
    v = report.floor_values(floors())
    assert v == {"mujoco_pr_steps_per_s": 172000.0, "mujoco_xyrr_steps_per_s": 151000.0,
                 "ping_pong_single_p50_us": 400.0, "ping_pong_single_p99_us": 900.0,
                 "ping_pong_events_p50_us": 250.0, "ping_pong_events_p99_us": 600.0,
                 "python_tick_us": 5.0}
    partial = floors()
    partial["ping_pong_us"]["events"] = {"error": "RuntimeError: peers did not match"}
    del partial["python_floor_us"]
    assert set(report.floor_values(partial)) == {
        "mujoco_pr_steps_per_s", "mujoco_xyrr_steps_per_s",
        "ping_pong_single_p50_us", "ping_pong_single_p99_us"}
    assert report.floor_values({"error": "boom"}) == {}
    assert report.floor_values(None) == {}


def test_steady_floors_give_no_warning():
    s = report.spread(floors(1.0), floors(1.1))
    assert s["steady"] is True and s["warning"] is None
    assert s["max_abs_change"] == pytest.approx(0.1)
    assert s["relative_change"]["python_tick_us"] == pytest.approx(0.1)
    assert s["relative_change"]["mujoco_pr_steps_per_s"] == pytest.approx(1 / 1.1 - 1)


def test_floors_that_moved_say_so():
    start, end = floors(1.0), floors(1.0)
    end["python_floor_us"]["tick_us"] = 6.0  # +20 %: the machine got slower mid-run
    s = report.spread(start, end)
    assert s["steady"] is False and s["worst"] == "python_tick_us"
    assert "FLOORS MOVED" in s["warning"] and "+20 %" in s["warning"]
    assert "not steady" in s["warning"]


def test_p99_alone_does_not_decide_steadiness():
    end = floors(1.0)
    end["ping_pong_us"]["single"]["p99"] = 5000.0  # a noisy tail
    s = report.spread(floors(1.0), end)
    assert s["steady"] is True
    assert s["relative_change"]["ping_pong_single_p99_us"] > 1


def test_missing_end_floors_is_not_called_steady():
    s = report.spread(floors(), None)
    assert s["steady"] is None and "unknown" in s["warning"]


def test_ratios_use_the_mean_of_start_and_end_floors():
    r = report.annotate(results(end_scale=1.0))
    q = r["ratios"]
    steer = q["compute_time_per_tick_us"]["iterative_steering"]
    assert steer["p50_in_python_floors"] == pytest.approx(2.0)
    assert steer["p99_in_python_floors"] == pytest.approx(5.0)
    assert steer["p50_in_mujoco_pr_steps"] == pytest.approx(10.0 * 172000.0 / 1e6)
    off = q["offline_runner_pr_setpoint"]
    assert off["mujoco_floor_realtime_factor"] == pytest.approx(172.0)
    assert off["with_fault_detection"]["realtime_factor_over_mujoco_floor"] == \
        pytest.approx(10.0 / 172.0)
    # 2 s of wall for 20000 steps of 1 ms = 100 us per step = 20 Python floors
    assert off["with_fault_detection"]["step_wall_time_in_python_floors"] == pytest.approx(20.0)
    lock = q["lockstep_pr_setpoint"]
    assert lock["single"]["ping_pong_floor_steps_per_s"] == pytest.approx(2500.0)
    assert lock["single"]["steps_per_second_over_ping_pong_floor"] == pytest.approx(0.25)
    assert lock["events_fifo"]["steps_per_second_over_ping_pong_floor"] == pytest.approx(0.25)
    rt = q["realtime_1khz"]["composed_single"]
    assert rt["on_time_fraction"] == 1.0
    assert rt["latency_p50_over_ping_pong_p50"] == pytest.approx(0.5)
    assert rt["latency_p99_over_ping_pong_p99"] == pytest.approx(1.0)
    assert rt["floors_beside"] == {"ping_pong_p50_us": 400.0, "ping_pong_p99_us": 900.0,
                                   "python_tick_us": 5.0}
    none = q["realtime_1khz"]["events"]
    assert none["latency_p50_over_ping_pong_p50"] is None and none["on_time_fraction"] is None
    used = q["floors_used"]["lockstep_pr_setpoint"]
    assert used["same_run"] and used["steady"] is True
    assert r["floors_spread"]["steady"] is True
    json.dumps(r)  # results.json stays JSON

    # end floors twice as slow: the reference is the mean (1.5x the start)
    q2 = report.annotate(results(end_scale=2.0))["ratios"]
    assert q2["compute_time_per_tick_us"]["iterative_steering"]["p50_in_python_floors"] == \
        pytest.approx(10.0 / 7.5)
    assert q2["floors_used"]["compute_time_per_tick_us"]["steady"] is False


def test_a_slower_machine_gives_the_same_ratios():
    fast = results()
    slow = copy.deepcopy(fast)
    slow["floors"], slow["floors_end"] = floors(3.4), floors(3.4)
    for s in slow["compute_time_per_tick_us"].values():
        for k in ("p50", "p99", "max", "mean"):
            s[k] *= 3.4
    a = report.ratios(fast)["compute_time_per_tick_us"]
    b = report.ratios(slow)["compute_time_per_tick_us"]
    for law in a:
        for k, v in a[law].items():
            assert b[law][k] == pytest.approx(v)


def test_a_rerun_uses_its_own_floors_or_says_it_has_none():
    r = results()
    rerun = {"date": "2026-12-13 11:45:00", "floors": floors(2.0), "floors_end": floors(2.0)}
    r["reruns"] = {"lockstep_pr_setpoint": rerun,
                   "realtime_1khz": {"date": "2026-12-13 11:50:00"}}  # an old rerun, no floors
    q = report.annotate(r)["ratios"]
    assert q["lockstep_pr_setpoint"]["single"]["steps_per_second_over_ping_pong_floor"] == \
        pytest.approx(625.0 / 1250.0)
    assert q["floors_used"]["lockstep_pr_setpoint"]["origin"].startswith("rerun of 2026-12-13 11:45")
    assert rerun["floors_spread"]["steady"] is True
    used = q["floors_used"]["realtime_1khz"]
    assert used["same_run"] is False and "NOT the same run" in used["origin"]
    assert any("realtime_1khz" in w and "NOT the same run" in w for w in report.warnings(r))
    # the sections measured in the main run keep the main run's floors
    assert q["compute_time_per_tick_us"]["iterative_steering"]["p50_in_python_floors"] == \
        pytest.approx(2.0)


def test_table_prints_raw_figures_ratios_and_floors(capsys):
    report.print_table(report.annotate(results()))
    out = capsys.readouterr().out
    assert "=== floors, run of 2026-12-13 11:18:00 (measured" in out
    assert "load average 0.4 -> 0.4" in out
    assert "2026-12-13 11:18:00 -> 2026-12-13 11:30:00" in out
    assert "steady: largest change 0.0 %" in out
    assert "p50    10.0 (2.00x)" in out
    assert "p50 = 1.72 mj_steps of pr" in out
    assert "10.0x real time = 0.058 of the MuJoCo floor (172x)" in out
    assert "625 steps/s = 25% of the ping-pong floor (2500 steps/s)" in out
    assert "on time 100.00%, latency p50 200 us (0.50x) p99 900 us (1.00x)" in out
    assert "floors: ping-pong p50/p99 400/900 us, Python 5.0 us" in out
    assert "robustness" in out and "!!!" not in out


def test_table_warns_when_the_floors_moved(capsys):
    report.print_table(results(end_scale=1.3))  # not annotated: print_table does it
    out = capsys.readouterr().out
    assert out.count("FLOORS MOVED") == 2  # under the floors and again at the end
    assert out.rstrip().splitlines()[-1].startswith("!!! run of 2026-12-13 11:18:00: FLOORS MOVED")


def test_table_survives_failed_and_missing_sections(capsys):
    r = results()
    r["lockstep_pr_setpoint"] = {"error": "TimeoutExpired: experiment"}
    r["floors_end"] = {"error": "RuntimeError: ping-pong peers did not match"}
    del r["realtime_1khz"], r["robustness"]
    r["offline_runner_pr_setpoint"]["with_fault_detection"] = {"error": "boom"}
    report.print_table(r)
    out = capsys.readouterr().out
    assert "(failed: TimeoutExpired: experiment)" in out
    assert "floors at the end failed: RuntimeError" in out
    assert "whether the machine was steady is unknown" in out
    assert "=== realtime 1 kHz" in out and "(not measured)" in out
    assert "without_fault_detection" in out


def test_sections_rerun_together_share_one_floors_table(capsys):
    r = results()
    rerun = {"date": "2026-12-13 12:00:00", "floors": floors(), "floors_end": floors()}
    r["reruns"] = {"lockstep_pr_setpoint": rerun,
                   "realtime_1khz": json.loads(json.dumps(rerun))}  # as read back from JSON
    report.print_table(r)
    out = capsys.readouterr().out
    assert out.count("=== floors, ") == 2
    assert "=== floors, rerun of lockstep_pr_setpoint, realtime_1khz on 2026-12-13 12:00:00" in out


@pytest.fixture
def run_all(monkeypatch):
    """bench/run_all.py with every measurement replaced by a synthetic figure."""
    import run_all as module
    slow = iter([1.0, 1.5])  # the floors at the end 1.5x slower: not steady

    class NoChildren:
        def __init__(self, *args, **kwargs):
            self.procs = []

        def stop_all(self):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

    data = results()
    monkeypatch.setattr(module, "isolate", lambda: 170)
    monkeypatch.setattr(module, "Children", NoChildren, raising=False)
    monkeypatch.setattr(module, "floors_section", lambda children: floors(next(slow)))
    monkeypatch.setattr(module, "laws_section", lambda: data["compute_time_per_tick_us"])
    monkeypatch.setattr(module, "offline_section", lambda: data["offline_runner_pr_setpoint"])
    monkeypatch.setattr(module, "lockstep_section", lambda log_dir: data["lockstep_pr_setpoint"])
    monkeypatch.setattr(module, "realtime_section", lambda children, s: data["realtime_1khz"])
    return module


def test_run_all_measures_the_floors_at_the_start_and_the_end(run_all, tmp_path, capsys):
    out = tmp_path / "results.json"
    assert run_all.main(["--quick", "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    assert report.floor_values(r["floors"])["python_tick_us"] == 5.0
    assert report.floor_values(r["floors_end"])["python_tick_us"] == 7.5
    assert r["floors_spread"]["steady"] is False
    assert r["ratios"]["compute_time_per_tick_us"]["iterative_steering"][
        "p50_in_python_floors"] == pytest.approx(10.0 / 6.25)
    assert "FLOORS MOVED" in capsys.readouterr().out


def test_run_all_rerun_keeps_its_floors_with_it(run_all, tmp_path):
    out = tmp_path / "results.json"
    out.write_text(json.dumps(results()))
    assert run_all.main(["--only", "lockstep_pr_setpoint", "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["floors"] == results()["floors"]  # the main run's floors are left alone
    rerun = r["reruns"]["lockstep_pr_setpoint"]
    assert report.floor_values(rerun["floors_end"])["python_tick_us"] == 7.5
    assert rerun["floors_spread"]["steady"] is False
    used = r["ratios"]["floors_used"]["lockstep_pr_setpoint"]
    assert used["same_run"] and used["origin"].startswith("rerun of")
    assert r["ratios"]["floors_used"]["compute_time_per_tick_us"]["origin"].startswith("same run")
