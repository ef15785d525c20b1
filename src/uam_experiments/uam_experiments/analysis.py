"""From a recorded bag to arrays, a summary and a verdict (no rclpy).

:func:`load_run` reads the bag an experiment wrote into :class:`RunData`
(numpy arrays per topic, robot order, sim time in s); :func:`summarize`
computes what ``summary.json`` reports (phase end times, iterations, final
errors, fault detection delays, peak efforts) and checks the experiment's
criteria. Nothing here trusts the runner: every number comes from the bag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uam_experiments.bags import read_bag, stamp_seconds
from uam_experiments.experiment_config import Experiment
from uam_experiments.leaderboard_score import PUBLISHED_BEST, leaderboard_summary, run_samples
from uam_control.supervisor.phase_machine import position_error
from uam_control.models.chain_kinematics import last_centre_of_percussion
from uam_common.robot_spec import RobotSpec

KIND_NAMES = {0: "unknown", 1: "torque_loss", 2: "partial", 3: "stuck"}


@dataclass
class Series:
    """Time series of one topic: ``t`` (k,) in s of sim time and named columns."""

    t: np.ndarray
    columns: dict = field(default_factory=dict)

    def __getitem__(self, key):
        return self.columns[key]

    def __len__(self) -> int:
        return len(self.t)


@dataclass
class RunData:
    """Everything the figures and the summary need, robot order, SI units.

    Attributes
    ----------
    robot : RobotSpec
    states : Series
        ``position``, ``velocity``, ``effort`` (applied) of shape (k, n).
    commands : Series
        ``effort`` (k, n) commanded (0 on joints a command does not name).
    status : Series
        ``law``, ``phase`` (lists of str), ``iteration`` (k,), ``reference_position``,
        ``reference_velocity``, ``effort`` (k, n), ``acceleration`` (k, m) of the first
        actuated joints (NaN-padded), ``compute_time`` (k,), ``missed_deadlines`` (k,),
        ``saturated`` (k,), ``note`` (list of str).
    supervisor : Series
        ``phase``, ``active_law`` (lists), ``residuals``, ``thresholds`` (k, n).
    faults : list of dict
        ``joint``, ``kind``, ``onset_time``, ``detection_time``, ``isolation_time``,
        ``residual``, ``threshold``, ``delivered_fraction``, ``new_law``.
    plan : dict or None
        ``t`` (p,), ``position``, ``velocity``, ``effort`` (p, n), ``start_time`` of the
        last ``/planned_trajectory``.
    counts : dict
        Messages per topic in the bag.
    """

    robot: RobotSpec
    states: Series
    commands: Series
    status: Series
    supervisor: Series
    faults: list
    plan: dict | None
    counts: dict


def _matrix(rows, n):
    out = np.full((len(rows), n), np.nan)
    for i, row in enumerate(rows):
        row = np.asarray(row, dtype=float)
        out[i, :min(n, row.size)] = row[:n]
    return out


def _reorder(names, values, robot: RobotSpec, fill=np.nan):
    out = np.full(robot.n, fill)
    for name, value in zip(list(names), np.asarray(values, dtype=float)):
        if name in robot.joint_names:
            out[robot.joint_names.index(name)] = value
    return out


def load_run(bag_dir: Path, robot: RobotSpec) -> RunData:
    """Read an experiment's bag."""
    bag = read_bag(bag_dir)
    counts = {topic: len(records) for topic, records in bag.items()}
    n = robot.n

    states = bag.get("/joint_states", [])
    # The simulator re-publishes a state while it waits (lockstep): keep one per stamp.
    seen, rows = set(), []
    for _, msg in states:
        t = stamp_seconds(msg.header.stamp)
        if t not in seen:
            seen.add(t)
            rows.append((t, msg))
    rows.sort(key=lambda r: r[0])
    state_series = Series(np.array([r[0] for r in rows]), {
        key: np.array([_reorder(m.name, getattr(m, key), robot) for _, m in rows]).reshape(-1, n)
        for key in ("position", "velocity", "effort")})

    cmd_rows = {}
    for _, msg in bag.get("/effort_command", []):
        cmd_rows[stamp_seconds(msg.header.stamp)] = _reorder(msg.name, msg.effort, robot, 0.0)
    cmd_t = np.array(sorted(cmd_rows))
    commands = Series(cmd_t, {"effort": np.array([cmd_rows[t] for t in cmd_t]).reshape(-1, n)})

    st = [m for _, m in bag.get("/controller/status", [])]
    m_act = int(robot.actuated.sum())
    status = Series(np.array([stamp_seconds(m.header.stamp) for m in st]), {
        "law": [m.law for m in st], "phase": [m.phase for m in st],
        "iteration": np.array([m.iteration for m in st], dtype=int),
        "reference_position": _matrix([m.reference_position for m in st], n),
        "reference_velocity": _matrix([m.reference_velocity for m in st], n),
        "effort": _matrix([m.output_effort for m in st], n),
        "acceleration": _matrix([m.output_acceleration for m in st], max(m_act, 1)),
        "compute_time": np.array([m.compute_time for m in st], dtype=float),
        "missed_deadlines": np.array([m.missed_deadlines for m in st], dtype=int),
        "saturated": np.array([m.saturated for m in st], dtype=bool),
        "note": [m.note for m in st]})

    sv = [m for _, m in bag.get("/supervisor/state", [])]
    supervisor = Series(np.array([stamp_seconds(m.header.stamp) for m in sv]), {
        "phase": [m.phase for m in sv], "active_law": [m.active_law for m in sv],
        "residuals": _matrix([m.residuals for m in sv], n),
        "thresholds": _matrix([m.residual_thresholds for m in sv], n)})

    faults = [dict(joint=m.joint_name, kind=KIND_NAMES.get(int(m.kind), "unknown"),
                   onset_time=float(m.onset_time), detection_time=float(m.detection_time),
                   isolation_time=stamp_seconds(m.header.stamp), residual=float(m.residual),
                   threshold=float(m.threshold), delivered_fraction=float(m.delivered_fraction),
                   new_law=m.new_law) for _, m in bag.get("/faults", [])]

    plan = None
    plans = bag.get("/planned_trajectory", [])
    if plans:
        msg = plans[-1][1]
        pts = list(msg.points)
        plan = {"start_time": stamp_seconds(msg.header.stamp),
                "t": np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
                               for p in pts]),
                "position": np.array([[_reorder(msg.joint_names, p.positions, robot)]
                                      for p in pts]).reshape(-1, n),
                "velocity": np.array([[_reorder(msg.joint_names, p.velocities, robot)]
                                      for p in pts]).reshape(-1, n),
                "effort": np.array([[_reorder(msg.joint_names, p.effort, robot)]
                                    for p in pts]).reshape(-1, n)}
    return RunData(robot, state_series, commands, status, supervisor, faults, plan, counts)


