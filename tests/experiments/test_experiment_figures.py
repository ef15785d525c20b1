"""figures.draw_figures on small synthetic runs (no ROS, no bag).

Both figure sets, with and without plan, status and faults; the expected files are
written, are PNGs and are not empty; an empty run draws nothing.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from uam_experiments.analysis import RunData, Series
from uam_experiments.experiment_config import load_experiment
import uam_experiments.figures.dispatch as dispatch
import uam_experiments.figures.style as style
from uam_experiments.figures import FIGURE_SETS, draw_figures

EXPERIMENTS = Path(__file__).resolve().parents[2] / "config" / "experiments"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
PR_FILES = ["joint_positions.png", "joint_velocities.png", "acceleration_and_force.png"]
XYRR_FILES = ["cp4_outputs.png", "cartesian_motion.png", "stroboscopic.png",
              "stroboscopic_rrrr.png", "output_errors.png"]


@pytest.fixture(autouse=True)
def small_dpi(request, monkeypatch):
    """Smaller PNGs (quicker) except in the tests marked ``real_dpi``."""
    if "real_dpi" not in request.fixturenames:
        monkeypatch.setattr(style, "DPI", 60)


@pytest.fixture
def real_dpi():
    """The runner's resolution."""


def experiment(name):
    return load_experiment(str(EXPERIMENTS / f"{name}.yaml"))


def _status(t, n, m, laws, phases, iteration, ref, acc, effort):
    k = len(t)
    return Series(t, {"law": laws, "phase": phases, "iteration": iteration,
                      "reference_position": ref, "reference_velocity": np.full((k, n), np.nan),
                      "effort": effort, "acceleration": acc,
                      "compute_time": np.full(k, 2e-5), "missed_deadlines": np.zeros(k, int),
                      "saturated": np.zeros(k, bool), "note": [""] * k})


def _supervisor(t, n, fault_at=None, faulty=()):
    r = 0.01 * np.sin(7.0 * t)[:, None] * np.ones((1, n))
    if fault_at is not None:
        for j in faulty:
            r[t >= fault_at, j] += 2.0 * (1 - np.exp(-(t[t >= fault_at] - fault_at) / 0.01))
    thr = np.full((len(t), n), 0.5)
    return Series(t, {"phase": ["regulating"] * len(t), "active_law": ["x"] * len(t),
                      "residuals": r, "thresholds": thr})


def _fault(joint, onset, new_law):
    return dict(joint=joint, kind="torque_loss", onset_time=onset, detection_time=onset + 0.012,
                isolation_time=onset + 0.015, residual=0.6, threshold=0.5,
                delivered_fraction=0.0, new_law=new_law)


def pr_run(exp, samples=300, fault_at=None):
    robot = exp.robot
    n = robot.n
    t = np.linspace(0.0, 30.0, samples)
    q1 = np.exp(-t / 3.0)
    q2 = -math.pi / 4 + (math.pi / 2) * (1 - np.exp(-t / 8.0))
    pos = np.stack([q1, q2], axis=1)
    vel = np.gradient(pos, t, axis=0)
    eff = np.stack([np.gradient(vel[:, 0], t) * 2.0, np.zeros(samples)], axis=1)
    states = Series(t, {"position": pos, "velocity": vel, "effort": eff})
    cuts = [0.0, 4.0, 9.0, 14.0, 15.0, 20.0, 21.0, 26.0]
    names = ["alignment", "transition", "contraction", "realignment", "contraction",
             "realignment", "contraction", "hold"]
    phases = [names[np.searchsorted(cuts, x, side="right") - 1] for x in t]
    iteration = np.cumsum(np.r_[0, np.diff([p == "contraction" for p in phases]) > 0])
    laws = ["iterative_steering"] * samples
    if fault_at is not None:
        laws = ["computed_torque" if x < fault_at + 0.015 else "iterative_steering" for x in t]
    ref = np.full((samples, n), np.nan)
    ref[:, 0] = 0.0
    acc = np.full((samples, int(robot.actuated.sum())), np.nan)
    acc[:, 0] = np.gradient(vel[:, 0], t)
    status = _status(t, n, acc.shape[1], laws, phases, iteration, ref, acc, eff)
    faults = [_fault("q2", fault_at, "iterative_steering")] if fault_at is not None else []
    return RunData(robot, states, Series(t, {"effort": eff}), status,
                   _supervisor(t, n, fault_at, [1]), faults, None, {"/joint_states": samples})


