"""The offline runner's compiled loop (computed torque, the fault observer, the goal check
and MuJoCo's C ``mj_step`` in one numba function) gives the Python run to the bit, gives
way to Python when something needs the Python objects, and then the result is still the
Python run's."""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import math
import random

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.kernels.computed_torque_kernels import pr_parameters
from uam_control.kernels import compile_all, registered
from uam_control.kernels.jit import expected_signatures
from uam_control.kernels.model_kernels import pr_momentum_terms
from uam_control.controller.controller_core import ControllerCore
from uam_control.estimation.model_calibration import ModelCalibration
from uam_control.estimation.momentum_observer import MomentumObserver
from uam_control.estimation.position_filter import PositionFilter
from uam_control.faults.fault_detection import FaultDetector
from uam_control.faults.fault_monitor import FaultMonitor
from uam_control.faults.fault_supervision import FaultSupervision
from uam_control.faults.residual_bounds import ResidualBounds
from uam_control.laws.computed_torque.computed_torque import ComputedTorque
from uam_control.supervisor.phase_machine import PhaseMachine, position_error
from uam_sim.engine import SimEngine
from uam_control.models.pr_model import PRModel
from uam_experiments.experiment_config import load_experiment
from uam_experiments.fused_offline import ABORT_REASONS, _loop
from uam_experiments import offline_runner
from uam_experiments.offline_runner import run_offline

pytestmark = pytest.mark.skipif(not _loop.AVAILABLE,
                                reason="numba or MuJoCo's C library missing")

RESULT_ARRAYS = ("t", "position", "velocity", "effort", "max_abs_effort", "final_position",
                 "final_velocity")


def _experiment(name="pr_full_regulate", start=None, **values):
    experiment = load_experiment(f"config/experiments/{name}.yaml")
    changed = dict(experiment.values)
    if start is not None:
        changed["experiment.start.position"] = list(start)
    for key, value in values.items():
        changed[f"experiment.{key}"] = value
    return dataclasses.replace(experiment, values=changed)


def assert_same_run(fused, python) -> None:
    """Every array of the two results equal to the bit, and the same events."""
    for name in RESULT_ARRAYS:
        a, b = getattr(fused, name), getattr(python, name)
        assert a.shape == b.shape and np.array_equal(a, b), name
    assert fused.phases == python.phases
    assert fused.goal_ends == python.goal_ends
    assert (fused.goal_success, fused.goal_message) == (python.goal_success, python.goal_message)
    assert fused.goal_time == python.goal_time or (math.isnan(fused.goal_time)
                                                   and math.isnan(python.goal_time))
    assert [r.message() for r in fused.faults] == [r.message() for r in python.faults]


def _both(experiment, **kwargs):
    fused = run_offline(experiment, **kwargs)
    python = run_offline(experiment, fused=False, **kwargs)
    assert python.fused_ticks == 0 and python.fused_note == "fused=False"
    return fused, python


@pytest.mark.parametrize("start, record_every", [
    (None, 1), ((1.0, 3.0), 7), ((-1.0, -3.0), 100), ((0.37, 2.9), 3)])
def test_computed_torque_run_in_the_compiled_loop_is_the_python_run_to_the_bit(start,
                                                                              record_every):
    """pr_full_regulate from the sweep's corners (q2 errors beyond pi wrap): observer,
    detector and model calibration on, as the experiment has them."""
    fused, python = _both(_experiment(start=start), record_every=record_every)
    assert fused.fused_note == "" and fused.fused_ticks > 1000
    assert fused.goal_success
    assert_same_run(fused, python)


@pytest.mark.parametrize("overrides", [
    {"supervisor_node": {"fault_detection.enabled": False}},
    {"controller_node": {"calibration.enabled": False, "position_filter_bandwidth": 0.0}},
    {"supervisor_node": {"fault_detection.position_noise": 1e-4,
                         "fault_detection.velocity_noise": 1e-3}},
], ids=["observer_off", "calibration_and_filter_off", "thresholds_with_noise_terms"])
def test_the_compiled_loop_follows_the_settings_as_python_does(overrides):
    fused, python = _both(_experiment(), overrides=overrides, record_every=5)
    assert fused.fused_note == "" and fused.fused_ticks > 1000
    assert_same_run(fused, python)


@pytest.mark.parametrize("sim, seed", [
    ({"position_noise": 1e-5}, 3), ({"velocity_noise": 1e-4}, 4),
    ({"position_noise": 1e-5, "velocity_noise": 1e-4}, 5)])
