"""experiment CONFIG --out DIR: run one uam experiment end to end.

Writes ``DIR/bag`` (rosbag2, MCAP), ``DIR/summary.json`` (phase end times,
iterations, final errors, fault detection delays, peak efforts, criteria met,
the outcome), the paper's figures for the experiment as ``DIR/*.png``, and the
nodes' logs and params in ``DIR/logs``, ``DIR/params``. Exits 0 when every
criterion is met, 1 when one is missed, 2 on a bad experiment file, 3 when the
run failed after the simulator or the controller reported a realtime overrun
(the machine did not keep the rate), 128 + N when signal N (Ctrl-C: 130,
SIGTERM: 143) interrupted it; the nodes are stopped in every case.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from uam_common.parameters import ParameterError
from uam_experiments import experiment_runner as runner
from uam_experiments.analysis import load_run, summarize
from uam_experiments.bags.metadata import BagError
from uam_experiments.experiment_config import load_experiment
from uam_experiments.figures import draw_figures


def main(args=None) -> None:
    parser = argparse.ArgumentParser(prog="experiment", description=__doc__.split("\n")[0])
    parser.add_argument("config", help="config/experiments/NAME.yaml")
    parser.add_argument("--out", required=True, help="output directory (created)")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    options = parser.parse_args(args)
    try:
        experiment = load_experiment(options.config)
    except ParameterError as error:
        print(f"experiment: {options.config}: {error}", file=sys.stderr)
        sys.exit(runner.EXIT_BAD_EXPERIMENT)
    out = Path(options.out)
    progress = (lambda *_: None) if options.quiet else (lambda line: print(line, flush=True))

    try:
        outcome = runner.run(experiment, out, progress)
    except FileExistsError as error:
        print(f"experiment: --out: {error}", file=sys.stderr)
        sys.exit(runner.EXIT_BAD_EXPERIMENT)
    except KeyboardInterrupt as stop:  # a signal while the nodes were being stopped
        code = getattr(stop, "exit_code", 130)
        print(f"experiment: interrupted ({stop}); the nodes were stopped; partial bag in "
              f"{out / 'bag'}", file=sys.stderr)
        sys.exit(code)
    if outcome.interrupted:
        _interrupted(experiment, outcome, out)
    try:
        run_data = load_run(out / "bag", experiment.robot)
    except BagError as error:
        # The nodes did not get as far as recording (e.g. an executable was not found):
        # the cause is the runner's error, said once, with a summary that keeps it.
        _not_recorded(experiment, outcome, out, error)
    summary = summarize(experiment, run_data, outcome)
    label, code, message = runner.classify(outcome, bool(summary["criteria_met"]))
    summary["outcome"] = label
    summary["outcome_message"] = message
    summary["exit_code"] = code
    summary["realtime_overrun"] = runner.worst_overrun(outcome)
    summary["realtime_reports"] = _report_counts(outcome)
    summary["supervisor_stall_s"] = outcome.supervisor_stall
    summary["stopped_with"] = outcome.stopped_with
    figures = []
    if not options.no_figures:
        try:
            figures = draw_figures(experiment, run_data, summary, out)
        except Exception as error:  # noqa: BLE001 - a figure must not lose the summary
            summary["figure_error"] = f"{type(error).__name__}: {error}"
    summary["figures"] = [str(Path(f).name) for f in figures]
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_plain) + "\n")
    progress(f"[{experiment.name}] {message}:")
    for check, ok in summary.get("criteria", {}).items():
        progress(f"    {'ok  ' if ok else 'FAIL'} {check}")
    if label == "realtime_overrun":
        # Not a control failure: say so where a user looks, also with --quiet.
        print(f"[{experiment.name}] {message} (not a criteria failure: the machine did "
              f"not keep the realtime rate; see the README on layouts)", file=sys.stderr)
    progress(f"[{experiment.name}] outputs in {out}: bag/, summary.json"
             + (", " + ", ".join(summary["figures"]) if figures else ""))
    sys.exit(code)


def _not_recorded(experiment, outcome, out: Path, error: BagError) -> None:
    """Exit 1 with the reason no bag was recorded, in ``summary.json`` and on stderr."""
    reason = outcome.error or str(error)
    summary = {"experiment": experiment.name, "outcome": "not_recorded",
               "outcome_message": f"nothing was recorded: {reason}",
               "exit_code": runner.EXIT_CRITERIA_MISSED, "criteria": {}, "criteria_met": False,
               "exit_codes": outcome.exit_codes, "stopped_with": outcome.stopped_with}
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_plain) + "\n")
    print(f"experiment: [{experiment.name}] {summary['outcome_message']}", file=sys.stderr)
    sys.exit(runner.EXIT_CRITERIA_MISSED)


def _interrupted(experiment, outcome, out: Path) -> None:
    """Ctrl-C or SIGTERM of the runner: the nodes are stopped; say so and exit 128 + N."""
    summary = {"experiment": experiment.name, "outcome": "interrupted",
               "outcome_message": f"interrupted by {outcome.interrupted}",
               "exit_code": outcome.interrupt_exit_code, "exit_codes": outcome.exit_codes,
               "stopped_with": outcome.stopped_with, "wall_time_s": outcome.wall_time,
               "criteria_met": False}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_plain) + "\n")
    codes = ", ".join(f"{name} {code}" for name, code in outcome.exit_codes.items())
    print(f"experiment: interrupted by {outcome.interrupted}; the nodes were stopped "
          f"(exit codes: {codes}); partial bag in {out / 'bag'}", file=sys.stderr)
    sys.exit(outcome.interrupt_exit_code)


def _report_counts(outcome) -> dict:
    """How many behind / overrun reports each node sent (as far as the runner saw)."""
    counts: dict = {}
    for report in outcome.realtime_reports:
        node = counts.setdefault(report["node"], {"behind": 0, "overrun": 0})
        node[report["state"]] += 1
    return counts


def _plain(value):
    try:
        import numpy as np
        if isinstance(value, np.ndarray):
            return value.tolist()
        if isinstance(value, np.generic):
            return value.item()
    except ImportError:
        pass
    return str(value)


if __name__ == "__main__":
    main()
