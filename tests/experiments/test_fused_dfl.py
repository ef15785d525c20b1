"""The DFL tracking law of the (XY)_a(RR)_u robot in the offline compiled loop (its
tracking ticks and its hold at the goal), and computed torque with the observer of the
fully actuated xyrr_full: the Python run to the bit, handed back wherever the law does
something else, and the Python objects then hold what their own ticks would have."""

from __future__ import annotations

import hashlib
import inspect
import random

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.kernels.computed_torque_kernels import xyrr_parameters
from uam_control.kernels.model_kernels import XYRR, momentum_terms, xyrr_momentum_terms
from uam_control.laws.dfl.flat_tracking import FlatTracking
from uam_control.models.xyrr_model import XYRRModel
from uam_control.supervisor.phase_machine import PhaseMachine
from uam_experiments.fused_dfl import HAND_BACK_WHY

HAND_BACK_WHY_REPLAN = "the model calibration asks for a re-plan"
from uam_experiments import offline_runner
from uam_experiments.fused_offline import ABORT_REASONS, DFL_ABORT, _loop

from fused_comparison import assert_same_run, both_runs, experiment_with, states_at

pytestmark = pytest.mark.skipif(not _loop.AVAILABLE,
                                reason="numba or MuJoCo's C library missing")


def test_the_papers_dfl_run_is_compiled_while_it_tracks_and_holds_and_is_the_python_run():
    """xyrr_dfl (Figs. 3-6): Python builds the plan and takes the first tick of the hold
    at T (it sets the hold's target); the loop takes every other tick."""
    fused, python = both_runs(experiment_with("xyrr_dfl"), record_every=1)
    assert fused.goal_success, fused.goal_message
    assert fused.fused_ticks >= len(python.t) - 5, fused.fused_note
    assert fused.fused_note.startswith(
        f"handed back to Python at tick 10000: {HAND_BACK_WHY[4]}"), fused.fused_note
    assert_same_run(fused, python)


def test_the_xyrr_fault_run_is_compiled_before_the_fault_and_in_the_dfl_after_it():
    """xyrr_fault: computed torque with the observer on xyrr_full in the loop until q3
    and q4 lose their torque; Python isolates both and plans DFL from the moving state;
    the loop then tracks that plan and holds."""
    fused, python = both_runs(experiment_with("xyrr_fault"), record_every=2)
    assert fused.goal_success, fused.goal_message
    assert sorted(r.joint_name for r in python.faults) == ["q3", "q4"]
    assert fused.fused_ticks > 0.95 * 2 * len(python.t), fused.fused_note
    assert_same_run(fused, python)


@pytest.mark.parametrize("experiment, overrides, delay_steps", [
    ("xyrr_dfl", {"supervisor_node": {"fault_detection.enabled": False}}, 0),
    ("xyrr_dfl", {"controller_node": {"calibration.enabled": False,
                                      "position_filter_bandwidth": 0.0}}, 0),
    ("xyrr_dfl", {"sim_node": {"velocity_noise": 1e-4},
                  "supervisor_node": {"fault_detection.velocity_noise": 2e-4}}, 0),
    ("xyrr_dfl", {"controller_node": {"calibration.enabled": False}}, 1),
    ("xyrr_fault", {"sim_node": {"velocity_noise": 1e-4},
                    "supervisor_node": {"fault_detection.velocity_noise": 2e-4}}, 0),
], ids=["observer_off", "calibration_and_filter_off", "noise", "delay", "fault_noise"])
def test_the_dfl_loop_follows_the_settings_as_python_does(experiment, overrides,
                                                          delay_steps):
    fused, python = both_runs(experiment_with(experiment, duration=14.0), overrides=overrides,
                              delay_steps=delay_steps, noise_seed=5, record_every=3)
    assert fused.fused_ticks > 9000, fused.fused_note
    assert_same_run(fused, python)


def test_a_plan_the_law_loses_is_handed_to_python_at_the_tick_it_gives_up():
    """A tracking-error limit far below the plant's own: the tick whose error crosses it
    is Python's (the loop runs up to its start), which brakes and gives the goal up."""
    overrides = {"controller_node": {"dfl.tracking_error_limit": 1e-9}}
    fused, python = both_runs(experiment_with("xyrr_dfl", duration=3.0), overrides=overrides,
                              record_every=1)
    assert not python.goal_success and "tracking_lost" in python.goal_message
    assert f"{ABORT_REASONS[DFL_ABORT]}" in fused.fused_note, fused.fused_note
    assert fused.fused_ticks > 0
    assert_same_run(fused, python)


