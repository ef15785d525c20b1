"""bench/fault_sweep.py: the grid, the case documents, the scoring on synthetic results, and
two real offline cases through the process pool (short; nothing about speed is asserted)."""

from __future__ import annotations

import copy
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import fault_sweep as fs  # noqa: E402


def test_the_default_grid_has_every_kind_joint_onset_mismatch_and_noise():
    cases = fs.build_grid(onsets=5)
    faults = [c for c in cases if not c["nominal"]]
    by_robot = {r: [c for c in faults if c["robot"] == r] for r in fs.ROBOTS}
    # 4 kinds x joint sets x 5 onsets x 3 mismatches x 2 noise levels
    assert len(by_robot["pr_full"]) == 4 * 2 * 5 * 3 * 2
    assert len(by_robot["xyrr_full"]) == 4 * (4 + 2) * 5 * 3 * 2
    for robot in fs.ROBOTS:   # as many nominal runs as fault runs, per robot
        assert sum(c["nominal"] and c["robot"] == robot for c in cases) == len(by_robot[robot])
    assert [c["id"] for c in cases] == list(range(len(cases)))
    assert len({c["noise_seed"] for c in cases}) > 0.99 * len(cases)
    onsets = sorted({c["faults"][0]["at_time"] for c in by_robot["pr_full"]})
    assert onsets == [0.4, 1.2, 2.0, 2.8, 3.6]          # 0.1 .. 0.9 of the 4 s quintic
    assert {c["kind"] for c in faults} == set(fs.KINDS)
    partial = {c["faults"][0]["fraction"] for c in faults if c["kind"].startswith("partial")}
    assert partial == {0.5, 0.3}
    sequence = [c for c in faults if c["scenario"] == "sequence"]
    assert sequence and all(c["faults"][1]["at_time"] - c["faults"][0]["at_time"]
                            == pytest.approx(fs.SEQUENCE_GAP) for c in sequence)
    assert {(c["mass_scale"], c["inertia_scale"]) for c in faults} == {
        (0.9, 0.9), (1.0, 1.0), (1.1, 1.1)}
    assert {c["noise"] for c in cases} == {0.0, 1e-4}


def test_product_mismatch_and_quick_grid():
    product = fs.build_grid(["pr_full"], onsets=1, mismatch="product", nominal=False)
    assert len({(c["mass_scale"], c["inertia_scale"]) for c in product}) == 9
    quick = fs.quick_grid()
    assert all(c["mass_scale"] == c["inertia_scale"] == 1.0 for c in quick)
    assert 0 < len(quick) < 200
    with pytest.raises(ValueError, match="mismatch"):
        fs.mismatch_pairs("diagonal-ish")


def test_nominal_starts_and_goals_are_seeded_moderate_and_in_range():
    from uam_common.robot_spec import load_robot
    a = [c for c in fs.build_grid(seed=3) if c["nominal"]]
    b = [c for c in fs.build_grid(seed=3) if c["nominal"]]
    assert [c["goal"] for c in a] == [c["goal"] for c in b]
    for robot_name, experiment in fs.ROBOTS.items():
        robot = load_robot(robot_name)
        start = np.array(fs.base_document(experiment)["experiment"]["start"]["position"])
        reach = np.array([1.5 if t == "hinge" else 1.0 for t in robot.joint_types])
        mine = [c for c in a if c["robot"] == robot_name]
        assert len({tuple(c["goal"]) for c in mine}) == len(mine)
        for c in mine:
            for q in (np.array(c["start"]), np.array(c["goal"])):
                assert np.all(np.abs(q - start) <= reach + 1e-12)
                assert np.all(q >= robot.position_min) and np.all(q <= robot.position_max)


