"""experiment CONFIG --out DIR: run one uam experiment end to end.

Writes ``DIR/bag`` (rosbag2, MCAP), ``DIR/summary.json`` (phase end times,
iterations, final errors, fault detection delays, peak efforts, criteria met),
the paper's figures for the experiment as ``DIR/*.png``, and the nodes' logs
and params in ``DIR/logs``, ``DIR/params``. Exits 0 when every criterion is
met, 1 when one is missed, 2 on a bad experiment file.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from uam_sim.parameters import ParameterError


def main(args=None) -> None:
    parser = argparse.ArgumentParser(prog="experiment", description=__doc__.split("\n")[0])
    parser.add_argument("config", help="config/experiments/NAME.yaml")
    parser.add_argument("--out", required=True, help="output directory (created)")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    options = parser.parse_args(args)
    # SIGTERM (a timeout, a CI job stop) must run the clean-up that stops the nodes.
    import signal
    signal.signal(signal.SIGTERM, _terminate)

    from uam_control.experiment_config import load_experiment
    try:
        experiment = load_experiment(options.config)
    except ParameterError as error:
        print(f"experiment: {options.config}: {error}", file=sys.stderr)
        sys.exit(2)
    out = Path(options.out)
    progress = (lambda *_: None) if options.quiet else (lambda line: print(line, flush=True))

    from uam_control.experiment_analysis import load_run, summarize
    from uam_control.experiment_runner import run
    try:
        outcome = run(experiment, out, progress)
    except FileExistsError as error:
        print(f"experiment: --out: {error}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print(f"experiment: interrupted; the nodes were stopped; partial bag in {out / 'bag'}",
              file=sys.stderr)
        sys.exit(130)
    run_data = load_run(out / "bag", experiment.robot)
    summary = summarize(experiment, run_data, outcome)
    figures = []
    if not options.no_figures:
        from uam_control.experiment_figures import draw_figures
        try:
            figures = draw_figures(experiment, run_data, summary, out)
        except Exception as error:  # noqa: BLE001 - a figure must not lose the summary
            summary["figure_error"] = f"{type(error).__name__}: {error}"
    summary["figures"] = [str(Path(f).name) for f in figures]
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_plain) + "\n")
    verdict = "criteria met" if summary["criteria_met"] else "CRITERIA MISSED"
    progress(f"[{experiment.name}] {verdict}:")
    for check, ok in summary.get("criteria", {}).items():
        progress(f"    {'ok  ' if ok else 'FAIL'} {check}")
    progress(f"[{experiment.name}] outputs in {out}: bag/, summary.json"
             + (", " + ", ".join(summary["figures"]) if figures else ""))
    sys.exit(0 if summary["criteria_met"] else 1)


def _terminate(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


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
