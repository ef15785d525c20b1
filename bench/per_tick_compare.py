"""Per-tick compute time of each law in two install trees, measured side by side.

    python bench/per_tick_compare.py --tree before=/tmp/uam_before/install \
        --tree after=install --rounds 3 --out bench/per_tick_compare.json

Each round runs the offline runner's three headline experiments (iterative steering on
pr_setpoint, DFL tracking on xyrr_dfl, computed torque on pr_fault without its fault) once
per tree, alternating, in a fresh process that sources that tree, and records the
controller's ``compute_times`` (the time of one law evaluation, the figure behind
``compute_time_per_tick_us`` of bench/run_all.py). It prints, per law, the median of the
per-round medians of each tree and their ratio; alternating rounds keep a drift of the
machine's speed out of the ratio.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
LAWS = {"iterative_steering": ("pr_setpoint", {}),
        "dfl_tracking": ("xyrr_dfl", {}),
        "computed_torque": ("pr_fault", {"faults.joints": [], "faults.kinds": [],
                                         "faults.at_times": [], "faults.fractions": [],
                                         "criteria.expected_faults": []})}


def measure() -> dict:
    """Per-tick compute times (us) of each law in the tree this process imports."""
    try:
        from uam_experiments.experiment_config import load_experiment
        from uam_experiments.offline_runner import run_offline
    except ImportError:  # the layout before uam_experiments existed
        from uam_control.experiment_config import load_experiment
        from uam_control.offline_runner import run_offline
    out = {}
    for law, (name, changes) in LAWS.items():
        experiment = load_experiment(str(REPO / "config" / "experiments" / f"{name}.yaml"))
        if changes:
            values = dict(experiment.values)
            values.update({f"experiment.{k}": v for k, v in changes.items()})
            experiment = dataclasses.replace(experiment, values=values)
        # (every tick in Python: the compiled loop's ticks have no compute time each)
        python_only = ({"fused": False} if "fused" in inspect.signature(run_offline).parameters
                       else {})
        times = np.asarray(run_offline(experiment, **python_only).compute_times,
                           dtype=float) * 1e6
        out[law] = {"n": int(times.size), "p50": float(np.median(times)),
                    "p99": float(np.percentile(times, 99))}
    return out


def measure_in(install: str) -> dict:
    # UAM_CONFIG_DIR: the robot files of a tree from before they were installed to share/.
    script = (f"source scripts/ros_env.sh >/dev/null; set +u; source {install}/setup.bash; "
              f"UAM_INSTALL_DIR={install} UAM_CONFIG_DIR={REPO / 'config'} python {Path(__file__).resolve()} --measure")
    proc = subprocess.run(["bash", "-c", script], cwd=REPO, capture_output=True, text=True,
                          timeout=1800, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--measure", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--tree", action="append", default=[], metavar="NAME=INSTALL_DIR")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", default=str(REPO / "bench" / "per_tick_compare.json"))
    args = parser.parse_args()
    if args.measure:
        print(json.dumps(measure()))
        return 0
    trees = dict(t.split("=", 1) for t in args.tree)
    if len(trees) != 2:
        parser.error("give two --tree NAME=INSTALL_DIR")
    rounds = {name: [] for name in trees}
    for k in range(args.rounds):
        for name, install in (trees.items() if k % 2 == 0 else reversed(trees.items())):
            rounds[name].append(measure_in(install))
            print(f"round {k + 1}: {name} done", flush=True)
    (first, second) = trees
    summary = {}
    print(f"\n{'law':20s} {first + ' p50 us':>16s} {second + ' p50 us':>16s} "
          f"{second + '/' + first:>14s}")
    for law in LAWS:
        medians = {n: float(np.median([r[law]["p50"] for r in rounds[n]])) for n in trees}
        ratio = medians[second] / medians[first]
        summary[law] = {"p50_us": medians, "ratio": ratio}
        print(f"{law:20s} {medians[first]:16.1f} {medians[second]:16.1f} {ratio:14.3f}")
    Path(args.out).write_text(json.dumps({"trees": trees, "rounds": rounds,
                                          "summary": summary}, indent=2) + "\n")
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