def test_case_document_replaces_faults_and_drops_every_fault_detection_key():
    from uam_experiments.experiment_config import experiment_from_document
    case = next(c for c in fs.build_grid(["xyrr_full"], onsets=1, nominal=False)
                if c["scenario"] == "sequence" and c["kind"] == "partial_0.3")
    before = copy.deepcopy(fs.base_document("xyrr_fault"))
    document = fs.case_document(case, max_duration=7.0)
    params = document["supervisor_node"]["ros__parameters"]
    assert not [k for k in params if k.startswith("fault_detection")]
    assert params["regulate_duration"] == 3.0     # the rest of the section is kept
    experiment = experiment_from_document(document)
    assert experiment["duration"] == 7.0
    assert [f["joint"] for f in experiment.faults] == ["q3", "q4"]
    assert [f["fraction"] for f in experiment.faults] == [0.3, 0.3]
    assert experiment.faults[1]["at_time"] - experiment.faults[0]["at_time"] == \
        pytest.approx(0.2)
    # the cached file is not changed by building a case from it
    assert fs.base_document("xyrr_fault") == before
    # a nested block is dropped too
    assert fs.without_fault_detection({"fault_detection": {"gain": [50.0]},
                                       "fault_detection.persistence": 3,
                                       "regulate_duration": 1.0}) == {"regulate_duration": 1.0}


def test_overrides_carry_mismatch_and_noise_to_the_right_nodes():
    case = fs.build_grid(["pr_full"], onsets=1, nominal=False)[-1]
    overrides = fs.case_overrides(case)
    for node in ("controller_node", "supervisor_node"):
        assert overrides[node] == {"model.mass_scale": case["mass_scale"],
                                   "model.inertia_scale": case["inertia_scale"]}
    assert overrides["sim_node"] == {"position_noise": case["noise"],
                                     "velocity_noise": case["noise"],
                                     "noise_seed": case["noise_seed"]}


def test_first_demand_is_the_first_undelivered_effort_above_the_level():
    t = np.arange(10) * 1e-3
    commanded = np.zeros((10, 2))
    delivered = np.zeros((10, 2))
    commanded[:, 1] = [0.0, 0.0, 0.01, 0.02, 0.04, 0.06, 0.1, 0.2, 0.3, 0.4]
    assert fs.first_demand(t, commanded, delivered, 1, onset=0.002) == pytest.approx(0.005)
    assert fs.first_demand(t, commanded, delivered, 1, onset=0.0075) == pytest.approx(0.008)
    assert math.isnan(fs.first_demand(t, commanded, delivered, 0, onset=0.0))
    assert math.isnan(fs.first_demand([], [], [], 0, onset=0.0))


def test_goal_outcomes_and_law_changes():
    assert fs.goal_outcome(True, "goal reached at t = 4 s") == "reached"
    assert fs.goal_outcome(False, "actuator fault on ['q1']: no regulate controller is "
                                  "designed for the P_u R_a robot; holding") == "no_law"
    assert fs.goal_outcome(False, fs.NO_RESULT) == "cut"
    assert fs.goal_outcome(False, "timed out") == "failed"
    phases = [(0.0, "computed_torque", "move"), (1.0, "computed_torque", "hold"),
              (1.04, "iterative_steering", "align"), (2.0, "iterative_steering", "transit")]
    assert fs.law_changes(phases) == [(1.04, "iterative_steering")]


def row(case_id, robot="pr_full", kind="torque_loss", scenario="single", joints=("q2",),
        delays=(0.03,), kinds=None, false_alarms=(), outcome="reached", message="",
        nominal=False, reports=None):
    """A result row as run_case makes it (only what the scoring reads)."""
    kinds = kinds or [fs.KINDS[kind][0]] * len(joints) if not nominal else []
    per_fault = [{"joint": j, "onset": 1.0, "demand_time": 1.0, "isolated": d is not None,
                  "kind_reported": k if d is not None else None,
                  "kind_correct": d is not None and k == fs.KINDS[kind][0],
                  "detection_delay": None if d is None else d / 2,
                  "isolation_delay": d, "isolation_delay_from_demand": d,
                  "isolation_delay_from_detectable": d,
                  "reaction_delay": None if d is None else d + 0.02}
                 for j, d, k in zip(joints, delays, kinds)] if not nominal else []
    if reports is None:
        reports = [{"joint": f["joint"], "kind": f["kind_reported"]}
                   for f in per_fault if f["isolated"]] + \
            [{"joint": j, "kind": "torque_loss"} for j in false_alarms]
    return {"id": case_id, "robot": robot, "kind": "nominal" if nominal else kind,
            "scenario": "nominal" if nominal else scenario,
            "joints": [] if nominal else list(joints), "nominal": nominal,
            "mass_scale": 1.0, "noise": 0.0, "per_fault": per_fault,
            "reports": reports, "false_alarms": list(false_alarms), "outcome": outcome,
            "goal_message": message}


