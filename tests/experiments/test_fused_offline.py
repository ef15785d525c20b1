"""The offline runner's compiled loop (computed torque, the fault observer, the goal check
and MuJoCo's C ``mj_step`` in one numba function) gives the Python run to the bit, gives
way to Python when something needs the Python objects, and then the result is still the
Python run's."""

from __future__ import annotations

import collections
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
from uam_control.laws.steering.iterative_steering import IterativeSteering
from uam_control.estimation.velocity_filter import VelocityFilter
from uam_control.laws.steering.alignment import AlignmentPD
from uam_control.laws.steering.goal import SteeringGoal
from uam_control.laws.steering.measurement import PassiveMeasurement
from uam_control.laws.steering.steering_command import to_goal_frame
from uam_control.laws.steering.transition import TransitionPlanner
from uam_common.angles import wrap_angle
from uam_sim.actuator_faults import apply_faults
from uam_control.supervisor.phase_machine import PhaseMachine, position_error
from uam_sim.engine import SimEngine
from uam_control.models.pr_model import PRModel
from uam_experiments import fused_dfl, fused_laws, fused_offline
from uam_experiments.fused_offline import ABORT_REASONS, _loop
from uam_experiments import offline_runner
from uam_experiments.offline_runner import run_offline

from fused_comparison import assert_same_run, both_runs, experiment_with, states_at
from testing import calibration_state

pytestmark = pytest.mark.skipif(not _loop.AVAILABLE,
                                reason="numba or MuJoCo's C library missing")

@pytest.mark.parametrize("start, record_every", [
    (None, 1), ((1.0, 3.0), 7), ((-1.0, -3.0), 100), ((0.37, 2.9), 3)])
def test_computed_torque_run_in_the_compiled_loop_is_the_python_run_to_the_bit(start,
                                                                              record_every):
    """pr_full_regulate from the sweep's corners (q2 errors beyond pi wrap): observer,
    detector and model calibration on, as the experiment has them."""
    fused, python = both_runs(experiment_with(start=start), record_every=record_every)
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
    fused, python = both_runs(experiment_with(), overrides=overrides, record_every=5)
    assert fused.fused_note == "" and fused.fused_ticks > 1000
    assert_same_run(fused, python)


@pytest.mark.parametrize("sim, seed", [
    ({"position_noise": 1e-5}, 3), ({"velocity_noise": 1e-4}, 4),
    ({"position_noise": 1e-5, "velocity_noise": 1e-4}, 5)])
def test_sensor_noise_is_the_runners_draws_to_the_bit(sim, seed):
    """The loop draws from a copy of the runner's generator, in its order; the observer
    is told of the noise as a user would (else its residuals cross and Python runs)."""
    sup = {"fault_detection.position_noise": 2e-5, "fault_detection.velocity_noise": 2e-4}
    fused, python = both_runs(experiment_with(), overrides={"sim_node": sim, "supervisor_node": sup},
                          noise_seed=seed, record_every=3, stop_after_goal=1.0)
    assert fused.fused_ticks > 1000, fused.fused_note
    assert_same_run(fused, python)


@pytest.mark.parametrize("delay_steps", [1, 2, 5])
def test_a_command_delay_is_the_runners_delay_line_to_the_bit(delay_steps):
    """Each command reaches the plant delay_steps ticks late. The calibration, which takes
    the command as what was delivered, is off: with it the delay looks like a heavier
    robot and the loop gives way (the same result, in Python); a delay longer than the
    observer's lockstep_delay_cover makes its residuals cross, and the same."""
    fused, python = both_runs(experiment_with(), delay_steps=delay_steps, record_every=2,
                          overrides={"controller_node": {"calibration.enabled": False}})
    if delay_steps <= 2:
        assert fused.fused_ticks > 1000, fused.fused_note
    assert_same_run(fused, python)


def test_a_longer_stay_after_the_goal_is_the_python_run_to_the_bit():
    fused, python = both_runs(experiment_with(), stop_after_goal=2.0, record_every=11)
    assert fused.fused_ticks > 3000
    assert_same_run(fused, python)


@pytest.mark.parametrize("overrides, kwargs, reason", [
    # the plant has friction the observer does not know of: the residual leaves its band
    ({"sim_node": {"friction": [8.0, 0.0]}}, {}, 4),
    # the goal's time runs out mid-motion: the supervisor holds (a law switch)
    ({}, {"timeout": 0.4}, 6),
], ids=["residual_above_threshold", "goal_timeout"])
def test_the_compiled_loop_hands_back_at_the_tick_python_must_take_and_the_run_is_unchanged(
        overrides, kwargs, reason):
    """The loop runs again up to the start of the tick that needed Python and leaves the
    Python objects as their own ticks would have: the fault detector's history, the
    observer, the phase machine, the delay line; Python takes that tick and goes on."""
    experiment = experiment_with(**{f"goal.{k}": v for k, v in kwargs.items()})
    fused, python = both_runs(experiment, overrides=overrides, record_every=3)
    assert fused.fused_ticks > 50
    assert fused.fused_note.startswith(f"handed back to Python at tick "
                                       f"{fused.fused_ticks + 2}: {ABORT_REASONS[reason]}")
    assert_same_run(fused, python)