def xyrr_run(exp, samples=300, with_plan=True, fault_at=None, plan_start=0.0):
    robot = exp.robot
    n = robot.n
    t = np.linspace(0.0, 11.0, samples)
    s = np.clip(t / 10.0, 0.0, 1.0)
    smooth = s * s * s * (10 - 15 * s + 6 * s * s)
    pos = np.stack([1.0 + 2.0 * np.sin(math.pi * smooth), 1.0 + smooth + 2.0 *
                    np.sin(math.pi * smooth) ** 2, 2 * math.pi * smooth,
                    math.pi / 8 * (1 + smooth) + 0.3 * np.sin(2 * math.pi * smooth)], axis=1)
    vel = np.gradient(pos, t, axis=0)
    eff = np.zeros((samples, n))
    eff[:, :2] = 3.0 * np.gradient(vel[:, :2], t, axis=0)
    states = Series(t, {"position": pos + 1e-4 * np.exp(-t)[:, None], "velocity": vel,
                        "effort": eff})
    phases = ["tracking" if x < 10.0 else "hold" for x in t]
    laws = ["dfl_tracking"] * samples
    if fault_at is not None:
        laws = ["computed_torque" if x < fault_at + 0.015 else "dfl_tracking" for x in t]
    acc = np.gradient(vel[:, :2], t, axis=0)
    status = _status(t, n, 2, laws, phases, np.zeros(samples, int), pos.copy(), acc, eff)
    plan = None
    if with_plan:
        inside = t >= plan_start
        tp = t[inside] - plan_start
        plan = {"start_time": plan_start, "t": tp, "position": pos[inside],
                "velocity": vel[inside], "effort": eff[inside]}
    faults = [_fault(j, fault_at, "dfl_tracking") for j in ("q3", "q4")] \
        if fault_at is not None else []
    return RunData(robot, states, Series(t, {"effort": eff}), status,
                   _supervisor(t, n, fault_at, [2, 3]), faults, plan, {})


def check_pngs(paths, out, expected):
    assert sorted(p.name for p in paths) == sorted(expected)
    for name in expected:
        data = (out / name).read_bytes()
        assert data[:8] == PNG_MAGIC, name
        assert len(data) > 5_000, name      # a drawn figure, not a blank canvas


def draw(exp, run, out, summary=None):
    with warnings.catch_warnings():
        warnings.simplefilter("error")       # no figure skipped with a warning
        paths = draw_figures(exp, run, summary or {}, out, strict=True)
    return paths


@pytest.mark.timeout(60)
def test_pr_set(tmp_path, real_dpi):
    exp = experiment("pr_setpoint")
    paths = draw(exp, pr_run(exp), tmp_path)
    check_pngs(paths, tmp_path, PR_FILES)


@pytest.mark.timeout(60)
def test_pr_fault_set_adds_residuals(tmp_path):
    exp = experiment("pr_fault")
    summary = {"injected_faults": [dict(joint="q2", onset_time=1.0)],
               "detected_faults": [dict(_fault("q2", 1.0, "iterative_steering"),
                                        detection_delay_s=0.012)]}
    paths = draw(exp, pr_run(exp, fault_at=1.0), tmp_path, summary)
    check_pngs(paths, tmp_path, PR_FILES + ["residuals.png"])


@pytest.mark.timeout(60)
def test_xyrr_set_with_plan(tmp_path, real_dpi):
    exp = experiment("xyrr_dfl")
    paths = draw(exp, xyrr_run(exp), tmp_path)
    check_pngs(paths, tmp_path, XYRR_FILES)


@pytest.mark.timeout(60)
def test_xyrr_without_plan_skips_output_errors(tmp_path):
    exp = experiment("xyrr_tracking")
    paths = draw(exp, xyrr_run(exp, with_plan=False), tmp_path)
    check_pngs(paths, tmp_path, [f for f in XYRR_FILES if f != "output_errors.png"])