def test_scoring_passes_a_clean_sweep():
    rows = [row(0, delays=(0.03,)), row(1, delays=(0.045,)),
            row(2, kind="stuck", delays=(0.08,)),
            row(3, joints=("q1",), outcome="no_law",
                message="actuator fault on ['q1']: no regulate controller is designed ..."),
            row(4, nominal=True), row(5, nominal=True)]
    summary = fs.summarize(rows)
    targets = summary["targets"]["pr_full"]
    assert {k: v["status"] for k, v in targets.items()} == {
        "loss_isolated_within_50ms": "PASS", "stuck_isolated_within_100ms": "PASS",
        "no_false_alarm_nominal": "PASS", "goal_after_switch": "PASS"}
    assert targets["goal_after_switch"]["no_law"] == 1     # held safe, not a failure
    group = summary["groups"]["pr_full"]["torque_loss/single"]
    assert group["detection_rate"] == 1.0 and group["isolation_accuracy"] == 1.0
    assert group["isolation_delay"]["max"] == pytest.approx(0.045)
    assert group["no_law_messages"] and group["outcomes"]["no_law"] == 1
    text = fs.table(summary)
    assert "| pr_full | torque_loss/single | 3 |" in text and "nominal (no fault)" in text
    assert "PASS" in text


def test_scoring_fails_each_target_for_its_own_reason():
    rows = [row(0, delays=(0.03,)), row(1, delays=(None,), outcome="reached"),   # missed
            row(2, kind="stuck", delays=(0.3,)),                                  # too late
            row(3, delays=(0.02,), false_alarms=("q1",), outcome="failed",
                message="goal timed out"),
            row(4, nominal=True, reports=[{"joint": "q1"}])]                      # false alarm
    targets = fs.summarize(rows)["targets"]["all"]
    loss = targets["loss_isolated_within_50ms"]
    assert loss["status"] == "FAIL" and loss["missed"] == 1 and loss["false_alarm_cases"] == 1
    assert targets["stuck_isolated_within_100ms"]["status"] == "FAIL"
    assert targets["no_false_alarm_nominal"]["status"] == "FAIL"
    assert targets["goal_after_switch"]["status"] == "FAIL"
    # a case that raised leaves every target it belongs to unjudged
    broken = dict(row(6, nominal=True), outcome="error", error="TypeError: x", reports=[])
    assert fs.summarize(rows[:1] + [broken])["targets"]["all"]["no_false_alarm_nominal"][
        "status"] == "ERROR"
    group = fs.summarize(rows)["groups"]["pr_full"]["torque_loss/single"]
    assert group["detection_rate"] == pytest.approx(2 / 3)
    assert group["right_joints_rate"] == pytest.approx(1 / 3)
    assert group["missed"] == [{"id": 1, "joint": "q2", "onset": 1.0}]


def test_scoring_kind_accuracy_and_cut_runs():
    rows = [row(0, kind="partial_0.5", delays=(0.04,), kinds=["torque_loss"]),
            row(1, kind="partial_0.5", delays=(0.04,), outcome="cut", message=fs.NO_RESULT)]
    summary = fs.summarize(rows)
    group = summary["groups"]["pr_full"]["partial_0.5/single"]
    assert group["kind_accuracy"] == 0.5 and group["isolation_accuracy"] == 0.5
    assert group["right_joints_rate"] == 1.0
    assert summary["targets"]["all"]["goal_after_switch"]["status"] == "NOT SHOWN"
    assert summary["targets"]["all"]["stuck_isolated_within_100ms"]["status"] == "NO CASES"
    assert summary["targets"]["all"]["no_false_alarm_nominal"]["status"] == "NO CASES"
    assert fs.delay_stats([None, math.nan]) == {"n": 0}