@pytest.mark.parametrize("name, scale", [("pr_full_regulate", 1.1), ("pr_setpoint", 0.9)])
def test_a_calibration_that_scales_the_efforts_is_followed_in_the_loop(monkeypatch, name,
                                                                        scale):
    """The controller's model is 10 % off: once the calibration's estimate is applied, the
    controller scales the law's efforts by it, anew at each window's end. The loop runs
    the stretch again pausing at every window's end, where Python's calibration takes
    the window and the loop goes on with the controller's new scale: the Python run, to
    the bit, with the efforts scaled in the loop."""
    overrides = {"controller_node": {"model.mass_scale": scale, "model.inertia_scale": scale}}
    paused = []
    real = fused_offline.CalibrationFollower.window_ended

    def counted(self, *args):
        paused.append(self.core.effort_scale)
        return real(self, *args)

    monkeypatch.setattr(fused_offline.CalibrationFollower, "window_ended", counted)
    e = experiment_with(name, duration=40.0)
    fused, python = both_runs(e, overrides=overrides, record_every=3, stop_after_goal=1.0)
    assert fused.goal_success, fused.goal_message
    assert fused.fused_ticks > 0.95 * 3 * len(python.t), fused.fused_note
    assert len(set(paused)) > 10, paused      # (the scale moved at many windows)
    assert abs(paused[-1] - 1.0 / scale) < 0.02, paused[-1]
    assert_same_run(fused, python)


FAULTS = {
    "torque_loss_q2": (["q2"], ["torque_loss"], [1.0], [0.0]),
    "partial_q1": (["q1"], ["partial"], [0.7], [0.3]),
    "stuck_q2_and_torque_loss_q1": (["q2", "q1"], ["stuck", "torque_loss"], [0.55, 1.3],
                                    [0.0, 0.0]),
}


@pytest.mark.parametrize("fault", FAULTS, ids=list(FAULTS))
@pytest.mark.parametrize("sim, delay_steps", [({}, 0), ({"velocity_noise": 1e-4}, 0),
                                              ({}, 1)], ids=["exact", "noise", "delay"])
def test_a_run_with_an_actuator_fault_is_compiled_until_it_strikes_and_is_the_python_run(
        fault, sim, delay_steps):
    """pr_fault's story on pr_full: the loop runs computed torque up to the tick before the
    fault's onset and hands back; Python sees the fault, isolates it (onset, kind and fit
    from the detector's history, which the loop kept) and switches law, as in a Python
    run to the bit."""
    joints, kinds, at_times, fractions = FAULTS[fault]
    e = experiment_with(**{"faults.joints": joints, "faults.kinds": kinds,
                       "faults.at_times": at_times, "faults.fractions": fractions,
                       "duration": 4.0})
    sup = {"fault_detection.velocity_noise": 2e-4} if sim else {}
    ctl = {"calibration.enabled": False} if delay_steps else {}
    fused, python = both_runs(e, overrides={"sim_node": sim, "supervisor_node": sup,
                                        "controller_node": ctl},
                          noise_seed=11, delay_steps=delay_steps, record_every=2)
    first = min(at_times)
    assert fused.fused_ticks >= int(first * 1000) - 5, fused.fused_note
    assert fused.fused_note.startswith("handed back to Python"), fused.fused_note
    assert python.faults, "the fault was not isolated"
    assert_same_run(fused, python)


@pytest.mark.parametrize("then", [
    [(0.5, {"positions": [0.1, 0.0]})],
    [(2.5, {"positions": [-0.4, 1.0]}), (3.0, {"action": "track", "positions": [0.0, 0.5],
                                               "duration": 1.0})],
], ids=["mid_motion", "after_the_goal"])
def test_later_goals_are_sent_by_python_where_the_loop_hands_back(then):
    fused, python = both_runs(experiment_with(duration=5.0), then=then, record_every=4)
    assert fused.fused_ticks >= int(then[0][0] * 1000) - 5, fused.fused_note
    assert len(fused.goal_ends) == len(then) + 1
    assert_same_run(fused, python)


