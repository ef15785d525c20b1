"""Sweeps at scale (issue 17): the offline runner's real-time factor with and without the
fault observer, and the cases per second of a 200-case sweep on one Dask worker and on
two, each beside the MuJoCo floor measured in the same run.

* ``mujoco_floor``: ``mj_step`` of the robot's model in a tight loop (bench/floors.py),
  as a real-time factor at the experiment's physics step (steps/s x dt).
* ``offline_pr_setpoint``: ``run_offline(pr_setpoint)`` (iterative steering: its
  commands, PD and coasts in the compiled loop, its decisions in Python) with the
  supervisor's momentum observer and detector on, and off, and in Python
  (``fused=False``) with the observer on;
* ``offline_pr_fault``: ``run_offline(pr_fault)`` (computed torque on pr_full, q2's
  actuator lost at 1 s, isolated, steering to the goal), compiled and in Python;
* ``offline_pr_full_regulate``: ``run_offline(pr_full_regulate)`` (computed torque, 3.5 s
  kept after the goal: 4.8 s of sim time) in the compiled loop (observer and model
  calibration on, as the experiment has them; and without the calibration) and in Python
  (``fused=False``), side by side; best of ``--repeats`` runs each (the machine's other
  load only slows a run down), with the median too, and the share of the floor.
* ``offline_xyrr_dfl``: ``run_offline(xyrr_dfl)`` (DFL tracking of the paper's plan,
  Figs. 3-6, then its hold: the plan built in Python, every tick but the hold's first in
  the compiled loop) with the observer and calibration on, without the calibration,
  without the observer, and in Python;
* ``offline_xyrr_fault``: ``run_offline(xyrr_fault)`` (computed torque on xyrr_full, q3
  and q4 lost at 1 s, isolated, DFL planned from the moving state in Python and tracked),
  compiled and in Python;
* ``cases_in_process``: the first ``--in-process`` cases of that sweep run one after the
  other in this process, in the compiled loop and in Python (``fused=False``), alternated
  case by case: the loop's gain per case on the same machine, without Dask.
* ``sweep``: config/sweeps/ct_start_grid.yaml (200 cases: computed torque on pr_full from a
  20 x 10 grid of starts, the observer on) on a local cluster of 1 worker, then 2; cases/s
  from the first task submitted to the last row written (the cluster's start-up apart).

Usage: source env.sh && python bench/sweep_scale.py [--out bench/results.json] [--cases N]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import floors  # noqa: E402
from common import REPO, write_json  # noqa: E402
from uam_experiments.experiment_config import load_experiment  # noqa: E402
from uam_experiments.offline_runner import run_offline  # noqa: E402
from uam_experiments.sweeps.sweep_file import load_sweep  # noqa: E402
from uam_experiments.sweeps.sweep_runner import run_sweep  # noqa: E402
from uam_experiments.sweeps.sweep_table import read_rows  # noqa: E402

CONFIG = REPO / "config"
PHYSICS_DT = 1e-3      # s, the experiments' (sim_node physics_dt default)


def offline_factors(name: str, configurations, repeats: int, **run) -> dict:
    """``{label: factors}`` of ``run_offline(name)`` for each ``(label, kwargs)``, the
    configurations alternated run by run (side by side in time)."""
    experiment = load_experiment(str(CONFIG / "experiments" / f"{name}.yaml"))
    run_offline(experiment, record_every=10)      # kernels and the compiled loop ready
    factors = {label: [] for label, _ in configurations}
    last = {}
    for _ in range(repeats):
        for label, kwargs in configurations:
            result = run_offline(experiment, record_every=10, **run, **kwargs)
            assert result.goal_success, result.goal_message
            factors[label].append(result.sim_time / result.wall_time)
            last[label] = result
    return {label: {"realtime_factor_best": max(f),
                    "realtime_factor_median": statistics.median(f),
                    "sim_s": last[label].sim_time, "runs": repeats,
                    "compiled_ticks": last[label].fused_ticks,
                    "compiled_note": last[label].fused_note}
            for label, f in factors.items()}


NO_OBSERVER = {"supervisor_node": {"fault_detection.enabled": False}}
NO_CALIBRATION = {"controller_node": {"calibration.enabled": False}}


def in_process_rates(cases: int) -> dict:
    """Cases/s of the sweep's first ``cases`` run here, compiled and in Python."""
    from uam_experiments.experiment_config import experiment_from_document
    sweep = load_sweep(str(CONFIG / "sweeps" / "ct_start_grid.yaml"))
    walls = {"compiled_loop": [], "python": []}
    for case in sweep.cases[:cases]:
        experiment = experiment_from_document(case.document, case.experiment)
        for label, fused in (("compiled_loop", True), ("python", False)):
            began = time.perf_counter()
            result = run_offline(experiment, record_every=case.run["record_every"],
                                 stop_after_goal=case.run["stop_after_goal"], fused=fused)
            walls[label].append(time.perf_counter() - began)
            assert result.goal_success, result.goal_message
    out = {label: {"cases_per_s": len(w) / sum(w), "case_wall_s_median": statistics.median(w)}
           for label, w in walls.items()}
    out["cases"] = cases
    out["compiled_over_python"] = (out["compiled_loop"]["cases_per_s"]
                                   / out["python"]["cases_per_s"])
    return out


