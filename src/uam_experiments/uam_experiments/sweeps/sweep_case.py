"""One case of a sweep: run it offline and judge it by its experiment's criteria.

A case succeeds when

* the goal ends with success (if ``criteria.goal_must_succeed``, the default);
* the joints isolated are exactly ``criteria.expected_faults`` (none: no false alarm);
* each expected fault is detected within ``criteria.fault_detection_delay_max`` of the
  first fault injected on that joint;
* the final position error is within ``criteria.final_position_error_max``.

A case that raises is a row too, with its error; it never stops the sweep.
"""

from __future__ import annotations

import math
import time
import traceback

import numpy as np

from uam_common.angles import joint_error
from uam_experiments.experiment_config import experiment_from_document
from uam_experiments.offline_runner import run_offline
from uam_experiments.sweeps.sweep_file import Case

__all__ = ["RESULT_COLUMNS", "NOT_MEASURED", "failed_row", "run_case", "judge"]

#: columns every row has (then one per axis of the sweep), with their units
RESULT_COLUMNS = (
    "key", "experiment", "category", "success", "why", "error",
    "goal_time_s",          # sim time the goal ended with success (nan otherwise)
    "final_error",          # max |q - q_goal| at the end, m or rad
    "peak_effort",          # max |applied effort| over joints and time, N or N m
    "isolated",             # joints isolated, ";"-separated
    "detection_delay_s",    # largest detection delay of the expected faults (nan: none)
    "sim_time_s", "wall_time_s", "worker",
    "digest")               # of the case's experiment and run: a changed case runs again


def judge(experiment, result) -> tuple[bool, str, dict]:
    """``(success, why, measured)`` of an :class:`OfflineResult` against the
    experiment's criteria (``measured``: the figures of :data:`RESULT_COLUMNS`)."""
    robot = experiment.robot
    final = math.nan
    if len(result.final_position):
        final = float(np.max(np.abs(joint_error(experiment["goal.positions"],
                                                result.final_position, robot.joint_types))))
    isolated = sorted({f.joint_name for f in result.faults})
    onsets = {}
    for fault in experiment.faults:
        onsets.setdefault(fault["joint"], fault["at_time"])
    expected = sorted(experiment["criteria.expected_faults"])
    delays = [min(f.detection_time for f in result.faults if f.joint_name == j)
              - onsets.get(j, 0.0) for j in expected if j in isolated]
    measured = {"goal_time_s": float(result.goal_time) if result.goal_success else math.nan,
                "final_error": final,
                "peak_effort": float(np.max(result.max_abs_effort))
                if len(result.max_abs_effort) else math.nan,
                "isolated": ";".join(isolated),
                "detection_delay_s": max(delays) if delays else math.nan,
                "sim_time_s": result.sim_time}
    if experiment["criteria.goal_must_succeed"] and not result.goal_success:
        return False, f"goal: {result.goal_message}", measured
    if isolated != expected:
        what = "false alarm" if not expected else "isolated"
        return False, f"{what} {isolated} (expected {expected})", measured
    late = experiment["criteria.fault_detection_delay_max"]
    for joint, delay in zip([j for j in expected if j in isolated], delays):
        if not 0.0 <= delay <= late:
            return False, (f"{joint} detected {delay:.3f} s after its fault (max {late} s)"),\
                measured
    limit = experiment["criteria.final_position_error_max"]
    if not final <= limit:
        return False, f"final error {final:.3g} > {limit:g}", measured
    return True, result.goal_message, measured


#: the figures of a case that did not run to its end
NOT_MEASURED = {"goal_time_s": math.nan, "final_error": math.nan, "peak_effort": math.nan,
                "isolated": "", "detection_delay_s": math.nan, "sim_time_s": math.nan,
                "wall_time_s": math.nan}


def failed_row(case: Case, why: str, error: str, worker: str = "") -> dict:
    """The row of a case that raised (``why`` starts with ``error``)."""
    return {"key": case.key, "experiment": case.experiment, "category": case.category,
            **case.values, **NOT_MEASURED, "success": False, "why": why, "error": error,
            "worker": worker, "digest": case.digest}


def run_case(case: Case, worker: str = "") -> dict:
    """Run ``case`` offline; returns its row (``RESULT_COLUMNS`` and the case's axes)."""
    row = failed_row(case, "", "", worker)
    began = time.perf_counter()
    try:
        experiment = experiment_from_document(case.document, case.experiment)
        result = run_offline(experiment, delay_steps=case.run["delay_steps"],
                             noise_seed=case.run["noise_seed"],
                             record_every=case.run["record_every"],
                             stop_after_goal=case.run["stop_after_goal"])
        ok, why, measured = judge(experiment, result)
        row.update(measured, success=ok, why=why)
    except Exception as error:  # noqa: BLE001 - a failing case is a row, not the end
        row["why"] = f"error: {type(error).__name__}: {error}"
        row["error"] = traceback.format_exc(limit=6)
    row["wall_time_s"] = time.perf_counter() - began
    return row
