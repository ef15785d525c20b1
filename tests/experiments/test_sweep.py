"""The sweep command: sweep files are checked before anything runs, every case runs
offline on Dask (a local cluster, or an existing scheduler with two workers), rows land in
the table as cases end, a rerun resumes, a failing case is a row with its error."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from multiprocessing import resource_tracker

from uam_common.parameters import ParameterError
from uam_experiments.experiment_config import experiment_from_document
from uam_experiments.offline_runner import run_offline
from uam_experiments.sweeps.sweep_axes import apply_axes
from uam_experiments.sweeps.sweep_case import failed_row, judge, run_case
from uam_experiments.sweeps.sweep_command import main as sweep_main
from uam_experiments.sweeps.sweep_file import load_sweep, sweep_from_document
from uam_experiments.sweeps.sweep_runner import run_sweep
from uam_experiments.sweeps.sweep_summary import success_grid_figure, summarize
from uam_experiments.sweeps.sweep_table import WORKER_ERROR, append_row, done_keys, read_rows

REPO = Path(__file__).resolve().parents[2]

# The stdlib's resource tracker is started by the first spawned worker and lives as long
# as this process: start it before any test so that it is not a process a test left.
resource_tracker.ensure_running()


@dataclasses.dataclass
class FaultReportLike:
    joint_name: str
    detection_time: float
SWEEPS = REPO / "config" / "sweeps"

#: computed torque on the fully actuated PR robot, 0.5 s quintic: ~1.3 s of sim time
SHORT = {"experiment": {
    "name": "ct_short", "robot": "pr_full", "mode": "lockstep", "duration": 3.0,
    "figures": "pr", "start": {"position": [0.3, 0.2]},
    "goal": {"action": "regulate", "positions": [0.0, 0.0], "position_tolerance": 1e-3,
             "velocity_tolerance": 1e-3}},
    "supervisor_node": {"ros__parameters": {"regulate_duration": 0.5}}}


@pytest.fixture
def config(tmp_path):
    """A config tree with the short experiment; returns a writer of sweep files."""
    (tmp_path / "config" / "experiments").mkdir(parents=True)
    (tmp_path / "config" / "sweeps").mkdir()
    (tmp_path / "config" / "experiments" / "ct_short.yaml").write_text(yaml.safe_dump(SHORT))

    def write(name: str, body: dict) -> str:
        path = tmp_path / "config" / "sweeps" / f"{name}.yaml"
        path.write_text(yaml.safe_dump({"sweep": {"name": name, **body}}, sort_keys=False))
        return str(path)
    return write


def grid_sweep(config, name="grid4", q1=(0.1, 0.3), q2=(-0.2, 0.2)):
    return config(name, {"experiments": ["ct_short"],
                         "axes": {"start.q1": list(q1), "start.q2": list(q2)},
                         "figure": {"x": "start.q1", "y": "start.q2"}})


# ---------------------------------------------------------------- sweep files
def test_every_sweep_file_of_the_repo_loads_and_names_its_cases():
    files = sorted(SWEEPS.glob("*.yaml"))
    assert files
    for path in files:
        sweep = load_sweep(str(path))
        assert sweep.cases and len({c.key for c in sweep.cases}) == len(sweep.cases)


def test_the_robustness_sweep_file_holds_the_benchmark_cases():
    sweep = load_sweep(str(SWEEPS / "robustness.yaml"))
    assert len(sweep.cases) == 2 * (4 + 2 + 2 + 1)
    by = {(c.experiment, c.category) for c in sweep.cases}
    assert ("pr_fault", "delay") in by and ("pr_setpoint", "model_mismatch") in by
    delayed = [c for c in sweep.cases if c.category == "delay"]
    assert all(c.run["delay_steps"] == 1 for c in delayed)


def test_a_grid_makes_the_product_of_its_axes_and_a_range_its_linspace(config):
    path = config("lin", {"experiments": ["ct_short"],
                          "axes": {"start.q1": {"from": 0.0, "to": 0.4, "num": 3},
                                   "seed": [1, 2]}})
    sweep = load_sweep(path)
    assert [c.values for c in sweep.cases] == [
        {"start.q1": a, "seed": s} for a in (0.0, 0.2, 0.4) for s in (1, 2)]
    assert sweep.cases[1].document["experiment"]["start"]["position"] == [0.0, 0.2]
    assert sweep.cases[1].run["noise_seed"] == 2


@pytest.mark.parametrize("body, field", [
    ({"axes": {"wobble": [1]}}, "sweep.axes.wobble"),
    ({"axes": {"start.q9": [0.1]}}, "sweep.axes.start.q9"),
    ({"axes": {"start.q1": [float("nan")]}}, "sweep.axes.start.q1[0]"),
    ({"axes": {"start.q1": {"from": 0, "to": 1, "num": 0}}}, "sweep.axes.start.q1.num"),
    ({"axes": {"start.q1": [0.1]}, "figure": {"x": "start.q1", "y": "seed"}},
     "sweep.figure.y"),
    ({"axes": {"delay_steps": [0.5]}}, "delay_steps"),
    ({"axes": {"seed": ["1"]}}, "seed"),
    ({"axes": {"delay_steps": [None]}}, "delay_steps"),
    ({"axes": {"sim_node.command_timeout": [1.0]}}, "sweep.axes.sim_node.command_timeout"),
    ({"axes": {"seed": [1]}, "stop_after_goal": float("nan")}, "sweep.stop_after_goal"),
    ({"axes": {"start.q1": [99.0]}}, "experiment.start.position"),
    ({"axes": {"sim_node.position_noise": [-1.0]}}, "sim_node.position_noise"),
    ({"experiments": ["no_such"], "axes": {"seed": [1]}}, "sweep.experiments[0]"),
    ({"axes": {"seed": [1]}, "categories": {"a": {"seed": [1]}}}, "sweep.categories"),
    ({"axes": {"seed": [1]}, "colour": "red"}, "sweep.colour"),
])
def test_a_bad_sweep_file_is_refused_naming_the_field(config, body, field):
    body = {"experiments": ["ct_short"], **body}
    with pytest.raises(ParameterError) as caught:
        load_sweep(config("bad", body))
    assert caught.value.name == field


def test_axes_set_both_models_the_plant_friction_and_the_run(config):
    base = SHORT
    doc, run = apply_axes(base, {"mass_scale": 1.1, "friction": 0.02, "delay_steps": 2,
                                 "controller_node.brake.damping": 3.0}, ["q1", "q2"])
    assert doc["controller_node"]["ros__parameters"]["model"]["mass_scale"] == 1.1
    assert doc["supervisor_node"]["ros__parameters"]["model"]["mass_scale"] == 1.1
    assert doc["sim_node"]["ros__parameters"]["friction"] == [0.02, 0.02]
    assert doc["controller_node"]["ros__parameters"]["brake"]["damping"] == 3.0
    assert run == {"delay_steps": 2, "noise_seed": None}
    assert "controller_node" not in base        # the base document is left as it was


# ---------------------------------------------------------------- cases and judging
def test_a_case_is_judged_by_its_experiments_criteria(config):
    sweep = load_sweep(grid_sweep(config))
    row = run_case(sweep.cases[0])
    assert row["success"], row["why"]
    assert 0.5 < row["goal_time_s"] < 3.0 and row["final_error"] < 1e-3
    assert row["peak_effort"] > 0 and row["isolated"] == ""

    experiment = experiment_from_document(sweep.cases[0].document)
    result = run_offline(experiment, record_every=10)
    # the same run, with a fault reported on q1, then with the goal missed
    alarm = dataclasses.replace(result, faults=[FaultReportLike("q1", 0.2)])
    ok, why, _ = judge(experiment, alarm)
    assert not ok and why.startswith("false alarm ['q1']")
    missed = dataclasses.replace(result, goal_success=False, goal_message="timed out")
    assert judge(experiment, missed)[:2] == (False, "goal: timed out")


def test_a_case_that_raises_is_a_row_with_its_error(config, tmp_path):
    sweep = load_sweep(grid_sweep(config))
    broken = dataclasses.replace(sweep.cases[0], document={"experiment": {"robot": "x"}})
    row = run_case(broken)
    assert row["success"] is False and row["why"].startswith("error: ParameterError")
    assert "Traceback" in row["error"]
    # every figure of it reads back as a number (nan), none as the text "None"
    append_row(str(tmp_path / "t.csv"), row, sweep.axes)
    (back,) = read_rows(str(tmp_path / "t.csv"))
    for name in ("goal_time_s", "final_error", "peak_effort", "detection_delay_s"):
        assert isinstance(back[name], float) and math.isnan(back[name]), name


def test_a_fault_detected_before_its_onset_fails_even_beside_one_in_time(config):
    sweep = load_sweep(grid_sweep(config))
    document = dict(sweep.cases[0].document)
    document["experiment"] = {**document["experiment"], "robot": "pr_full",
                              "faults": {"joints": ["q1", "q2"], "kinds": ["torque_loss"] * 2,
                                         "at_times": [0.5, 0.5], "fractions": [0.0, 0.0]},
                              "criteria": {"expected_faults": ["q1", "q2"]}}
    experiment = experiment_from_document(document)
    result = run_offline(experiment_from_document(sweep.cases[0].document), record_every=10)
    both = dataclasses.replace(result, faults=[FaultReportLike("q1", 0.4),
                                               FaultReportLike("q2", 0.52)])
    ok, why, _ = judge(experiment, both)
    assert not ok and why.startswith("q1 detected -0.100 s after its fault")


def test_a_worker_failure_a_changed_case_and_a_row_cut_short_run_again(config, tmp_path):
    sweep = load_sweep(grid_sweep(config, "grid2", q1=(0.1,), q2=(0.2, -0.2)))
    first, second = sweep.cases
    table = str(tmp_path / "cases.csv")
    append_row(table, run_case(first), sweep.axes)
    append_row(table, failed_row(second, f"{WORKER_ERROR}: KilledWorker: gone", "x"),
               sweep.axes)
    digests = {c.key: c.digest for c in sweep.cases}
    assert done_keys(table, sweep.axes, digests) == {first.key}
    changed = dict(digests, **{first.key: "another case"})
    assert done_keys(table, sweep.axes, changed) == set()
    with open(table, "a", encoding="utf-8") as stream:
        stream.write(f"{second.key},ct_short,grid")          # killed mid-row
    assert done_keys(table, sweep.axes, digests) == {first.key}
    append_row(table, run_case(second), sweep.axes)
    assert done_keys(table, sweep.axes, digests) == {first.key, second.key}


# ---------------------------------------------------------------- Dask
def test_a_local_sweep_writes_every_case_resumes_and_records_a_failing_one(config, tmp_path):
    sweep = load_sweep(grid_sweep(config))
    broken = dataclasses.replace(sweep.cases[-1], key="ct_short/grid/broken",
                                 document={"experiment": {"robot": "x"}})
    with_failure = dataclasses.replace(sweep, cases=(*sweep.cases, broken))
    out = tmp_path / "out"
    run = run_sweep(with_failure, str(out), workers=2, progress=False)
    assert (run.ran, run.skipped, run.workers) == (5, 0, 2)
    rows = {r["key"]: r for r in read_rows(str(out / "cases.csv"))}
    assert set(rows) == {c.key for c in with_failure.cases}
    assert all(rows[c.key]["success"] for c in sweep.cases)
    assert rows[broken.key]["success"] is False and rows[broken.key]["error"]
    assert rows[sweep.cases[0].key]["start.q1"] == 0.1      # axes read back as given
    again = run_sweep(with_failure, str(out), workers=1, progress=False)
    assert (again.ran, again.skipped) == (0, 5)
    # a case lost from the table is run again, the others are not
    lines = (out / "cases.csv").read_text().splitlines()
    (out / "cases.csv").write_text("\n".join(l for l in lines if "q2=-0.2" not in l
                                             or "q1=0.1" not in l) + "\n")
    third = run_sweep(with_failure, str(out), workers=1, progress=False)
    assert (third.ran, third.skipped) == (1, 4)
    assert len(read_rows(str(out / "cases.csv"))) == 5


def test_a_table_of_another_sweep_is_not_mixed_in(config, tmp_path):
    first = load_sweep(grid_sweep(config, q1=(0.1,), q2=(0.2,)))
    run_sweep(first, str(tmp_path / "o"), workers=1, progress=False)
    other = load_sweep(config("other", {"experiments": ["ct_short"],
                                        "axes": {"goal.q1": [0.1]}}))
    with pytest.raises(ParameterError) as caught:
        run_sweep(other, str(tmp_path / "o"), workers=1, progress=False)
    assert caught.value.name == "--out"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_same_sweep_runs_on_an_existing_scheduler_with_two_workers(config, tmp_path,
                                                                       processes):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = str(Path(sys.executable).with_name("dask"))
    processes.start([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                     "--no-dashboard"], name="dask-scheduler")
    for k in range(2):
        processes.start([dask, "worker", address, "--nthreads", "1", "--nworkers", "1",
                         "--no-dashboard", "--name", f"w{k}"], name=f"dask-worker-{k}")
    from dask.distributed import Client
    deadline = time.monotonic() + 60
    while True:
        try:
            with Client(address, timeout="2s") as client:
                if len(client.scheduler_info(n_workers=-1)["workers"]) == 2:
                    break
        except OSError:
            pass
        assert time.monotonic() < deadline, "the scheduler and its two workers did not start"
        time.sleep(0.5)
    sweep = load_sweep(grid_sweep(config, "grid6", q1=(0.1, 0.2, 0.3)))
    run = run_sweep(sweep, str(tmp_path / "out"), scheduler=address, progress=False)
    assert (run.ran, run.workers, run.scheduler) == (6, 2, address)
    rows = read_rows(str(tmp_path / "out" / "cases.csv"))
    assert len(rows) == 6 and all(r["success"] for r in rows)
    assert {r["worker"] for r in rows} == {"w0", "w1"}


# ---------------------------------------------------------------- summary, figure, CLI
def test_the_summary_counts_per_category_and_the_grid_shows_the_fraction(tmp_path):
    rows = [{"experiment": "e", "category": c, "success": s, "error": "", "goal_time_s": t,
             "peak_effort": p, "a": a, "b": b}
            for c, s, t, p, a, b in [("x", True, 1.0, 2.0, 0, 0), ("x", False, math.nan, 5.0,
                                                                     0, 0),
                                     ("x", True, 3.0, 1.0, 1, 0), ("y", True, 2.0, 4.0, 1, 1)]]
    s = summarize(rows)
    x = s["by_category"]["e"]["x"]
    assert (x["cases"], x["success_fraction"], x["peak_effort"]["max"]) == (3, 2 / 3, 5.0)
    assert x["time_to_goal_s"]["p50"] == 2.0 and x["time_to_goal_s"]["max"] == 3.0
    assert s["success_fraction"] == 0.75
    grid = success_grid_figure(rows, "a", "b", str(tmp_path / "g.png"))
    assert grid["x"] == [0, 1] and grid["y"] == [0, 1]
    assert grid["fraction"][0, 0] == 0.5 and grid["fraction"][0, 1] == 1.0
    assert math.isnan(grid["fraction"][1, 0]) and grid["fraction"][1, 1] == 1.0
    assert (tmp_path / "g.png").stat().st_size > 1000


def test_the_command_writes_table_summary_and_figure(config, tmp_path, capsys):
    path = grid_sweep(config)
    out = tmp_path / "cli"
    assert sweep_main([path, "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cases"] == 4 and summary["success_fraction"] == 1.0
    assert summary["run"]["ran"] == 4 and summary["run"]["cases_per_s"] > 0
    assert (out / "success_grid.png").stat().st_size > 1000
    assert "ct_short" in capsys.readouterr().out
    assert sweep_main([str(tmp_path / "none.yaml"), "--out", str(out)]) == 2


def test_the_installed_sweep_executable_refuses_a_bad_file(tmp_path):
    exe = REPO / "install" / "uam_experiments" / "lib" / "uam_experiments" / "sweep"
    bad = tmp_path / "bad.yaml"
    base = REPO / "config" / "experiments" / "pr_setpoint.yaml"
    bad.write_text(f"sweep: {{name: bad, experiments: ['{base}'], axes: {{wobble: [1]}}}}\n")
    done = subprocess.run([str(exe), str(bad), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ})
    assert done.returncode == 2
    assert "sweep.axes.wobble" in done.stderr


# ---------------------------------------------------------------- the benchmark's sweep
def test_the_benchmarks_sweep_counts_cases_on_one_worker_and_on_two():
    # bench/sweep_scale.py on 4 of its 200 cases (nothing about speed is asserted)
    sys.path.insert(0, str(REPO / "bench"))
    import sweep_scale
    out = sweep_scale.sweep_rates(4)
    assert out["cases"] == 4 and out["sweep"] == "ct_start_grid"
    for workers in (1, 2):
        w = out[f"workers_{workers}"]
        assert w["success_fraction"] == 1.0 and w["errors"] == 0 and w["cases_per_s"] > 0
    assert len(load_sweep(str(SWEEPS / "ct_start_grid.yaml")).cases) == 200


def test_the_benchmarks_offline_figures_run_compiled_and_in_python_side_by_side():
    sys.path.insert(0, str(REPO / "bench"))
    import sweep_scale
    out = sweep_scale.offline_factors("pr_full_regulate", [("compiled", {}),
                                                           ("python", {"fused": False})], 1)
    assert out["compiled"]["compiled_ticks"] > 1000 and out["compiled"]["compiled_note"] == ""
    assert out["python"]["compiled_ticks"] == 0
    assert out["compiled"]["sim_s"] == out["python"]["sim_s"]