@pytest.mark.parametrize("then_at", [4.0, 10.4], ids=["tracking", "hold"])
def test_after_a_hand_back_the_dfl_law_holds_what_its_own_ticks_would_have(monkeypatch,
                                                                          then_at):
    """A later track goal (at 4 s, mid-plan; at 10.4 s, in the hold): the DFL law (its
    compensator state, last error and flow, prediction, counts), the controller core,
    the fault supervision and the phase machine at that tick, against a Python run."""
    then = [(then_at, {"action": "track", "positions": [1.5, 1.5, 0.0, 0.3],
                       "duration": 6.0})]
    fused, python = states_at(monkeypatch, then_at, lambda: both_runs(
        experiment_with("xyrr_dfl", duration=12.0), then=then, record_every=5))
    assert fused.fused_ticks > 0.9 * (then_at * 1000), fused.fused_note
    assert_same_run(fused, python)


def test_a_dfl_correction_motion_is_planned_by_python_where_the_loop_hands_back(monkeypatch):
    """xyrr_full loses q4 at 2.7 s, near the end of its computed-torque motion: the DFL
    motion from there ends off the goal and, its hold out of tolerance for
    regulate_dfl_correction_wait, the supervisor plans another (at 13.251 s); the loop
    hands that tick back with the phase machine's clock of it."""
    e = experiment_with("xyrr_fault", duration=40.0, **{
        "faults.joints": ["q4"], "faults.kinds": ["torque_loss"], "faults.at_times": [2.7],
        "faults.fractions": [0.0]})
    whys = []
    real = offline_runner.run_fused

    def recording(**kwargs):
        stretch = real(**kwargs)
        whys.append((stretch.last_tick, stretch.why))
        return stretch

    monkeypatch.setattr(offline_runner, "run_fused", recording)
    fused, python = states_at(monkeypatch, 13.251, lambda: both_runs(e, record_every=5))
    starts = [t for t, law, phase in python.phases if (law, phase) == ("dfl_tracking",
                                                                        "tracking")]
    assert len(starts) == 2 and abs(starts[1] - 13.251) < 1e-9, python.phases
    assert python.goal_success, python.goal_message
    assert (13250, ABORT_REASONS[14]) in whys, whys     # (the law lands a tick later)
    assert fused.fused_ticks > 20000, fused.fused_note
    assert_same_run(fused, python)


def test_a_re_plan_the_calibration_asks_for_is_handed_to_python_at_its_tick(monkeypatch):
    """The DFL law's model is 3 % heavy: at the window whose estimate moved by more than
    its errors (0.45 s) the controller asks for the same goal again, planned with the
    calibrated model from the state then; the loop (pausing at the windows' ends once it
    found one) hands that tick back, the core holding the request as its own tick left
    it; the new plan then runs in the loop."""
    scaled = {"model.mass_scale": 1.03, "model.inertia_scale": 1.03}
    overrides = {"controller_node": scaled, "supervisor_node": scaled}
    e = experiment_with("xyrr_dfl", duration=14.0)
    fused, python = states_at(monkeypatch, 0.451, lambda: both_runs(
        e, overrides=overrides, record_every=5))
    assert fused.fused_note.startswith(f"handed back to Python at tick 451: "
                                       f"{HAND_BACK_WHY_REPLAN}"), fused.fused_note
    assert python.phases[-1][0] == pytest.approx(10.451), python.phases   # (the new plan)
    assert fused.goal_success and fused.fused_ticks > 11000, fused.fused_note
    assert_same_run(fused, python)