@pytest.mark.timeout(60)
def test_xyrr_fault_set(tmp_path):
    exp = experiment("xyrr_fault")
    paths = draw(exp, xyrr_run(exp, fault_at=1.0, plan_start=1.015), tmp_path)
    check_pngs(paths, tmp_path, XYRR_FILES + ["residuals.png"])


@pytest.mark.timeout(60)
def test_missing_topics_draw_what_they_can(tmp_path):
    """No controller status, no supervisor state: the state figures still come."""
    exp = experiment("pr_fault")
    run = pr_run(exp, samples=120, fault_at=1.0)
    empty = Series(np.zeros(0), {})
    run = replace(run, status=empty, supervisor=empty, faults=[])
    paths = draw(exp, run, tmp_path / "pr")
    check_pngs(paths, tmp_path / "pr", ["joint_positions.png", "joint_velocities.png"])
    exp = experiment("xyrr_fault")
    run = replace(xyrr_run(exp, samples=120), status=empty, supervisor=empty, plan=None)
    paths = draw(exp, run, tmp_path / "xyrr")
    check_pngs(paths, tmp_path / "xyrr", [f for f in XYRR_FILES if f != "output_errors.png"])


@pytest.mark.timeout(30)
@pytest.mark.parametrize("name", ["pr_setpoint", "xyrr_dfl", "xyrr_fault"])
def test_no_states_draws_nothing(tmp_path, name):
    exp = experiment(name)
    n = exp.robot.n
    empty = Series(np.zeros(0), {"position": np.zeros((0, n)), "velocity": np.zeros((0, n)),
                                 "effort": np.zeros((0, n))})
    run = RunData(exp.robot, empty, Series(np.zeros(0), {"effort": np.zeros((0, n))}),
                  Series(np.zeros(0), {}), Series(np.zeros(0), {}), [], None, {})
    assert draw_figures(exp, run, {}, tmp_path / "out") == []
    assert not list(tmp_path.rglob("*.png"))
    assert draw_figures(exp, None, {}, tmp_path / "out2") == []


def test_a_failing_figure_is_skipped_not_raised(tmp_path, monkeypatch):
    exp = experiment("pr_setpoint")

    def broken(ctx):
        raise RuntimeError("boom")

    sets = dict(dispatch.FIGURE_SETS)
    sets["pr"] = (("broken.png", broken),) + tuple(sets["pr"])
    monkeypatch.setattr(dispatch, "FIGURE_SETS", sets)
    with pytest.warns(UserWarning, match="broken.png skipped"):
        paths = draw_figures(exp, pr_run(exp, samples=60), {}, tmp_path)
    assert [p.name for p in paths] == PR_FILES
    with pytest.raises(RuntimeError):
        draw_figures(exp, pr_run(exp, samples=60), {}, tmp_path, strict=True)


def test_figure_sets_name_the_paper_files():
    assert [f for f, _ in FIGURE_SETS["pr"]] == PR_FILES + ["residuals.png"]
    assert [f for f, _ in FIGURE_SETS["xyrr"]] == XYRR_FILES + ["residuals.png"]


@pytest.mark.timeout(60)
def test_a_robot_at_rest_draws(tmp_path, monkeypatch):
    exp = experiment("xyrr_dfl")
    run = xyrr_run(exp, samples=80)
    still = np.tile(run.states["position"][:1], (80, 1))
    run = replace(run, states=Series(run.states.t, {"position": still,
                                                    "velocity": np.zeros_like(still),
                                                    "effort": np.zeros_like(still)}))
    sets = dict(dispatch.FIGURE_SETS, xyrr=tuple(
        (f, d) for f, d in dispatch.FIGURE_SETS["xyrr"] if f.startswith("strob")))
    monkeypatch.setattr(dispatch, "FIGURE_SETS", sets)
    paths = draw(exp, run, tmp_path)
    check_pngs(paths, tmp_path, ["stroboscopic.png", "stroboscopic_rrrr.png"])
