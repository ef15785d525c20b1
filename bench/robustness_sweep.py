"""Robustness sweep: pr_setpoint and pr_fault under perturbations, offline (deterministic).

Categories (in the spirit of the double_pendulum benchmark's robustness scores):

* ``model_mismatch``: the controller's and the fault observer's masses and inertias off by
  +-10 % (four sign combinations) while the plant keeps the true values;
* ``unmodelled_friction``: viscous friction b1 = b2 in {0.02, 0.05} in the plant only;
* ``position_noise``: Gaussian noise of 1e-4 and 1e-3 (m, rad) on the measured positions;
* ``delay``: every command reaches the plant one control period late.

A case succeeds when the goal ends with success (errors within 1e-3 for the settle time
and the law done) within the experiment's duration, and, for pr_fault, the fault on q2 is
the only one isolated, within 50 ms of its onset; for pr_setpoint, no fault is raised.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from uam_experiments.experiment_config import load_experiment
from uam_experiments.offline_runner import run_offline

CASES = {
    "model_mismatch": [{"controller_node": {"model.mass_scale": m, "model.inertia_scale": i},
                        "supervisor_node": {"model.mass_scale": m, "model.inertia_scale": i}}
                       for m, i in itertools.product((0.9, 1.1), (0.9, 1.1))],
    "unmodelled_friction": [{"sim_node": {"friction": [b, b]}} for b in (0.02, 0.05)],
    "position_noise": [{"sim_node": {"position_noise": s}} for s in (1e-4, 1e-3)],
    "delay": [{"_delay": 1}],
}


def judge(name: str, result) -> tuple[bool, str]:
    if not result.goal_success:
        return False, result.goal_message
    # A reported joint is checked again and a misjudged kind reported again, refined
    # (issue 13): the joints isolated are the set of the reports' joints.
    isolated = sorted({f.joint_name for f in result.faults})
    if name == "pr_fault":
        if isolated != ["q2"]:
            return False, f"isolated {isolated}"
        delay = result.faults[0].detection_time - 1.0
        if not 0.0 <= delay <= 0.05:
            return False, f"detected after {delay:.3f} s"
    elif isolated:
        return False, f"false alarm on {isolated}"
    return True, result.goal_message


def run_case(config_dir: str, name: str, case: dict) -> dict:
    """One case of the sweep (a process of its own when run in parallel)."""
    experiment = load_experiment(f"{config_dir}/experiments/{name}.yaml")
    overrides = {k: v for k, v in case.items() if not k.startswith("_")}
    result = run_offline(experiment, overrides=overrides, delay_steps=case.get("_delay", 0),
                         record_every=100)
    ok, why = judge(name, result)
    return {"case": case, "success": ok, "why": why, "sim_time_s": result.sim_time,
            "faults": [f.joint_name for f in result.faults]}


def sweep(config_dir: str, progress=print, jobs: int | None = None) -> dict:
    """Every case of both experiments, ``jobs`` at a time (default: one per CPU).

    Returns ``{experiment: {category: {"success_fraction", "cases"}}}``.
    """
    todo = [(name, category, i, case) for name in ("pr_setpoint", "pr_fault")
            for category, cases in CASES.items() for i, case in enumerate(cases)]
    rows = {}
    with ProcessPoolExecutor(max_workers=jobs or os.cpu_count() or 1) as pool:
        futures = {pool.submit(run_case, config_dir, name, case): (name, category, i)
                   for name, category, i, case in todo}
        for future in as_completed(futures):
            name, category, i = futures[future]
            row = rows[name, category, i] = future.result()
            progress(f"  {name:12s} {category:20s} {str(row['case']):70.70s} "
                     f"{'ok' if row['success'] else 'FAILED: ' + row['why'][:60]}")
    out = {}
    for name, category, i, _ in todo:
        cat = out.setdefault(name, {}).setdefault(category, {"cases": []})
        cat["cases"].append(rows[name, category, i])
    for cats in out.values():
        for cat in cats.values():
            cat["success_fraction"] = sum(r["success"] for r in cat["cases"]) / len(cat["cases"])
    return out


def main(argv=None) -> int:
    """``python bench/robustness_sweep.py``: the sweep alone, into bench/results.json."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    here = Path(__file__).resolve().parent
    parser.add_argument("--out", default=str(here / "results.json"),
                        help="JSON file whose 'robustness' section is (re)written")
    parser.add_argument("--jobs", type=int, default=None, help="parallel cases (default: CPUs)")
    args = parser.parse_args(argv)
    result = sweep(str(here.parent / "config"), jobs=args.jobs)
    path = Path(args.out)
    data = json.loads(path.read_text()) if path.exists() else {}
    data["robustness"] = result
    data["robustness_date"] = time.strftime("%Y-%m-%d %H:%M:%S")
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    for name, cats in result.items():
        print(f"{name}: " + ", ".join(f"{c} {v['success_fraction']:.2f}" for c, v in cats.items()))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