def phase_intervals(t: np.ndarray, phases: list) -> list[dict]:
    """Consecutive runs of one phase: ``[{phase, start, end}]`` (end = next start)."""
    out = []
    for k, phase in enumerate(phases):
        if not out or out[-1]["phase"] != phase:
            if out:
                out[-1]["end"] = float(t[k])
            out.append({"phase": phase, "start": float(t[k]), "end": float(t[k])})
    if out:
        out[-1]["end"] = float(t[-1])
    return out


def _appear_in_order(sequence: list, wanted: list) -> bool:
    k = 0
    for item in sequence:
        if k < len(wanted) and item == wanted[k]:
            k += 1
    return k == len(wanted)


def summarize(experiment: Experiment, run: RunData, outcome) -> dict:
    """``summary.json``: measured numbers and the criteria verdicts."""
    robot = run.robot
    goal = np.asarray(experiment["goal.positions"], dtype=float)
    crit = {k[len("experiment.criteria."):]: v for k, v in experiment.values.items()
            if k.startswith("experiment.criteria.")}
    s = run.states
    summary: dict = {"experiment": experiment.name, "robot": robot.name,
                     "mode": experiment["mode"], "layout": experiment["layout"],
                     "paper_figures": experiment["paper_figures"],
                     "goal": {"action": experiment["goal.action"], "positions": goal.tolist(),
                              "success": outcome.goal_success, "message": outcome.goal_message},
                     "wall_time_s": outcome.wall_time, "runner_error": outcome.error,
                     "goal_wall_time_s": outcome.goal_wall_time,
                     "goal_sim_time_s": outcome.goal_sim_time,
                     "goal_accepted_sim_time_s": outcome.goal_accepted_sim_time,
                     "goal_executing_sim_time_s": getattr(outcome, "goal_executing_sim_time",
                                                          float("nan")),
                     "sim_seconds_per_wall_second": outcome.goal_sim_time /
                     outcome.goal_wall_time if outcome.goal_wall_time > 0 else float("nan"),
                     "exit_codes": outcome.exit_codes, "message_counts": run.counts}
    if len(s) == 0:
        summary["criteria"] = {"states recorded": False}
        summary["criteria_met"] = False
        return summary
    q_end, v_end = s["position"][-1], s["velocity"][-1]
    e_end = position_error(robot, goal, q_end)
    summary["final"] = {"time_s": float(s.t[-1]), "position": q_end.tolist(),
                        "velocity": v_end.tolist(), "position_error": e_end.tolist(),
                        "max_abs_position_error": float(np.max(np.abs(e_end))),
                        "max_abs_velocity": float(np.max(np.abs(v_end)))}
    # Law phases (the controller's own sequencing) and supervisor phases.
    law_phases = phase_intervals(run.status.t, [f"{l}:{p}" for l, p in
                                                zip(run.status["law"], run.status["phase"])])
    summary["law_phases"] = law_phases
    summary["supervisor_phases"] = phase_intervals(run.supervisor.t, run.supervisor["phase"]) \
        if len(run.supervisor) else []
    steering = [iv for iv in law_phases
                if iv["phase"].split(":", 1)[0] in ("iterative_steering", "elbow_steering")]
    phase_ends = {}
    for iv in steering:
        phase_ends[iv["phase"].split(":", 1)[1]] = iv["end"]
    summary["phase_end_times_s"] = phase_ends
    summary["contraction_iterations"] = int(run.status["iteration"].max()) \
        if len(run.status) else 0
    summary["realignments"] = sum(1 for iv in steering if iv["phase"].endswith("realignment"))
    eff = s["effort"]
    summary["peak_applied_effort"] = {name: float(np.nanmax(np.abs(eff[:, i])))
                                      for i, name in enumerate(robot.joint_names)}
    if len(run.commands):
        summary["peak_commanded_effort"] = {
            name: float(np.max(np.abs(run.commands["effort"][:, i])))
            for i, name in enumerate(robot.joint_names)}
    if len(run.status):
        acc = run.status["acceleration"]
        summary["peak_acceleration_command"] = float(np.nanmax(np.abs(acc))) \
            if np.isfinite(acc).any() else 0.0
        ct = run.status["compute_time"] * 1e6
        summary["compute_time_us"] = {"p50": float(np.percentile(ct, 50)),
                                      "p99": float(np.percentile(ct, 99)),
                                      "max": float(ct.max())}
        summary["missed_deadlines"] = int(run.status["missed_deadlines"].max())
    summary["injected_faults"] = outcome.injected
    detections = []
    for fault in run.faults:
        injected = next((f for f in outcome.injected if f["joint"] == fault["joint"]), None)
        onset = injected["onset_time"] if injected else math.nan
        detections.append(dict(fault, injected_onset=onset,
                               detection_delay_s=fault["detection_time"] - onset,
                               isolation_delay_s=fault["isolation_time"] - onset))
    summary["detected_faults"] = detections
    if experiment.robot.structure == "xyrr":
        summary["link3_rotation_deg"] = float(np.degrees(
            np.unwrap(s["position"][:, 2])[-1] - s["position"][0, 2]))
        summary["link4_rotation_deg"] = _xyrr_rotation(s["position"])
    if experiment["figures"] == "gravity" and robot.name in PUBLISHED_BEST:
        # Scored from the first command (the goal's start: a lockstep simulator waits
        # for it at its start), not from the runner's view of /clock, which lags.
        start = float(run.commands.t[0]) if len(run.commands) else 0.0
        try:
            T, X, U = run_samples(s.t, s["position"], s["velocity"], eff, start=start)
            summary["leaderboard"] = dict(leaderboard_summary(
                robot.name, T, X, U, *map(float, robot.link_length[:2])), start_s=start)
        except ValueError as error:
            summary["leaderboard"] = {"error": str(error)}
    # Criteria.
    checks = {}
    checks["final position error <= %g" % crit["final_position_error_max"]] = \
        summary["final"]["max_abs_position_error"] <= crit["final_position_error_max"]
    checks["final velocity <= %g" % crit["final_velocity_max"]] = \
        summary["final"]["max_abs_velocity"] <= crit["final_velocity_max"]
    if crit["goal_must_succeed"]:
        checks["goal succeeded"] = bool(outcome.goal_success)
    if crit["phases_in_order"]:
        names = [iv["phase"].split(":", 1)[-1] for iv in law_phases]
        checks[f"phases in order {crit['phases_in_order']}"] = _appear_in_order(
            names, list(crit["phases_in_order"]))
    if crit["require_realignment"]:
        checks["re-alignment between contractions"] = summary["realignments"] > 0
    expected = sorted(crit["expected_faults"])
    # A joint may be reported again with a refined kind (the monitor checks a reported
    # joint against its report): the joints count once, the delay is the first report's.
    detected = sorted({f["joint"] for f in run.faults})
    checks[f"faults isolated {expected}"] = detected == expected
    first_reports = list({d["joint"]: d for d in reversed(detections)}.values())
    for d in first_reports:
        checks[f"{d['joint']} detected within {crit['fault_detection_delay_max']} s"] = (
            math.isfinite(d["detection_delay_s"]) and
            -1e-9 <= d["detection_delay_s"] <= crit["fault_detection_delay_max"])
    checks["efforts finite and within limits"] = bool(
        np.all(np.isfinite(eff)) and np.all(np.abs(eff) <= robot.effort_limit + 1e-9))
    checks["all nodes exited 0"] = all(code == 0 for code in outcome.exit_codes.values())
    if crit["leaderboard_score_min"] > 0:
        board = summary.get("leaderboard", {})
        checks[f"leaderboard score (v2) > {crit['leaderboard_score_min']}"] = \
            board.get("score_v2", 0.0) > crit["leaderboard_score_min"]
    if crit["output_error_at_end_max"] > 0:
        err = output_error_at(run, experiment["goal.duration"])
        summary["output_error_at_T_m"] = err
        checks[f"flat output (CP) error at T <= {crit['output_error_at_end_max']}"] = \
            err is not None and err <= crit["output_error_at_end_max"]
    summary["criteria"] = checks
    summary["criteria_met"] = all(checks.values())
    return summary


