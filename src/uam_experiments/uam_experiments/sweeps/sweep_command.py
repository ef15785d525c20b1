"""``sweep config/sweeps/NAME.yaml --out DIR``: every case of a sweep, offline, on Dask.

Writes ``DIR/cases.csv`` (one row per case), ``DIR/summary.json`` (success per category,
time-to-goal percentiles, peak effort) and, when the file names a figure,
``DIR/success_grid.png``; prints the summary. Rerun with the same ``--out`` to resume.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

from uam_common.parameters import ParameterError
from uam_experiments.sweeps.sweep_file import load_sweep
from uam_experiments.sweeps.sweep_runner import run_sweep
from uam_experiments.sweeps.sweep_summary import success_grid_figure, summarize, summary_lines
from uam_experiments.sweeps.sweep_table import read_rows

__all__ = ["main", "write_outputs"]


def _no_nan(value):
    """``value`` with every nan as None (null: summary.json is strict JSON)."""
    if isinstance(value, dict):
        return {k: _no_nan(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_no_nan(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def write_outputs(sweep, out_dir: str, run=None) -> dict:
    """Summary (``summary.json``) and figure (``success_grid.png``) of the table in
    ``out_dir`` (every row, also those of earlier invocations); returns the summary."""
    digests = {case.key: case.digest for case in sweep.cases}
    latest = {}        # the last row of each case of this sweep (a rerun appends)
    for row in read_rows(os.path.join(out_dir, "cases.csv")):
        if digests.get(row["key"]) == row["digest"]:
            latest[row["key"]] = row
    rows = list(latest.values())
    summary = summarize(rows)
    summary["sweep"] = sweep.name
    if run is not None:
        summary["run"] = {"ran": run.ran, "skipped": run.skipped, "wall_s": run.wall_s,
                          "cases_per_s": run.cases_per_s, "workers": run.workers,
                          "scheduler": run.scheduler}
    if sweep.figure:
        grid = success_grid_figure(rows, sweep.figure["x"], sweep.figure["y"],
                                   os.path.join(out_dir, "success_grid.png"),
                                   title=f"{sweep.name}: success over "
                                         f"{sweep.figure['x']} x {sweep.figure['y']}")
        summary["figure"] = {"path": "success_grid.png", "x": sweep.figure["x"],
                             "y": sweep.figure["y"], "cells": int(grid["fraction"].size)}
    with open(os.path.join(out_dir, "summary.json"), "w", encoding="utf-8") as stream:
        json.dump(_no_nan(summary), stream, indent=2, sort_keys=True, allow_nan=False)
        stream.write("\n")
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="sweep", description=__doc__.split("\n")[0])
    parser.add_argument("sweep_file", help="config/sweeps/NAME.yaml")
    parser.add_argument("--out", required=True, help="directory of the table (resumed)")
    parser.add_argument("--workers", type=int, default=None,
                        help="workers of the local Dask cluster (default: one per core)")
    parser.add_argument("--scheduler", default=None,
                        help="address of an existing Dask scheduler, e.g. tcp://HOST:8786")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        print("sweep: --workers: expected a whole number >= 1", file=sys.stderr)
        return 2
    try:
        sweep = load_sweep(args.sweep_file)
    except ParameterError as error:
        print(f"sweep: {error}", file=sys.stderr)
        return 2
    print(f"sweep {sweep.name}: {len(sweep.cases)} cases, into {args.out}", flush=True)
    try:
        run = run_sweep(sweep, args.out, scheduler=args.scheduler, workers=args.workers,
                        progress=not args.no_progress)
    except ParameterError as error:
        print(f"sweep: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sweep: interrupted; the cases that ended are in the table, rerun with the "
              "same --out to go on", file=sys.stderr)
        return 0
    summary = write_outputs(sweep, args.out, run)
    for line in summary_lines(summary):
        print(line)
    print(f"ran {run.ran} cases ({run.skipped} already in the table) on {run.workers} "
          f"workers in {run.wall_s:.1f} s: {run.cases_per_s:.2f} cases/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
