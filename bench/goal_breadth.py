"""Goal breadth (issue 14): seeded start/goal pairs drawn over the joint ranges, offline.

Each pair is a ``/regulate`` goal (tolerances 1e-3) from a start at rest, run offline (deterministic, the
plant the sim node steps) until the goal ends or ``--max-duration`` s of sim time pass.
A pair is

* ``reached``: the goal ended with success (errors within its tolerances, 1e-3);
* ``refused``: the goal was refused, at once or by the law (the reason is counted);
* ``failed``: anything else (aborted, timed out, a fault raised on the healthy robot).
  The target is none.

``python bench/goal_breadth.py --robot pr --pairs 200`` writes the rows, the counts and
the percentiles of time to goal, peak effort, the supervisor's goal check (its trial plan)
and the build of the goal's law (wall time, one process of ``--jobs``) into the ``goal_breadth`` section of
``--out``. ``--grid N`` instead runs goals over an N x N grid of (q1d, q2d) from the fixed
start of the paper's example and draws success and time to goal over it
(``--figure``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import yaml

from common import percentiles

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent / "config"
#: The experiment each robot's pairs are built on, and the box start and goal are drawn
#: from (uniform, per joint; m or rad): for ``pr`` q1 within 2 m of the prism's ends, any
#: q2; for ``xyrr`` the base within half its range, any q3, and q4 on the branch where
#: link 4 is not folded past orthogonal to link 3 (cos q4 > 0: the other branch is its
#: mirror image; cos q4 = 0 is DFL's regularity singularity).
BASES = {"pr": ("pr_setpoint", [(-8.0, 8.0), (-math.pi, math.pi)]),
         "xyrr": ("xyrr_dfl", [(-10.0, 10.0), (-10.0, 10.0), (-math.pi, math.pi),
                               (-1.5, 1.5)])}


def draw_pairs(robot: str, count: int, seed: int, singular: bool = False) -> list[dict]:
    """``count`` start/goal pairs at rest, each joint uniform in its box (:data:`BASES`);
    ``singular`` (xyrr): every start with link 4 orthogonal to link 3 (q4 = +-pi/2, where
    no DFL motion starts: the base moves it out first)."""
    _, box = BASES[robot]
    rng = np.random.default_rng(seed)
    lo, hi = np.array(box).T
    pairs = []
    for i in range(count):
        start, goal = rng.uniform(lo, hi), rng.uniform(lo, hi)
        if singular:
            start[3] = math.copysign(math.pi / 2, rng.uniform(-1.0, 1.0))
        pairs.append({"index": i, "start": [float(v) for v in start],
                      "goal": [float(v) for v in goal]})
    return pairs


def reason_of(message: str) -> str:
    """A refusal's reason without its numbers, so that like reasons count together."""
    return re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "#", message)[:120]


def run_pair(robot: str, pair: dict, max_duration: float) -> dict:
    """One pair (a process of its own when run in parallel)."""
    from uam_experiments.experiment_config import experiment_from_document
    from uam_experiments.offline_runner import run_offline
    name, _ = BASES[robot]
    doc = yaml.safe_load((CONFIG / "experiments" / f"{name}.yaml").read_text())
    e = doc["experiment"]
    e["start"]["position"] = pair["start"]
    e["goal"] = {"action": "regulate", "positions": pair["goal"],
                 "position_tolerance": 1e-3, "velocity_tolerance": 1e-3}
    e["duration"] = max_duration
    e.pop("criteria", None)
    started = time.perf_counter()
    result = run_offline(experiment_from_document(doc, path=f"{name}-breadth"),
                         record_every=100, stop_after_goal=0.0)
    message = result.goal_message
    if result.goal_success and not result.faults:
        outcome = "reached"
    elif not result.goal_success and (len(result.t) == 0 or "refused" in message):
        outcome = "refused"
    else:
        outcome = "failed"
    peak = (float(np.max(np.abs(result.max_abs_effort))) if len(result.max_abs_effort)
            else 0.0)
    return {**pair, "outcome": outcome, "message": message[:300],
            "time_to_goal_s": float(result.goal_time) if result.goal_success else None,
            "peak_effort": peak, "faults": [f.joint_name for f in result.faults],
            "goal_check_s": result.goal_check_time,
            "first_law_build_s": result.law_build_times[0] if result.law_build_times else None,
            "wall_s": time.perf_counter() - started}


def run_all(robot: str, pairs: list[dict], max_duration: float, jobs: int,
            progress=print) -> list[dict]:
    rows = {}
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(run_pair, robot, p, max_duration): p["index"] for p in pairs}
        for future in as_completed(futures):
            row = rows[futures[future]] = future.result()
            progress(f"  {row['index']:4d} {row['start']!s:44.44s} -> {row['goal']!s:44.44s} "
                     f"{row['outcome']:8s} "
                     f"{'' if row['outcome'] == 'reached' else row['message'][:70]}"
                     f"{'%.1f s' % row['time_to_goal_s'] if row['time_to_goal_s'] else ''}")
    return [rows[p["index"]] for p in pairs]


