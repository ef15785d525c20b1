"""Robustness of the gravity arms' swing-up and balance (issue 16), offline and deterministic.

The categories of the RealAI Gym robustness leaderboard (v2) that this stack's simulator
models, each over evenly spaced values as there (11 here instead of 21), on the
``pendubot_swingup`` and ``acrobot_swingup`` experiments (MuJoCo plant, controller core,
supervisor):

* ``model_mismatch``: the controller believes masses and inertias scaled by
  ``s in [0.75, 1.25]`` (``model.mass_scale = model.inertia_scale = s``; the plant keeps
  the robot file's). The leaderboard scales one parameter at a time in the plant
  (m1 r1, I1, m2 r2, m2, I2, friction, motor inertia); one common scale is the case our
  ``model.*`` settings reach. Each case re-optimizes the plan for the believed model;
* ``velocity_noise``: Gaussian noise of ``sigma in [0, 0.5]`` rad/s on the measured
  velocities (the leaderboard's ``meas_noise_mode="vel"``), seed fixed;
* ``delay``: the command reaches the plant ``d in [0, 0.04]`` s late (whole 2 ms steps;
  the leaderboard delays the measured position and velocity, ``delay_mode="posvel"``,
  which for a feedback loop is the same round-trip delay).

The supervisor's fault detection is off (the leaderboard measures the controller alone;
a one-motor arm has no law to switch to, and a command delay beyond the monitor's cover
reads as a lost motor). Not modelled by the simulator, so not swept: torque noise, torque response and random
perturbations. A case succeeds as in the leaderboard's robustness benchmark: the state
at t = 10 s is within ``(0.35, 0.35, 1.0, 1.0)`` (rad, rad/s) of the upright; the stricter
"goal reached" of our supervisor is reported beside it. The score of a category is the
fraction of its cases that succeed, and the robot's score their mean.

``python bench/gravity_robustness.py`` writes docs/bench-results/<date>-gravity-robustness.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from uam_experiments.experiment_config import load_experiment
from uam_experiments.offline_runner import run_offline

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent / "config"
ROBOTS = ("pendubot", "acrobot")
VALUES = 11
#: rad, rad, rad/s, rad/s: the leaderboard's final-state tolerance.
EPSILON = np.array([0.35, 0.35, 1.0, 1.0])
CATEGORIES = {
    "model_mismatch": [{"controller_node": {"model.mass_scale": s, "model.inertia_scale": s}}
                       for s in np.linspace(0.75, 1.25, VALUES).round(4).tolist()],
    "velocity_noise": [{"sim_node": {"velocity_noise": s}}
                       for s in np.linspace(0.0, 0.5, VALUES).round(4).tolist()],
    "delay": [{"_delay_s": d} for d in np.linspace(0.0, 0.04, VALUES).round(4).tolist()],
}


def final_error(position, velocity) -> np.ndarray:
    """Wrapped ``x - (pi, 0, 0, 0)``, shape (4,)."""
    return np.abs(np.array([math.remainder(position[0] - math.pi, 2 * math.pi),
                            math.remainder(position[1], 2 * math.pi), *velocity]))


def run_case(robot: str, category: str, case: dict) -> dict:
    """One case (a process of its own when run in parallel)."""
    experiment = load_experiment(str(CONFIG / "experiments" / f"{robot}_swingup.yaml"))
    overrides = {k: dict(v) for k, v in case.items() if not k.startswith("_")}
    # The controller alone, as the leaderboard measures it: a one-motor arm has no law to
    # switch to, and a command delay beyond the monitor's cover reads as a fault.
    overrides.setdefault("supervisor_node", {})["fault_detection.enabled"] = False
    delay = int(round(case.get("_delay_s", 0.0) / 0.002))
    began = time.perf_counter()
    result = run_offline(experiment, overrides=overrides, delay_steps=delay)
    i = int(np.searchsorted(result.t, 10.0 - 1e-9))
    i = min(i, len(result.t) - 1)
    error = final_error(result.position[i], result.velocity[i])
    return {"case": case, "success": bool(np.all(error <= EPSILON)),
            "final_error": error.tolist(), "goal_reached": bool(result.goal_success),
            "goal_message": result.goal_message, "wall_s": time.perf_counter() - began}


def sweep(progress=print, jobs: int | None = None) -> dict:
    todo = [(r, c, i, case) for r in ROBOTS for c, cases in CATEGORIES.items()
            for i, case in enumerate(cases)]
    rows = {}
    with ProcessPoolExecutor(max_workers=jobs or os.cpu_count() or 1) as pool:
        futures = {pool.submit(run_case, r, c, case): (r, c, i) for r, c, i, case in todo}
        for future in as_completed(futures):
            key = futures[future]
            row = rows[key] = future.result()
            progress(f"  {key[0]:9s} {key[1]:15s} {str(row['case']):70.70s} "
                     f"{'ok' if row['success'] else 'FAILED'}  max final error "
                     f"{max(row['final_error']):.3g}")
    out = {}
    for r, c, i, _ in todo:
        out.setdefault(r, {}).setdefault(c, {"cases": []})["cases"].append(rows[r, c, i])
    for cats in out.values():
        for cat in cats.values():
            cat["success_fraction"] = sum(x["success"] for x in cat["cases"]) / len(cat["cases"])
            cat["goal_reached_fraction"] = sum(x["goal_reached"] for x in cat["cases"]) / \
                len(cat["cases"])
        cats["score"] = float(np.mean([v["success_fraction"] for v in cats.values()]))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(HERE.parent / "docs" / "bench-results" /
                                             f"{time.strftime('%Y-%m-%d')}-gravity-robustness.json"))
    parser.add_argument("--jobs", type=int, default=None)
    args = parser.parse_args(argv)
    began = time.perf_counter()
    result = sweep(jobs=args.jobs)
    Path(args.out).write_text(json.dumps({"date": time.strftime("%Y-%m-%d %H:%M:%S"),
                                          "wall_s": time.perf_counter() - began,
                                          "epsilon": EPSILON.tolist(), "robots": result},
                                         indent=2) + "\n")
    for robot, cats in result.items():
        print(f"{robot}: score {cats['score']:.3f} (" + ", ".join(
            f"{c} {v['success_fraction']:.2f}" for c, v in cats.items() if c != "score") + ")")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
