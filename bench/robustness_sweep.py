"""Robustness sweep: config/sweeps/robustness.yaml (pr_setpoint and pr_fault under model
mismatch, unmodelled friction, position noise and a one-step delay), run by the ``sweep``
command's machinery on a local Dask cluster, offline and deterministic.

A case succeeds by its experiment's criteria (``uam_experiments.sweeps.sweep_case``):
the goal reached, exactly the expected faults isolated (pr_fault: q2, detected within
50 ms of its onset; pr_setpoint: none), and the final error within the experiment's
``final_position_error_max`` (1e-3; the goal's own tolerance). The same as
``sweep config/sweeps/robustness.yaml --out DIR``; this script also writes the
``robustness`` section of bench/results.json.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from uam_experiments.sweeps.sweep_file import load_sweep
from uam_experiments.sweeps.sweep_runner import run_sweep
from uam_experiments.sweeps.sweep_table import read_rows

HERE = Path(__file__).resolve().parent


def sweep(config_dir: str, progress=print, jobs: int | None = None,
          out_dir: str | None = None) -> dict:
    """Every case of the robustness sweep, ``jobs`` Dask workers (default: one per CPU).

    Returns ``{experiment: {category: {"success_fraction", "cases"}}}``, each case
    ``{"case": {axis: value}, "success", "why", "sim_time_s", "faults"}``.
    """
    spec = load_sweep(f"{config_dir}/sweeps/robustness.yaml")
    with tempfile.TemporaryDirectory(prefix="uam-robustness-") as scratch:
        out = out_dir or scratch
        run_sweep(spec, out, workers=jobs, progress=False)
        rows = {r["key"]: r for r in read_rows(f"{out}/cases.csv")}
    result = {}
    for case in spec.cases:
        row = rows[case.key]
        progress(f"  {case.experiment:12s} {case.category:20s} {str(case.values):60.60s} "
                 f"{'ok' if row['success'] else 'FAILED: ' + row['why'][:60]}")
        cat = result.setdefault(case.experiment, {}).setdefault(case.category, {"cases": []})
        cat["cases"].append({"case": case.values, "success": row["success"],
                             "why": row["why"], "sim_time_s": row["sim_time_s"],
                             "faults": [j for j in row["isolated"].split(";") if j]})
    for cats in result.values():
        for cat in cats.values():
            cat["success_fraction"] = sum(r["success"] for r in cat["cases"]) / len(cat["cases"])
    return result


def main(argv=None) -> int:
    """``python bench/robustness_sweep.py``: the sweep alone, into bench/results.json."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--out", default=str(HERE / "results.json"),
                        help="JSON file whose 'robustness' section is (re)written")
    parser.add_argument("--jobs", type=int, default=None, help="Dask workers (default: CPUs)")
    args = parser.parse_args(argv)
    result = sweep(str(HERE.parent / "config"), jobs=args.jobs)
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