def summarize(rows: list[dict]) -> dict:
    counts = {k: sum(r["outcome"] == k for r in rows) for k in ("reached", "refused", "failed")}
    reasons: dict = {}
    for r in rows:
        if r["outcome"] == "refused":
            key = reason_of(r["message"])
            reasons[key] = reasons.get(key, 0) + 1
    reached = [r for r in rows if r["outcome"] == "reached"]
    return {"pairs": len(rows), **counts,
            "reached_fraction": counts["reached"] / max(1, len(rows)),
            "refused_reasons": reasons,
            "time_to_goal_s": percentiles([r["time_to_goal_s"] for r in reached]),
            "peak_effort": percentiles([r["peak_effort"] for r in reached]),
            # what the supervisor takes to accept or refuse a goal (its trial plan), and
            # the controller to build the goal's law (the DFL plan; a boundary approach)
            "goal_check_s": percentiles([r["goal_check_s"] for r in rows]),
            "first_law_build_s": percentiles([r["first_law_build_s"] for r in rows
                                              if r["first_law_build_s"] is not None]),
            "failed_pairs": [{k: r[k] for k in ("index", "start", "goal", "message")}
                             for r in rows if r["outcome"] == "failed"]}


def grid(robot: str, n: int, max_duration: float, jobs: int, figure: Path | None) -> dict:
    name, box = BASES[robot]
    if robot != "pr":
        raise SystemExit("--grid: the pr robot's (q1d, q2d) grid only")
    doc = yaml.safe_load((CONFIG / "experiments" / f"{name}.yaml").read_text())
    start = [float(v) for v in doc["experiment"]["start"]["position"]]
    q1s = np.linspace(box[0][0] / 2, box[0][1] / 2, n)
    q2s = np.linspace(-math.pi, math.pi, n, endpoint=False)
    pairs = [{"index": i * n + j, "start": start, "goal": [float(a), float(b)]}
             for i, a in enumerate(q1s) for j, b in enumerate(q2s)]
    rows = run_all(robot, pairs, max_duration, jobs)
    if figure is not None:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        times = np.full((n, n), np.nan)
        for r in rows:
            if r["outcome"] == "reached":
                times[r["index"] // n, r["index"] % n] = r["time_to_goal_s"]
        fig, ax = plt.subplots(figsize=(7, 5))
        mesh = ax.pcolormesh(q2s, q1s, times, shading="nearest", cmap="viridis")
        for r in rows:
            if r["outcome"] != "reached":
                ax.plot(r["goal"][1], r["goal"][0], "rx" if r["outcome"] == "failed" else "k.")
        ax.plot(start[1], start[0], "w*", markersize=12)
        ax.set_xlabel("goal q2d (rad)")
        ax.set_ylabel("goal q1d (m)")
        ax.set_title(f"{robot}: time to goal from {np.round(start, 3).tolist()} "
                     "(x failed, . refused)")
        fig.colorbar(mesh, ax=ax, label="time to goal (s, sim)")
        fig.tight_layout()
        figure.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(figure, dpi=120)
    return {"start": start, "n": n, **summarize(rows), "rows": rows}


def main(argv=None) -> int:
    """``python bench/goal_breadth.py``: the goal breadth sweep, into bench/results.json."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--robot", default="pr", choices=sorted(BASES))
    parser.add_argument("--pairs", type=int, default=200)
    parser.add_argument("--seed", type=int, default=14)
    parser.add_argument("--max-duration", type=float, default=300.0,
                        help="s of sim time a goal may take")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--grid", type=int, default=0, help="N: an N x N grid of goals instead")
    parser.add_argument("--figure", default=None, help="PNG of the grid (with --grid)")
    parser.add_argument("--singular", action="store_true",
                        help="xyrr: starts with link 4 orthogonal to link 3 (section "
                             "goal_breadth_singular)")
    parser.add_argument("--out", default=str(HERE / "results.json"),
                        help="JSON file whose 'goal_breadth' section is (re)written")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    if args.grid:
        result = grid(args.robot, args.grid, args.max_duration, args.jobs,
                      Path(args.figure) if args.figure else None)
        section = "goal_grid"
    else:
        if args.singular and args.robot != "xyrr":
            raise SystemExit("--singular: the xyrr robot only")
        rows = run_all(args.robot, draw_pairs(args.robot, args.pairs, args.seed,
                                              args.singular),
                       args.max_duration, args.jobs)
        result = {"seed": args.seed, "max_duration_s": args.max_duration,
                  **summarize(rows), "rows": rows}
        section = "goal_breadth_singular" if args.singular else "goal_breadth"
    result["wall_s"] = time.perf_counter() - started
    path = Path(args.out)
    data = json.loads(path.read_text()) if path.exists() else {}
    data.setdefault(section, {})[args.robot] = result
    data[f"{section}_date"] = time.strftime("%Y-%m-%d %H:%M:%S")
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    print(f"{args.robot}: {result['reached']} reached, {result['refused']} refused, "
          f"{result['failed']} failed of {result['pairs']}; time to goal "
          f"{result['time_to_goal_s']}; wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