@pytest.mark.parametrize("experiment, kwargs, why", [
    ("pendubot_swingup", {}, "law swingup"),
    ("rr_elbow_setpoint", {}, "law elbow_steering"),
])
def test_runs_the_compiled_loop_cannot_take_say_why_and_run_in_python(monkeypatch, experiment,
                                                                      kwargs, why):
    tries = []
    real = offline_runner.fused_blocker
    monkeypatch.setattr(offline_runner, "fused_blocker",
                        lambda **a: tries.append(real(**a)) or tries[-1])
    e = experiment_with(experiment, duration=1.5, **kwargs)
    result = run_offline(e, record_every=10)
    assert result.fused_ticks == 0 and why in result.fused_note, result.fused_note
    # (asked once per law object, not at every one of the 1500 ticks)
    assert len(tries) <= 3, tries


def test_the_compiled_loop_calls_the_kernels_with_the_types_compile_all_made():
    compile_all()
    result = run_offline(experiment_with(), record_every=10)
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
    # ... and the parts compiled only into it are not cached on their own: their cache,
    # keyed on their file, would keep a changed kernel's old code in a recompiled loop
    for module in (fused_laws, fused_dfl):
        parts = [value for value in vars(module).values() if hasattr(value, "py_func")
                 and value.py_func.__module__ == module.__name__]
        assert parts and all(type(p._cache).__name__ == "NullCache" for p in parts), \
            module.__name__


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
        fused, python = both_runs(experiment_with(), overrides=overrides, stop_after_goal=2.0)
        assert fused.fused_ticks > 3000
        assert_same_run(fused, python)
        assert cores[1].calibration.rows > 0
        assert (calibration_state(cores[0].calibration)
                == calibration_state(cores[1].calibration))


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
              SimEngine._update_applied, offline_runner.run_offline, IterativeSteering.update,
              IterativeSteering._output, IterativeSteering._at_goal, VelocityFilter.__call__,
              AlignmentPD.acceleration, AlignmentPD.aligned, AlignmentPD.misaligned,
              TransitionPlanner.over, SteeringGoal.projected, PassiveMeasurement.add,
              wrap_angle, apply_faults, TransitionPlanner.desired_velocity,
              TransitionPlanner.approach_speed, TransitionPlanner.spin_down,
              SteeringGoal.frame, to_goal_frame)
REPLICATED_DIGEST = "f711a0544a0b8b6c"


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
    e = experiment_with(**values)
    fused, python = both_runs(e, overrides={"supervisor_node": sup, "controller_node": ctl,
                                        "sim_node": sim},
                          record_every=rng.choice([1, 7, 50]),
                          stop_after_goal=rng.choice([0.0, 0.5]))
    assert fused.fused_ticks > 0, fused.fused_note
    assert_same_run(fused, python)


def test_a_record_every_that_is_no_whole_number_is_refused_naming_it():
    for bad in (2.5, 0, True):
        with pytest.raises(ValueError, match="record_every"):
            run_offline(experiment_with(), record_every=bad)


@pytest.mark.parametrize("then_at, overrides", [
    (1.0, {}),
    (0.8, {"sim_node": {"velocity_noise": 1e-4},
           "supervisor_node": {"fault_detection.velocity_noise": 2e-4,
                               "fault_detection.position_noise": 1e-5}}),
    (2.6, {"controller_node": {"position_filter_bandwidth": 50.0}}),
], ids=["mid_motion", "noise_terms", "after_the_goal_filtered"])
def test_after_a_hand_back_the_python_objects_hold_what_their_own_ticks_would_have(
        monkeypatch, then_at, overrides):
    """The controller core, the fault supervision (observer, bounds, detector with its
    history) and the phase machine, attribute by attribute, at the start of the tick the
    loop handed back at, against a run that was Python all along."""
    then = [(then_at, {"positions": [0.2, -0.3]})]
    fused, python = states_at(monkeypatch, then_at, lambda: both_runs(
        experiment_with(duration=3.0), overrides=overrides, then=then, record_every=5))
    assert fused.fused_note.startswith(f"handed back to Python at tick {int(then_at * 1000)}")
    assert_same_run(fused, python)


@pytest.mark.parametrize("which, overrides", [
    (2, {}),
    (5, {"sim_node": {"velocity_noise": 1e-4},
         "supervisor_node": {"fault_detection.velocity_noise": 2e-4}}),
], ids=["exact", "noisy_sensors"])
def test_after_a_steering_command_the_law_holds_what_its_own_ticks_would_have(
        monkeypatch, which, overrides):
    """pr_setpoint: at the end of a steering command (the ``which``-th hand-back), the law
    (its velocity filters, k2 estimator sums, peaks, last accelerations), the controller
    core, the fault supervision and the phase machine, against a Python run."""
    ends = []
    real = offline_runner.run_fused

    def recording(**kwargs):
        stretch = real(**kwargs)
        if stretch.reason == 11 and stretch.ticks:
            ends.append(stretch.last_tick)
        return stretch

    monkeypatch.setattr(offline_runner, "run_fused", recording)
    e = experiment_with("pr_setpoint")
    run_offline(e, overrides=overrides, noise_seed=3, record_every=50)
    monkeypatch.setattr(offline_runner, "run_fused", real)
    assert len(ends) > which
    at = ends[which] * 1e-3       # (1 kHz: tick k at k ms)
    fused, python = states_at(monkeypatch, at, lambda: both_runs(
        e, overrides=overrides, noise_seed=3, record_every=50))
    assert_same_run(fused, python)