def test_sensor_noise_is_the_runners_draws_to_the_bit(sim, seed):
    """The loop draws from a copy of the runner's generator, in its order; the observer
    is told of the noise as a user would (else its residuals cross and Python runs)."""
    sup = {"fault_detection.position_noise": 2e-5, "fault_detection.velocity_noise": 2e-4}
    fused, python = _both(_experiment(), overrides={"sim_node": sim, "supervisor_node": sup},
                          noise_seed=seed, record_every=3, stop_after_goal=1.0)
    assert fused.fused_ticks > 1000, fused.fused_note
    assert_same_run(fused, python)


@pytest.mark.parametrize("delay_steps", [1, 2, 5])
def test_a_command_delay_is_the_runners_delay_line_to_the_bit(delay_steps):
    """Each command reaches the plant delay_steps ticks late. The calibration, which takes
    the command as what was delivered, is off: with it the delay looks like a heavier
    robot and the loop gives way (the same result, in Python); a delay longer than the
    observer's lockstep_delay_cover makes its residuals cross, and the same."""
    fused, python = _both(_experiment(), delay_steps=delay_steps, record_every=2,
                          overrides={"controller_node": {"calibration.enabled": False}})
    if delay_steps <= 2:
        assert fused.fused_ticks > 1000, fused.fused_note
    assert_same_run(fused, python)


def test_a_longer_stay_after_the_goal_is_the_python_run_to_the_bit():
    fused, python = _both(_experiment(), stop_after_goal=2.0, record_every=11)
    assert fused.fused_ticks > 3000
    assert_same_run(fused, python)


@pytest.mark.parametrize("overrides, kwargs, reason", [
    # the plant has friction the observer does not know of: the residual leaves its band
    ({"sim_node": {"friction": [8.0, 0.0]}}, {}, 4),
    # the goal's time runs out mid-motion: the supervisor holds (a law switch)
    ({}, {"timeout": 0.4}, 6),
    # the controller's model is 10 % heavy: the calibration would scale the efforts
    ({"controller_node": {"model.mass_scale": 1.1, "model.inertia_scale": 1.1}}, {}, 10),
], ids=["residual_above_threshold", "goal_timeout", "calibration_applied"])
def test_the_compiled_loop_gives_way_to_python_and_the_run_is_unchanged(overrides, kwargs,
                                                                        reason):
    experiment = _experiment(**{f"goal.{k}": v for k, v in kwargs.items()})
    fused, python = _both(experiment, overrides=overrides, record_every=3)
    assert fused.fused_ticks == 0
    assert fused.fused_note.endswith(ABORT_REASONS[reason]), fused.fused_note
    assert_same_run(fused, python)


@pytest.mark.parametrize("experiment, kwargs, why", [
    ("pr_setpoint", {}, "law iterative_steering"),
    ("pr_fault", {}, "an actuator fault"),
    ("pr_full_regulate", {"then": [(0.5, {"positions": [0.1, 0.0]})]}, "later goals"),
])
def test_runs_the_compiled_loop_cannot_take_say_why_and_run_in_python(experiment, kwargs, why):
    e = _experiment(experiment, duration=1.5)
    result = run_offline(e, record_every=10, **kwargs)
    assert result.fused_ticks == 0 and why in result.fused_note, result.fused_note


def test_the_compiled_loop_calls_the_kernels_with_the_types_compile_all_made():
    compile_all()
    result = run_offline(_experiment(), record_every=10)
    assert result.fused_ticks > 1000
    # (helpers called only from other kernels, such as _horner, get signatures when the
    # loop compiles on a cold cache: they are compiled into it, they say nothing)
    for compiled in registered():
        if expected_signatures(compiled):
            assert set(compiled.signatures) <= expected_signatures(compiled), compiled.__name__


def test_the_loops_disk_cache_is_keyed_on_every_module_it_calls():
    """numba invalidates a cached function by its own file only: the loop's cache key
    holds a digest of the sources of every module whose kernels it calls."""
    called = {value.py_func.__module__ for value in vars(_loop).values()
              if hasattr(value, "py_func")} - {_loop.__name__}     # (its own file: numba's)
    assert called and called <= {module.__name__ for module in _loop._CALLEES}
    assert "uam_sim.native_step" in {module.__name__ for module in _loop._CALLEES}


def test_pr_momentum_terms_kernel_is_the_model_to_the_bit():
    rng = np.random.default_rng(7)
    model = PRModel.from_spec(load_robot("pr_full"))
    p = pr_parameters(model)
    M, c, g, ct = np.empty((2, 2)), np.empty(2), np.empty(2), np.empty(2)
    for _ in range(500):
        q, qdot = rng.normal(0, 3, 2), rng.normal(0, 5, 2)
        pr_momentum_terms(p, q, qdot, M, c, g, ct)
        for ours, theirs in zip((M, c, g, ct), model.momentum_terms(q, qdot)):
            assert np.array_equal(ours, theirs)


