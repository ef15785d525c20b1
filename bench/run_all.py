"""make bench: every figure of the stack's speed and robustness, measured side by side.

Writes bench/results.json and prints a table. All figures of one run come from the same
machine state; each is quoted with its floor measured in the same run (MuJoCo's raw step
rate, a bare rclpy ping-pong with the same message, executor and QoS).

Usage: source env.sh && python bench/run_all.py [--quick] [--out bench/results.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import REPO, Children, executable, isolate, percentiles, write_json  # noqa: E402
import floors  # noqa: E402
import realtime_loop  # noqa: E402
import robustness_sweep  # noqa: E402

CONFIG = REPO / "config"


def experiment(name, **changes):
    from uam_control.experiment_config import load_experiment
    exp = load_experiment(str(CONFIG / "experiments" / f"{name}.yaml"))
    if changes:
        values = dict(exp.values)
        values.update({f"experiment.{k}": v for k, v in changes.items()})
        exp = dataclasses.replace(exp, values=values)
    return exp


def offline(name, **kw):
    from uam_control.offline_runner import run_offline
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
    env = dict(os.environ, UAM_EXECUTOR=executor)
    proc = subprocess.run([executable("uam_control", "experiment"), str(path),
                           "--out", str(out), "--no-figures", "--quiet"], env=env,
                          capture_output=True, text=True, timeout=3600)
    summary = json.loads((out / "summary.json").read_text())
    rate = summary.get("sim_seconds_per_wall_second", float("nan"))
    return {"executor": executor, "realtime_priority": realtime_priority,
            "criteria_met": summary.get("criteria_met"),
            "exit_code": proc.returncode, "sim_seconds_per_wall_second": rate,
            "steps_per_second": 1000.0 * rate, "goal_wall_time_s": summary.get("goal_wall_time_s"),
            "goal_sim_time_s": summary.get("goal_sim_time_s")}


def floors_section(children) -> dict:
    step_rate = {r: floors.mujoco_step_rate(r) for r in ("pr", "xyrr")}
    pingpong = {e: floors.ping_pong(children, e) for e in ("single", "events")}
    return {"mujoco_steps_per_second": step_rate, "ping_pong_us": pingpong}


def laws_section() -> dict:
    from uam_control.offline_runner import run_offline
    no_fault = {"faults.joints": [], "faults.kinds": [], "faults.at_times": [],
                "faults.fractions": [], "criteria.expected_faults": []}
    runs = {"iterative_steering": run_offline(experiment("pr_setpoint")),
            "dfl_tracking": run_offline(experiment("xyrr_dfl")),
            # the fully actuated robot with no fault: computed torque all along
            "computed_torque": run_offline(experiment("pr_fault", **no_fault))}
    return {law: percentiles(res.compute_times, 1e6) for law, res in runs.items()}


def offline_section(results) -> dict:
    runs = {}
    for label, overrides in (("with_fault_detection", {}),
                             ("without_fault_detection",
                              {"supervisor_node": {"fault_detection.enabled": False}})):
        res = offline("pr_setpoint", overrides=overrides, record_every=10)
        runs[label] = {"sim_s": res.sim_time, "wall_s": res.wall_time,
                       "realtime_factor": res.sim_time / res.wall_time,
                       "goal_success": res.goal_success}
    floor = results["floors"]["mujoco_steps_per_second"]["pr"] / 1000.0
    for run in runs.values():
        run["ratio_to_mujoco_floor"] = run["realtime_factor"] / floor
    return runs | {"mujoco_floor_realtime_factor": floor}


def lockstep_section(results, log_dir) -> dict:
    out = {}
    for e, priority in LOCKSTEP_CONFIGS:
        key = f"{e}_fifo" if priority else e
        out[key] = lockstep("pr_setpoint", e, log_dir, priority)
        floor = results["floors"]["ping_pong_us"][e]["floor_steps_per_second"]
        out[key]["ratio_to_ping_pong_floor"] = out[key]["steps_per_second"] / floor
    return out


#: (executor, SCHED_FIFO priority of sim and controller)
LOCKSTEP_CONFIGS = (("single", 0), ("events", 0), ("events", 50))
#: name -> (executor, SCHED_FIFO priority of sim and controller, supervisor stream_intake,
#: layout); single_fifo is what the experiment runner and the launch file start in
#: realtime with the four nodes, composed_single what `experiment.layout: composed`
#: starts (UAM_EXECUTOR=events gives the events rows).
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
    return {name: realtime_loop.run(children, seconds, executor, realtime_priority=priority,
                                    supervisor_intake=intake, layout=layout)
            for name, (executor, priority, intake, layout) in REALTIME_CONFIGS.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(HERE / "results.json"))
    parser.add_argument("--quick", action="store_true",
                        help="shorter realtime run, no robustness sweep (for a smoke test)")
    parser.add_argument("--only", action="append", default=[], metavar="SECTION",
                        help="recompute only this section of the existing --out file "
                             "(repeatable; lockstep ratios use its floors)")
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
    sections = [("floors", lambda: floors_section(children)),
                ("compute_time_per_tick_us", laws_section),
                ("offline_runner_pr_setpoint", lambda: offline_section(results)),
                ("lockstep_pr_setpoint", lambda: lockstep_section(results, log_dir)),
                ("realtime_1khz", lambda: realtime_section(children,
                                                           5.0 if args.quick else 30.0))]
    if not args.quick:
        sections.append(("robustness", lambda: robustness_sweep.sweep(str(CONFIG))))
    if args.only:
        sections = [(name, section) for name, section in sections if name in args.only]
    try:
        for name, section in sections:
            print(f"{name} ...", flush=True)
            try:
                results[name] = section()
            except Exception as error:  # noqa: BLE001 - keep the other figures
                results[name] = {"error": f"{type(error).__name__}: {error}"}
                print(f"  {name} failed: {error}", flush=True)
            write_json(Path(args.out), results)  # partial results survive a later failure
    finally:
        children.stop_all()
    write_json(Path(args.out), results)
    try:
        print_table(results)
    except (KeyError, TypeError) as error:  # a failed section: its error is in the JSON
        print(f"(table incomplete: {error!r}; see {args.out})")
    print(f"wrote {args.out}")
    return 0


def print_table(r: dict) -> None:
    f = r["floors"]
    print("\n=== floors")
    print(f"  MuJoCo raw step rate      : pr {f['mujoco_steps_per_second']['pr']:9.0f} steps/s, "
          f"xyrr {f['mujoco_steps_per_second']['xyrr']:9.0f} steps/s")
    for e, p in f["ping_pong_us"].items():
        print(f"  rclpy ping-pong ({e:6s})  : RTT p50 {p['p50']:6.0f} us, p99 {p['p99']:6.0f} us"
              f" -> floor {p['floor_steps_per_second']:6.0f} steps/s")
    print("=== compute time per control tick (offline, us)")
    for law, s in r["compute_time_per_tick_us"].items():
        print(f"  {law:20s}: p50 {s['p50']:7.1f}  p99 {s['p99']:7.1f}  max {s['max']:8.1f}")
    o = r["offline_runner_pr_setpoint"]
    print("=== offline runner, pr_setpoint")
    for label in ("with_fault_detection", "without_fault_detection"):
        x = o[label]
        print(f"  {label:24s}: {x['realtime_factor']:6.1f}x real time "
              f"({x['ratio_to_mujoco_floor']:.2f} of the MuJoCo floor "
              f"{o['mujoco_floor_realtime_factor']:.0f}x)")
    print("=== lockstep through the nodes, pr_setpoint")
    for e, x in r["lockstep_pr_setpoint"].items():
        print(f"  {e:11s}: {x['sim_seconds_per_wall_second']:.2f} sim s / wall s = "
              f"{x['steps_per_second']:5.0f} steps/s, {100 * x['ratio_to_ping_pong_floor']:.0f}% "
              f"of the ping-pong floor; criteria met: {x['criteria_met']}")
    print("=== realtime 1 kHz, sim + controller + supervisor + recorder")
    for e, x in r["realtime_1khz"].items():
        lat = x["latency_us"]
        cpu = ", ".join(f"{k.replace('_node', '')} {100 * v:.0f}%"
                        for k, v in x["cpu_fraction_per_node"].items())
        on = x["on_time_fraction"]
        rate = x["achieved_rate_hz"] or float("nan")
        print(f"  {e:16s}: {rate:6.1f} states/s, on time "
              f"{'n/a' if on is None else f'{100 * on:.2f}%'}, latency p50 {lat.get('p50', 0):.0f}"
              f" us p99 {lat.get('p99', 0):.0f} us max {lat.get('max', 0):.0f} us; CPU {cpu}; "
              f"fault reports {x.get('fault_reports', 'n/a')}")
    if "robustness" in r:
        print("=== robustness (success fraction)")
        for name, cats in r["robustness"].items():
            print("  " + name + ": " + ", ".join(f"{c} {v['success_fraction']:.2f}"
                                                 for c, v in cats.items()))


if __name__ == "__main__":
    sys.exit(main())