def _xyrr_rotation(position: np.ndarray) -> float:
    """Rotation of link 4 (absolute angle q3 + q4) from start to end, degrees (+: ccw)."""
    absolute = np.unwrap(position[:, 2] + position[:, 3])
    return float(np.degrees(absolute[-1] - absolute[0]))


def output_errors(run: RunData):
    """``(t, e)``: the flat output (CP of the last link: CP4 of the XYRR robot) of the plan
    minus the measured one, at the state times within the plan (m)."""
    if run.plan is None or len(run.states) == 0:
        return None
    plan = run.plan
    t = run.states.t - plan["start_time"]
    inside = (t >= 0) & (t <= plan["t"][-1])
    # Cubic Hermite through the plan's joint positions and velocities: O(h^4), so the
    # plan's sampling does not show up in errors of 1e-4 m.
    from scipy.interpolate import CubicHermiteSpline
    spline = CubicHermiteSpline(plan["t"], plan["position"], plan["velocity"], axis=0)
    zd = last_centre_of_percussion(run.robot, spline(t[inside]))
    z = last_centre_of_percussion(run.robot, run.states["position"][inside])
    return t[inside], zd - z


def output_error_at(run: RunData, time_from_start: float):
    errors = output_errors(run)
    if errors is None or len(errors[0]) == 0:
        return None
    t, e = errors
    k = int(np.argmin(np.abs(t - time_from_start)))
    return float(np.hypot(*e[k]))