def sweep_rates(cases: int) -> dict:
    sweep = load_sweep(str(CONFIG / "sweeps" / "ct_start_grid.yaml"))
    sweep = dataclasses.replace(sweep, cases=sweep.cases[:cases])
    out = {"sweep": sweep.name, "cases": len(sweep.cases)}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory(prefix="uam-sweep-bench-") as tmp:
            run = run_sweep(sweep, tmp, workers=workers, progress=False)
            rows = read_rows(f"{tmp}/cases.csv")
        out[f"workers_{workers}"] = {
            "cases_per_s": run.cases_per_s, "wall_s": run.wall_s,
            "success_fraction": sum(r["success"] for r in rows) / len(rows),
            "errors": sum(bool(r["error"]) for r in rows),
            "case_wall_s_median": statistics.median(r["wall_time_s"] for r in rows
                                                    if math.isfinite(r["wall_time_s"])),
            "sim_s_per_case_median": statistics.median(r["sim_time_s"] for r in rows
                                                       if math.isfinite(r["sim_time_s"]))}
    out["speedup_2_over_1"] = out["workers_2"]["cases_per_s"] / out["workers_1"]["cases_per_s"]
    return out


def measure(cases: int = 200, repeats: int = 3, in_process: int = 50) -> dict:
    """Every figure of this script, with the floors before and after."""
    began = time.strftime("%Y-%m-%d %H:%M:%S")
    floor_pr = floors.mujoco_step_rate("pr")
    floor_full = floors.mujoco_step_rate("pr_full")
    offline = offline_factors("pr_setpoint", [
        ("with_fault_observer", {}), ("without_fault_observer", {"overrides": NO_OBSERVER}),
        ("with_fault_observer_without_calibration", {"overrides": NO_CALIBRATION}),
        ("python_with_fault_observer", {"fused": False})], repeats)
    offline["compiled_over_python"] = (offline["with_fault_observer"]["realtime_factor_median"]
                                       / offline["python_with_fault_observer"]
                                       ["realtime_factor_median"])
    fault = offline_factors("pr_fault", [("compiled_loop", {}), ("python", {"fused": False})],
                            repeats)
    fault["compiled_over_python"] = (fault["compiled_loop"]["realtime_factor_median"]
                                     / fault["python"]["realtime_factor_median"])
    ct = offline_factors("pr_full_regulate", [
        ("compiled_loop", {}), ("compiled_loop_without_calibration",
                                {"overrides": NO_CALIBRATION}),
        ("python", {"fused": False})], repeats, stop_after_goal=3.5)
    dfl = offline_factors("xyrr_dfl", [
        ("with_fault_observer", {}), ("with_fault_observer_without_calibration",
                                      {"overrides": NO_CALIBRATION}),
        ("without_fault_observer", {"overrides": NO_OBSERVER}),
        ("python_with_fault_observer", {"fused": False})], repeats)
    dfl["compiled_over_python"] = (dfl["with_fault_observer"]["realtime_factor_median"]
                                   / dfl["python_with_fault_observer"]
                                   ["realtime_factor_median"])
    xyrr_fault = offline_factors("xyrr_fault", [("compiled_loop", {}),
                                                ("python", {"fused": False})], repeats)
    xyrr_fault["compiled_over_python"] = (xyrr_fault["compiled_loop"]["realtime_factor_median"]
                                          / xyrr_fault["python"]["realtime_factor_median"])
    floor_xyrr = floors.mujoco_step_rate("xyrr")
    floor_xyrr_full = floors.mujoco_step_rate("xyrr_full")
    here = in_process_rates(in_process)
    sweep = sweep_rates(cases)
    floor_end = floors.mujoco_step_rate("pr")
    floor = {"pr_steps_per_s": floor_pr, "pr_full_steps_per_s": floor_full,
             "pr_steps_per_s_end": floor_end,
             "pr_realtime_factor": floor_pr * PHYSICS_DT,
             "pr_full_realtime_factor": floor_full * PHYSICS_DT,
             "xyrr_steps_per_s": floor_xyrr, "xyrr_full_steps_per_s": floor_xyrr_full,
             "xyrr_realtime_factor": floor_xyrr * PHYSICS_DT,
             "xyrr_full_realtime_factor": floor_xyrr_full * PHYSICS_DT}
    for entries, robot in ((offline, "pr"), (ct, "pr_full"), (fault, "pr_full"),
                           (dfl, "xyrr"), (xyrr_fault, "xyrr_full")):
        for entry in (e for e in entries.values() if isinstance(e, dict)):
            entry["fraction_of_mujoco_floor"] = (entry["realtime_factor_best"]
                                                 / floor[f"{robot}_realtime_factor"])
    ct["compiled_over_python"] = (ct["compiled_loop"]["realtime_factor_median"]
                                  / ct["python"]["realtime_factor_median"])
    return {"date": began, "mujoco_floor": floor, "offline_pr_setpoint": offline,
            "offline_pr_full_regulate": ct, "offline_pr_fault": fault,
            "offline_xyrr_dfl": dfl, "offline_xyrr_fault": xyrr_fault,
            "cases_in_process": here,
            "sweep_ct_start_grid": sweep}