@pytest.mark.timeout(240)
def test_two_real_cases_through_the_pool():
    """A prism torque loss on pr_full (no law for P_u R_a: held) and a nominal run, offline,
    two workers, 10 s of sim time at most."""
    grid = fs.build_grid(["pr_full"], onsets=1, kinds=["torque_loss"])
    fault = next(c for c in grid if not c["nominal"] and c["joints"] == ["q1"]
                 and c["mass_scale"] == 1.0 and c["noise"] == 0.0)
    nominal = next(c for c in grid if c["nominal"] and c["mass_scale"] == 1.0)
    out = fs.sweep([fault, nominal], jobs=2, max_duration=10.0, progress=None)
    by_id = {r["id"]: r for r in out["cases"]}
    f, n = by_id[fault["id"]], by_id[nominal["id"]]
    assert "error" not in f and "error" not in n, (f.get("error"), n.get("error"))
    entry = f["per_fault"][0]
    assert entry["joint"] == "q1" and entry["onset"] == 2.0
    # the recorded commands: the carriage is driven along the quintic at mid-motion
    assert entry["demand_time"] is not None and 2.0 <= entry["demand_time"] < 2.1
    assert f["outcome"] in ("no_law", "cut", "failed")     # no law exists for P_u R_a
    if entry["isolated"]:
        assert entry["isolation_delay"] > 0.0
        assert entry["detection_delay"] <= entry["isolation_delay"]
    assert n["outcome"] in ("reached", "cut", "failed") and n["sim_time_s"] <= 10.0 + 1.1
    assert n["per_fault"] == [] and out["summary"]["groups"]["pr_full"]["nominal"]["cases"] == 1
    assert f["wall_time_s"] > 0.0


def test_a_fault_never_demanded_is_counted_apart_and_a_refined_kind_is_judged():
    # q3 isolated; q4 idled by the law for the remaining robot before its own loss
    # (commanded 0 throughout: no effort to fail to deliver) is not "missed".
    pair = row(0, robot="xyrr_full", scenario="sequence", joints=("q3", "q4"),
               delays=(0.03, None))
    pair["per_fault"][1]["demand_time"] = pair["per_fault"][1]["detectable_time"] = None
    summary = fs.group_summary([pair])
    assert summary["missed"] == [] and len(summary["unobservable"]) == 1
    assert summary["right_joints_rate"] == 1.0
    # a first report misjudged (partial), refined by a second one (torque_loss)
    refined = row(1, delays=(0.03,), reports=[{"joint": "q2", "kind": "partial"},
                                              {"joint": "q2", "kind": "torque_loss"}])
    assert fs.group_summary([refined])["kind_accuracy"] == 1.0


def test_a_fault_counts_as_detectable_once_the_effort_missed_is_twice_the_threshold():
    times = [0.0, 0.001, 0.002, 0.003]
    commanded = [[1.0], [1.0], [1.0], [1.0]]
    delivered = [[1.0], [0.9], [0.5], [0.0]]          # missing 0, 0.1, 0.5, 1.0
    thresholds = [[0.2], [0.2], [0.2], [0.2]]
    assert fs.first_detectable(times, commanded, delivered, times, thresholds, 0, 0.0) == \
        0.002
    assert math.isnan(fs.first_detectable(times, commanded, delivered, times,
                                          [[1.0]] * 4, 0, 0.0))


def test_a_stuck_actuator_taken_for_a_loss_is_counted_apart_from_the_goal_target():
    # A stuck effort leaves a constant passive effort nothing balances at rest (no
    # gravity): no law exists for that robot, so its cut run is not a goal failure.
    rows = [row(0, delays=(0.03,)),
            row(1, kind="stuck", delays=(0.08,), kinds=["torque_loss"], outcome="cut",
                message=fs.NO_RESULT)]
    goal = fs.summarize(rows)["targets"]["all"]["goal_after_switch"]
    assert goal["status"] == "PASS" and goal["switched"] == 1
    assert goal["stuck_taken_for_loss"] == 1
    assert goal["stuck_taken_for_loss_outcomes"]["cut"] == 1
    # the same cut on a loss is not shown
    rows[1] = row(1, delays=(0.03,), outcome="cut", message=fs.NO_RESULT)
    assert fs.summarize(rows)["targets"]["all"]["goal_after_switch"]["status"] == "NOT SHOWN"