@pytest.mark.parametrize("seed", range(3))
def test_dfl_with_random_settings_gives_the_python_run_to_the_bit(seed):
    """Starts and goals anywhere in the plane, motion times, poles, filter, observer and
    calibration settings, rates, base friction the law does not know."""
    rng = random.Random(300 + seed)
    values = {"start.position": [rng.uniform(-2, 2), rng.uniform(-2, 2),
                                 rng.uniform(-3, 3), rng.uniform(-1.0, 1.0)],
              "goal.positions": [rng.uniform(-2, 2), rng.uniform(-2, 2),
                                 rng.uniform(-3, 3), rng.uniform(-1.0, 1.0)],
              "goal.duration": rng.uniform(4.0, 10.0), "duration": 12.0}
    ctl = {"dfl.pole": rng.choice([1.0, 2.0, 4.0]),
           "position_filter_bandwidth": rng.choice([0.0, 50.0, 200.0]),
           "calibration.window": rng.choice([0.01, 0.05])}
    sup = {"goal.settle_time": rng.choice([0.0, 0.2]),
           "fault_detection.gain": [rng.choice([20.0, 50.0])] * 2 + [50.0, 50.0],
           "fault_detection.mass_uncertainty": rng.choice([0.0, 0.05])}
    sim = {"friction": [rng.choice([0.0, 0.01]), 0.0, 0.0, 0.0]}
    if rng.random() < 0.4:
        sim["publish_rate"] = ctl["control_rate"] = 500.0
    fused, python = both_runs(experiment_with("xyrr_dfl", **values),
                              overrides={"controller_node": ctl, "supervisor_node": sup,
                                         "sim_node": sim},
                              record_every=rng.choice([1, 9]))
    if python.law_build_times:
        assert fused.fused_ticks > 0, fused.fused_note
    assert_same_run(fused, python)


@pytest.mark.parametrize("start", [(0.5, -0.5, 2.0, -1.0), (-1.0, 2.0, -3.0, 2.5)])
def test_computed_torque_of_xyrr_full_with_its_observer_is_the_python_run(start):
    e = experiment_with("xyrr_fault", start=start, **{"faults.joints": [],
                                                      "faults.kinds": [],
                                                      "faults.at_times": [],
                                                      "faults.fractions": [],
                                                      "duration": 5.0})
    fused, python = both_runs(e, record_every=4)
    assert fused.goal_success and fused.fused_note == "", fused.fused_note
    assert_same_run(fused, python)


def test_xyrr_momentum_terms_kernel_is_the_model_to_the_bit():
    rng = np.random.default_rng(8)
    spec = load_robot("xyrr_full")
    for friction in ((0.0,) * 4, (0.3, 0.1, 0.02, 0.05)):
        model = XYRRModel.from_spec(spec.with_changes(viscous_friction=friction))
        p = xyrr_parameters(model)
        M, c, g, ct = np.empty((4, 4)), np.empty(4), np.empty(4), np.empty(4)
        for _ in range(300):
            q, qdot = rng.normal(0, 3, 4), rng.normal(0, 5, 4)
            for kernel in (lambda *a: xyrr_momentum_terms(*a),
                           lambda *a: momentum_terms(XYRR, *a)):
                kernel(p, q, qdot, M, c, g, ct)
                for ours, theirs in zip((M, c, g, ct), model.momentum_terms(q, qdot)):
                    assert np.array_equal(ours, theirs)


#: The Python of the DFL law and of the XYRR model the compiled loop does again
#: (fused_dfl.py, model_kernels.py): a change in any of these must be made there too.
REPLICATED = (FlatTracking.update, FlatTracking._in_motion, FlatTracking._after_motion,
              FlatTracking._compensator_state, FlatTracking._track, FlatTracking._tracked,
              FlatTracking._hold, FlatTracking._output, FlatTracking._clip,
              FlatTracking._pfl, PhaseMachine._correction, XYRRModel.momentum_terms, XYRRModel.inertia,
              XYRRModel._bias_tuple, XYRRModel.pfl_effort_xy)
REPLICATED_DIGEST = "daca2b643b52516f"


def test_the_dfl_python_the_compiled_loop_copies_changes_only_with_it():
    digest = hashlib.sha256("".join(inspect.getsource(f) for f in REPLICATED)
                            .encode()).hexdigest()[:16]
    assert digest == REPLICATED_DIGEST, (
        "code the offline compiled loop copies changed (REPLICATED): make the same change "
        "in uam_experiments/fused_dfl.py or uam_control/kernels/model_kernels.py, run this "
        f"file's tests, then set REPLICATED_DIGEST = {digest!r}")