def _calibration_state(cal) -> str:
    """Everything a calibration holds, as text (arrays to the bit, by repr of lists)."""
    def plain(x):
        if isinstance(x, np.ndarray):
            return x.tolist()
        if isinstance(x, dict):
            return {k: plain(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [plain(v) for v in x]
        return x
    return repr(plain([cal._window, cal._normal, cal._rhs, cal._yy, cal._rows,
                       list(cal._recent)]))


def test_the_model_calibration_after_a_compiled_run_is_the_python_runs(monkeypatch):
    """Its windows, rows and sums to the bit (the loop took the samples, the calibration
    formed the rows from them), with the observer on and off."""
    cores = []

    class KeptCore(offline_runner.ControllerCore):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            cores.append(self)

    monkeypatch.setattr(offline_runner, "ControllerCore", KeptCore)
    for overrides in ({}, {"supervisor_node": {"fault_detection.enabled": False}}):
        cores.clear()
        fused, python = _both(_experiment(), overrides=overrides, stop_after_goal=2.0)
        assert fused.fused_ticks > 3000
        assert_same_run(fused, python)
        assert cores[1].calibration.rows > 0
        assert (_calibration_state(cores[0].calibration)
                == _calibration_state(cores[1].calibration))


#: The Python the compiled loop (fused_loop.py) does again in its own code: a change in
#: any of these must be made there too.
REPLICATED = (ControllerCore.on_state, ControllerCore._follow_calibration,
              ComputedTorque._update_compiled, PositionFilter.__call__,
              FaultSupervision.on_state, FaultSupervision._judge, FaultSupervision.on_command,
              FaultMonitor.update, FaultMonitor._clipped, MomentumObserver.update,
              ResidualBounds.model_error, ResidualBounds.noise_std, ResidualBounds._due,
              FaultDetector.update, PhaseMachine.on_controller_status, PhaseMachine.on_state,
              position_error, ModelCalibration.update, ModelCalibration._sampled,
              ModelCalibration._terms, SimEngine.set_command, SimEngine.step,
              SimEngine._update_applied, offline_runner.run_offline)
REPLICATED_DIGEST = "388f16f997cdb8c6"


def test_the_python_the_compiled_loop_copies_changes_only_with_it():
    digest = hashlib.sha256("".join(inspect.getsource(f) for f in REPLICATED)
                            .encode()).hexdigest()[:16]
    assert digest == REPLICATED_DIGEST, (
        "code the offline compiled loop copies changed (REPLICATED): make the same change "
        "in uam_experiments/fused_loop.py, run this file's tests, then set "
        f"REPLICATED_DIGEST = {digest!r}")


@pytest.mark.parametrize("seed", range(6))
def test_random_settings_give_the_python_run_to_the_bit(seed):
    """Starts and goals anywhere (hinge errors of several turns), start velocities, track
    goals, tolerances, gains, observer and calibration settings, rates, plant friction."""
    rng = random.Random(seed)
    values = {"start.position": [rng.uniform(-2, 2), rng.uniform(-9, 9)],
              "goal.positions": [rng.uniform(-2, 2), rng.uniform(-9, 9)],
              "start.velocity": [rng.uniform(-1, 1), rng.uniform(-2, 2)],
              "duration": 3.0}
    if rng.random() < 0.4:
        values.update({"goal.action": "track", "goal.duration": rng.uniform(0.5, 2.0)})
    sup = {"regulate_duration": rng.choice([0.3, 1.0, 2.0]),
           "goal.settle_time": rng.choice([0.0, 0.05, 0.5]),
           "fault_detection.lockstep_delay_cover": rng.choice([0, 1, 3]),
           "fault_detection.gain": [rng.choice([20.0, 50.0]), rng.choice([50.0, 150.0])],
           "fault_detection.mass_uncertainty": rng.choice([0.0, 0.05, 0.3])}
    ctl = {"position_filter_bandwidth": rng.choice([0.0, 10.0, 200.0]),
           "calibration.window": rng.choice([0.01, 0.05]),
           "calibration.sample_period": rng.choice([0.002, 0.005])}
    sim = {"friction": [rng.uniform(0, 0.05), rng.uniform(0, 0.05)]}
    if rng.random() < 0.4:
        rate = rng.choice([250.0, 500.0])
        sim["publish_rate"] = ctl["control_rate"] = rate
    e = _experiment(**values)
    fused, python = _both(e, overrides={"supervisor_node": sup, "controller_node": ctl,
                                        "sim_node": sim},
                          record_every=rng.choice([1, 7, 50]),
                          stop_after_goal=rng.choice([0.0, 0.5]))
    assert fused.fused_ticks > 0, fused.fused_note
    assert_same_run(fused, python)


def test_a_record_every_that_is_no_whole_number_is_refused_naming_it():
    for bad in (2.5, 0, True):
        with pytest.raises(ValueError, match="record_every"):
            run_offline(_experiment(), record_every=bad)