def lines(result: dict) -> list[str]:
    floor = result["mujoco_floor"]
    out = [f"MuJoCo floor: pr {floor['pr_steps_per_s'] / 1e3:.1f} k steps/s "
           f"({floor['pr_realtime_factor']:.0f}x real time; "
           f"{floor['pr_steps_per_s_end'] / 1e3:.1f} k at the end), pr_full "
           f"{floor['pr_full_steps_per_s'] / 1e3:.1f} k, xyrr "
           f"{floor['xyrr_steps_per_s'] / 1e3:.1f} k ({floor['xyrr_realtime_factor']:.0f}x), "
           f"xyrr_full {floor['xyrr_full_steps_per_s'] / 1e3:.1f} k"]
    sections = ("offline_pr_setpoint", "offline_pr_full_regulate", "offline_pr_fault",
                "offline_xyrr_dfl", "offline_xyrr_fault")
    for section in sections:
        for label, entry in result[section].items():
            if not isinstance(entry, dict):
                continue
            out.append(f"{section} {label}: {entry['realtime_factor_best']:.1f}x real time "
                       f"(median {entry['realtime_factor_median']:.1f}x), "
                       f"{entry['fraction_of_mujoco_floor']:.3f} of the floor")
    for section in sections:
        out.append(f"{section} compiled loop over Python (medians): "
                   f"{result[section]['compiled_over_python']:.1f}x")
    h = result["cases_in_process"]
    out.append(f"{h['cases']} cases in this process: compiled loop "
               f"{h['compiled_loop']['cases_per_s']:.1f} cases/s, Python "
               f"{h['python']['cases_per_s']:.2f} cases/s ({h['compiled_over_python']:.1f}x)")
    s = result["sweep_ct_start_grid"]
    for workers in (1, 2):
        w = s[f"workers_{workers}"]
        out.append(f"sweep {s['sweep']} ({s['cases']} cases) on {workers} worker(s): "
                   f"{w['cases_per_s']:.2f} cases/s ({w['wall_s']:.0f} s), success "
                   f"{w['success_fraction']:.2f}, errors {w['errors']}")
    out.append(f"2 workers over 1: {s['speedup_2_over_1']:.2f}x")
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(HERE / "results.json"),
                        help="JSON file whose 'sweep_scale' section is (re)written")
    parser.add_argument("--cases", type=int, default=200, help="cases of the sweep")
    parser.add_argument("--repeats", type=int, default=3, help="offline runs per figure")
    parser.add_argument("--in-process", type=int, default=50,
                        help="cases run in this process, compiled and in Python")
    args = parser.parse_args(argv)
    result = measure(args.cases, args.repeats, args.in_process)
    path = Path(args.out)
    data = json.loads(path.read_text()) if path.exists() else {}
    data["sweep_scale"] = result
    write_json(path, data)
    for line in lines(result):
        print(line)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