def test_the_papers_steering_run_has_its_commands_compiled_and_is_the_python_run():
    """pr_setpoint (Figs. 9-11): the contraction iterations and transition pulses run in
    the loop, each handed back at its end for the law's decision; the PD, coast and
    measurement maneuvers run in Python."""
    fused, python = both_runs(experiment_with("pr_setpoint"), record_every=2)
    assert fused.goal_success
    assert fused.fused_ticks > 0.6 * len(python.t) * 2, fused.fused_note
    assert "handed back to Python" in fused.fused_note, fused.fused_note
    assert_same_run(fused, python)


@pytest.mark.parametrize("seed", range(5))
def test_steering_with_random_settings_gives_the_python_run_to_the_bit(seed):
    """Starts and goals anywhere, sensor noise, k2 adaptation on and off, plant friction
    the law does not know, a command delay, observer and calibration on and off."""
    rng = random.Random(100 + seed)
    values = {"start.position": [rng.uniform(-0.8, 0.8), rng.uniform(-3, 3)],
              # (inside a quadrant: a goal on its boundary is the boundary approach's)
              "goal.positions": [rng.uniform(-0.5, 0.5), rng.randint(-3, 2) * math.pi / 2
                                 + rng.uniform(0.25, math.pi / 2 - 0.25)],
              "duration": 12.0}
    ctl = {"steering.adapt_k2": rng.random() < 0.6,
           "steering.velocity_noise": rng.choice([0.0, 1e-4]),
           "calibration.enabled": rng.random() < 0.5}
    sim = {"friction": [rng.choice([0.0, 0.05]), rng.choice([0.0, 1e-3])]}
    sup = {"fault_detection.enabled": rng.random() < 0.7,
           "fault_detection.friction_uncertainty": [0.1, 2e-3]}
    if rng.random() < 0.5:
        sim["velocity_noise"] = 1e-4
        sup["fault_detection.velocity_noise"] = 2e-4
    delay = rng.choice([0, 0, 1])
    if delay:
        ctl["calibration.enabled"] = False
    fused, python = both_runs(experiment_with("pr_setpoint", **values), delay_steps=delay,
                          noise_seed=seed, record_every=rng.choice([1, 5]),
                          overrides={"sim_node": sim, "controller_node": ctl,
                                     "supervisor_node": sup})
    assert fused.fused_ticks > 0, fused.fused_note
    assert_same_run(fused, python)


def test_a_fault_run_is_compiled_before_the_fault_and_in_the_steering_after_it():
    """pr_fault: computed torque in the loop until q2's actuator fails; Python isolates the
    loss and switches to steering, whose commands the loop takes again."""
    e = experiment_with("pr_fault")
    fused, python = both_runs(e, record_every=2)
    assert python.goal_success and [f.joint_name for f in python.faults] == ["q2"]
    assert fused.fused_ticks > 1000 + 0.4 * (len(python.t) * 2 - 1000), fused.fused_note
    assert_same_run(fused, python)


def test_steerings_coast_to_a_pulse_window_and_spin_down_run_in_the_loop_as_in_python(
        monkeypatch):
    """pr_setpoint from (0.56, 1.67) (a start of the pr_start_grid sweep): q2 spins too
    fast for a pulse, the law spins it down (30 s) and coasts to a pulse window; both in
    the loop (their end checks, the spin-down's acceleration), the Python run to the
    bit, and the law as its own ticks leave it at the spin-down's end."""
    ran = collections.Counter()
    ends = []
    real = offline_runner.run_fused

    def recording(**kwargs):
        name = kwargs["core"].law._maneuver_name
        stretch = real(**kwargs)
        ran[name] += stretch.ticks
        if name == "spin_down" and stretch.reason == 11 and stretch.ticks:
            ends.append(stretch.last_tick)
        return stretch

    monkeypatch.setattr(offline_runner, "run_fused", recording)
    e = experiment_with("pr_setpoint", start=(0.5555555555555554, 1.666666666666666),
                        duration=90.0)
    run_offline(e, record_every=100)
    monkeypatch.setattr(offline_runner, "run_fused", real)
    assert ran["spin_down"] > 10000 and ran["coast_to_window"] > 1000, ran
    fused, python = states_at(monkeypatch, ends[0] * 1e-3, lambda: both_runs(
        e, record_every=20))
    assert fused.goal_success, fused.goal_message
    assert_same_run(fused, python)

