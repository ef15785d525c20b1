"""make bench: every figure of the stack's speed and robustness, measured side by side.

Writes bench/results.json and prints a table. The floors (bench/floors.py: MuJoCo's raw step
rate, a bare rclpy ping-pong with the same message, executor and QoS, a fixed Python + numpy
loop) are measured at the start and again at the end (``floors``, ``floors_end``,
``floors_spread``: a run whose floors moved by more than 15 % says the machine was not steady);
every figure is quoted raw and as a ratio to the floors of the same run (``ratios``,
bench/report.py).

Usage: source env.sh && python bench/run_all.py [--quick] [--out bench/results.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import REPO, Children, executable, isolate, percentiles, write_json  # noqa: E402
from uam_experiments import child_processes  # noqa: E402
import floors  # noqa: E402
import report  # noqa: E402
from report import print_table  # noqa: E402,F401 - the table lives with the ratios
import realtime_loop  # noqa: E402
import robustness_sweep  # noqa: E402
import fault_sweep  # noqa: E402
import sweep_scale  # noqa: E402

CONFIG = REPO / "config"


def experiment(name, **changes):
    from uam_experiments.experiment_config import load_experiment
    exp = load_experiment(str(CONFIG / "experiments" / f"{name}.yaml"))
    if changes:
        values = dict(exp.values)
        values.update({f"experiment.{k}": v for k, v in changes.items()})
        exp = dataclasses.replace(exp, values=values)
    return exp


def offline(name, **kw):
    from uam_experiments.offline_runner import run_offline
    result = run_offline(experiment(name), **kw)
    return result


def lockstep(name: str, executor: str, out_dir: Path, realtime_priority: int = 50) -> dict:
    """One lockstep experiment through the nodes; ``realtime_priority`` for the simulator and
    the controller (the runner's default is 50; 0 measures the normal scheduler)."""
    import yaml
    label = f"{name}_{executor}_p{realtime_priority}"
    out = out_dir / label
    if out.exists():
        import shutil
        shutil.rmtree(out)
    config = yaml.safe_load((CONFIG / "experiments" / f"{name}.yaml").read_text())
    for node in ("sim_node", "controller_node"):
        section = config.setdefault(node, {}) or {}
        config[node] = section
        section.setdefault("ros__parameters", {})["realtime_priority"] = realtime_priority
    path = out_dir / f"{label}_config" / f"{name}.yaml"   # the file stem is the name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(config))
    # On a timeout or an exception (SIGINT of the benchmark) the experiment is stopped with
    # SIGINT first, so that it stops its own nodes; SIGKILL only after 30 s.
    proc = child_processes.run([executable("uam_experiments", "experiment"), str(path),
                                "--out", str(out), "--no-figures", "--quiet"], timeout=3600,
                               name=f"experiment_{label}", log_path=out_dir / f"{label}.log",
                               env={"UAM_EXECUTOR": executor}, sigint_grace=30.0)
    summary = json.loads((out / "summary.json").read_text())
    rate = summary.get("sim_seconds_per_wall_second", float("nan"))
    return {"executor": executor, "realtime_priority": realtime_priority,
            "criteria_met": summary.get("criteria_met"),
            "exit_code": proc.returncode, "sim_seconds_per_wall_second": rate,
            "steps_per_second": 1000.0 * rate, "goal_wall_time_s": summary.get("goal_wall_time_s"),
            "goal_sim_time_s": summary.get("goal_sim_time_s")}


#: the sections that measure the floors: at the start and at the end of every invocation
FLOOR_SECTIONS = ("floors", "floors_end")


def floors_section(children) -> dict:
    """The floors (bench/floors.py), measured at the start and again at the end of a run;
    bench/report.py compares the two and quotes every figure as a ratio to them."""
    measured_at = time.strftime("%Y-%m-%d %H:%M:%S")
    load = os.getloadavg()
    python = floors.python_floor()
    step_rate = {r: floors.mujoco_step_rate(r) for r in ("pr", "xyrr")}
    pingpong = {e: floors.ping_pong(children, e) for e in ("single", "events")}
    return {"mujoco_steps_per_second": step_rate, "ping_pong_us": pingpong,
            "python_floor_us": python, "measured_at": measured_at, "load_average": load}


def laws_section() -> dict:
    from uam_experiments.offline_runner import run_offline
    no_fault = {"faults.joints": [], "faults.kinds": [], "faults.at_times": [],
                "faults.fractions": [], "criteria.expected_faults": []}
    # Every tick in Python: the compiled loop's ticks have no compute time each.
    runs = {"iterative_steering": run_offline(experiment("pr_setpoint"), fused=False),
            "dfl_tracking": run_offline(experiment("xyrr_dfl"), fused=False),
            # (the fully actuated robot with no fault: computed torque all along)
            "computed_torque": run_offline(experiment("pr_fault", **no_fault), fused=False)}
    return {law: percentiles(res.compute_times, 1e6) for law, res in runs.items()}


def offline_section() -> dict:
    """Real-time factor of the offline runner (its ratios to the floors: bench/report.py)."""
    runs = {}
    for label, overrides in (("with_fault_detection", {}),
                             ("without_fault_detection",
                              {"supervisor_node": {"fault_detection.enabled": False}})):
        res = offline("pr_setpoint", overrides=overrides, record_every=10)
        runs[label] = {"sim_s": res.sim_time, "wall_s": res.wall_time,
                       "realtime_factor": res.sim_time / res.wall_time,
                       "goal_success": res.goal_success}
    return runs


def lockstep_section(log_dir) -> dict:
    """Lockstep steps/s per configuration (ratios to the ping-pong floor: bench/report.py)."""
    out = {}
    for e, priority in LOCKSTEP_CONFIGS:
        key = f"{e}_fifo" if priority else e
        out[key] = lockstep("pr_setpoint", e, log_dir, priority)
    return out


#: (executor, SCHED_FIFO priority of sim and controller)
LOCKSTEP_CONFIGS = (("single", 0), ("events", 0), ("events", 50))
#: name -> (executor, SCHED_FIFO priority of sim and controller, supervisor stream_intake,
#: layout); composed_single is what the experiment runner and the launch file start in
#: realtime by default, single_fifo what they start with the separate layout
#: (UAM_EXECUTOR=events gives the events rows).
REALTIME_CONFIGS = {
    "single": ("single", 0, "executor", "separate"),
    "single_fifo": ("single", 50, "executor", "separate"),
    "single_fifo_poll": ("single", 50, "poll", "separate"),
    "events": ("events", 0, "executor", "separate"),
    "events_fifo": ("events", 50, "executor", "separate"),
    "events_fifo_poll": ("events", 50, "poll", "separate"),
    "composed_single": ("single", 50, "executor", "composed"),
    "composed": ("events", 50, "executor", "composed"),
}


def realtime_section(children, seconds: float) -> dict:
    """Every configuration; one that fails (e.g. goals refused on a machine that cannot
    hold the rate) records its error and the others still run."""
    out = {}
    for name, (executor, priority, intake, layout) in REALTIME_CONFIGS.items():
        try:
            out[name] = realtime_loop.run(children, seconds, executor,
                                          realtime_priority=priority,
                                          supervisor_intake=intake, layout=layout)
        except RuntimeError as error:
            out[name] = {"error": str(error), "executor": executor, "layout": layout}
            print(f"  realtime {name} failed: {error}", flush=True)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(HERE / "results.json"))
    parser.add_argument("--quick", action="store_true",
                        help="shorter realtime run, no robustness sweep (for a smoke test)")
    parser.add_argument("--only", action="append", default=[], metavar="SECTION",
                        help="recompute only this section of the existing --out file "
                             "(fault_sweep runs only when named here) "
                             "(repeatable; the floors are measured again around the rerun and "
                             "kept with it under reruns.SECTION, its ratios use them)")
    args = parser.parse_args(argv)
    domain = isolate()
    log_dir = REPO / "log" / "bench"
    children = Children(log_dir)
    results = {}
    if args.only and Path(args.out).exists():
        results = json.loads(Path(args.out).read_text())
    stamp = {"ros_domain_id": domain, "machine": {"cpus": os.cpu_count(),
                                                  "load_average_at_start": os.getloadavg()},
             "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    if args.only:
        results.setdefault("reruns", {}).update({name: stamp for name in args.only})
    else:
        results.update(stamp)
    floors_slot = stamp if args.only else results  # where this invocation's floors go
    sections = [("floors", lambda: floors_section(children)),
                ("compute_time_per_tick_us", laws_section),
                ("offline_runner_pr_setpoint", offline_section),
                ("lockstep_pr_setpoint", lambda: lockstep_section(log_dir)),
                ("realtime_1khz", lambda: realtime_section(children,
                                                           5.0 if args.quick else 30.0))]
    if not args.quick:
        sections.append(("robustness", lambda: robustness_sweep.sweep(str(CONFIG))))
        sections.append(("sweep_scale", sweep_scale.measure))
    if "fault_sweep" in args.only:  # 20-25 min on its own: only when asked for by name
        sections.append(("fault_sweep", fault_sweep.run))
    sections.append(("floors_end", lambda: floors_section(children)))
    if args.only:  # a rerun measures floors of its own, at its start and end
        sections = [(name, section) for name, section in sections
                    if name in args.only or name in FLOOR_SECTIONS]
    with children:  # a SIGINT or SIGTERM of the benchmark stops the nodes too
        for name, section in sections:
            print(f"{name} ...", flush=True)
            target = floors_slot if name in FLOOR_SECTIONS else results
            try:
                target[name] = section()
            except Exception as error:  # noqa: BLE001 - keep the other figures
                target[name] = {"error": f"{type(error).__name__}: {error}"}
                print(f"  {name} failed: {error}", flush=True)
            report.annotate(results)  # floors' spread and every figure's ratios
            write_json(Path(args.out), results)  # partial results survive a later failure
    write_json(Path(args.out), results)
    try:
        print_table(results)
    except (KeyError, TypeError) as error:  # a failed section: its error is in the JSON
        print(f"(table incomplete: {error!r}; see {args.out})")
    if "summary" in (results.get("fault_sweep") or {}) and "fault_sweep" in args.only:
        print(fault_sweep.table(results["fault_sweep"]["summary"]))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
