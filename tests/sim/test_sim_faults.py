"""Actuator faults, the safe-state brake and the engine's input checks.

Faults act on what an actuator applies, from the first physics step whose
start time is >= the onset; a bad request raises ValueError naming the field
and changes nothing. The brake replaces the command on actuated joints by a
saturated viscous law.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uam_sim.actuator_faults import ActuatorFault, apply_faults, pending
from uam_sim.engine import SimEngine
from uam_common.robot_spec import load_robot

pytestmark = pytest.mark.timeout(60)

Q0 = np.array([0.2, 0.7])
QD0 = np.array([0.3, -0.5])


def pr_full(**kwargs):
    engine = SimEngine(load_robot("pr_full"), **kwargs)
    engine.reset(Q0, QD0)
    return engine


def steps_until(engine, t):
    engine.step(int(round((t - engine.time) / engine.physics_dt)))


# ------------------------------------------------------------ pure model
def test_apply_faults_is_pure_and_implements_each_kind():
    commanded = np.array([4.0, -2.0, 3.0])
    previous = np.array([1.0, 1.5, -0.5])
    faults = [ActuatorFault(0, "torque_loss", onset=1.0), ActuatorFault(1, "partial", 0.25, 1.0),
              ActuatorFault(2, "stuck", onset=1.0)]
    before = apply_faults(faults, commanded, 0.999, previous)
    np.testing.assert_array_equal(before, commanded)
    after = apply_faults(faults, commanded, 1.0, previous)
    np.testing.assert_array_equal(after, [0.0, -0.5, -0.5])
    np.testing.assert_array_equal(commanded, [4.0, -2.0, 3.0])  # inputs untouched
    np.testing.assert_array_equal(previous, [1.0, 1.5, -0.5])
    assert pending(faults, 0.5) and not pending(faults, 1.0)
    assert apply_faults(faults, commanded, 1.0 - 1e-10, previous, tol=1e-9)[0] == 0.0
    with pytest.raises(ValueError, match="^fraction"):
        ActuatorFault(0, "partial", 1.0)
    with pytest.raises(ValueError, match="^kind"):
        ActuatorFault(0, "melted")


# -------------------------------------------------------- each fault kind
def test_torque_loss_applies_zero_and_the_joint_then_moves_as_a_passive_joint():
    engine = pr_full()
    command = np.array([5.0, 3.0])
    engine.set_command(command)
    engine.inject_fault("q2", "torque_loss", at_time=0.5)
    steps_until(engine, 0.499)
    np.testing.assert_array_equal(engine.applied_effort, [5.0, 3.0])
    engine.step()
    assert engine.time == 0.5
    np.testing.assert_array_equal(engine.applied_effort, [5.0, 0.0])
    np.testing.assert_array_equal(engine.data.ctrl, [5.0, 0.0])
    # From the onset on, it is the passive robot: compare with `pr`.
    passive = SimEngine(load_robot("pr"))
    passive.reset(engine.q, engine.qdot, time=engine.time)
    passive.set_command(command)
    engine.set_command([5.0, -40.0])  # commands to the failed joint do nothing
    for _ in range(1000):
        engine.step()
        passive.step()
    assert np.abs(engine.q - passive.q).max() < 1e-12
    assert np.abs(engine.qdot - passive.qdot).max() < 1e-12
    assert engine.applied_effort[1] == 0.0


def test_partial_fault_applies_the_fraction_of_every_later_command():
    engine = pr_full()
    engine.inject_fault("q1", "partial", fraction=0.3)
    for command in ([10.0, 2.0], [-7.0, 1.0], [200.0, 0.0]):
        engine.set_command(command)
        engine.step()
        clipped = np.clip(command, -engine.effort_limit, engine.effort_limit)
        np.testing.assert_allclose(engine.applied_effort, [0.3 * clipped[0], clipped[1]],
                                   rtol=0, atol=1e-15)
    assert engine.applied_effort[0] == pytest.approx(30.0)  # 0.3 of the 100 N limit


def test_stuck_fault_keeps_the_effort_applied_at_onset_whatever_is_commanded():
    engine = pr_full()
    engine.set_command([6.0, -1.5])
    engine.step(10)
    engine.inject_fault("q2", "stuck", at_time=0.1)
    steps_until(engine, 0.099)
    engine.set_command([1.0, 2.0])  # last command before the onset
    engine.step()
    assert engine.time == pytest.approx(0.1, abs=1e-15)
    np.testing.assert_array_equal(engine.applied_effort, [1.0, 2.0])
    for command in ([0.0, -9.0], [3.0, 40.0]):
        engine.set_command(command)
        engine.step(50)
        np.testing.assert_array_equal(engine.applied_effort, [command[0], 2.0])
    engine.brake(5.0)
    engine.step(3)
    assert engine.applied_effort[1] == 2.0  # a stuck actuator cannot brake either
    engine.reset(Q0, QD0)  # back to t = 0, before the onset: the fault has struck already
    assert engine.applied_effort[1] == 2.0
    engine.step(200)
    assert engine.applied_effort[1] == 2.0


@pytest.mark.parametrize("onset, first_step", [(0.5, 500), (0.2504, 251), (0.0, 0),
                                               (1e-3, 1)])
def test_fault_onset_is_the_first_step_whose_start_time_is_at_or_after_it(onset, first_step):
    engine = pr_full()
    engine.set_command([8.0, 1.0])
    engine.inject_fault("q1", "torque_loss", at_time=onset)
    applied = []
    for _ in range(600):
        applied.append(engine.applied_effort[0])  # held over the step starting now
        engine.step()
    k = next(i for i, value in enumerate(applied) if value == 0.0)
    assert k == first_step
    assert all(value == 8.0 for value in applied[:k]) and all(v == 0.0 for v in applied[k:])


def test_fault_onset_none_or_in_the_past_means_now():
    engine = pr_full()
    engine.set_command([8.0, 1.0])
    engine.step(100)
    fault = engine.inject_fault("q1", "partial", fraction=0.5, at_time=0.02)
    assert fault.onset == engine.time == pytest.approx(0.1)
    assert engine.applied_effort[0] == 4.0
    fault = engine.inject_fault("q2", "torque_loss")
    assert fault.onset == engine.time
    assert engine.applied_effort[1] == 0.0
    assert [f.joint_name for f in engine.faults] == ["q1", "q2"]


@pytest.mark.parametrize("kwargs, field", [
    (dict(joint_name="q9", kind="torque_loss"), "joint_name"),
    (dict(joint_name=3, kind="torque_loss"), "joint_name"),
    (dict(joint_name="q2", kind="torque_loss", robot="pr"), "joint_name"),  # passive
    (dict(joint_name="q1", kind="broken"), "kind"),
    (dict(joint_name="q1", kind="partial", fraction=1.0), "fraction"),
    (dict(joint_name="q1", kind="partial", fraction=-0.1), "fraction"),
    (dict(joint_name="q1", kind="partial", fraction=float("nan")), "fraction"),
    (dict(joint_name="q1", kind="stuck", fraction=2.0), "fraction"),
    (dict(joint_name="q1", kind="stuck", at_time=float("nan")), "at_time"),
    (dict(joint_name="q1", kind="stuck", at_time=float("inf")), "at_time"),
    (dict(joint_name="q1", kind="stuck", at_time="soon"), "at_time"),
])
def test_bad_fault_requests_raise_naming_the_field_and_change_nothing(kwargs, field):
    kwargs = dict(kwargs)
    engine = SimEngine(load_robot(kwargs.pop("robot", "pr_full")))
    engine.set_command([5.0, 0.0])
    before = (engine.faults, engine.applied_effort, engine.q, engine.time)
    with pytest.raises(ValueError, match=f"^{field}"):
        engine.inject_fault(**kwargs)
    after = (engine.faults, engine.applied_effort, engine.q, engine.time)
    assert before[0] == after[0] == []
    for a, b in zip(before[1:], after[1:]):
        np.testing.assert_array_equal(a, b)


def test_a_second_fault_on_the_same_joint_is_rejected_until_faults_are_cleared():
    engine = pr_full()
    engine.inject_fault("q1", "partial", fraction=0.5, at_time=2.0)
    with pytest.raises(ValueError, match="^joint_name.*already has"):
        engine.inject_fault("q1", "torque_loss")
    assert len(engine.faults) == 1
    engine.clear_faults()
    engine.set_command([4.0, 0.0])
    assert engine.faults == [] and engine.applied_effort[0] == 4.0


def test_faults_on_xyrr_full_make_the_failed_joints_passive():
    engine = SimEngine(load_robot("xyrr_full"))
    engine.reset([1.0, 1.0, 0.0, math.pi / 8])
    engine.inject_fault("q4", "torque_loss", at_time=0.01)
    engine.inject_fault("q3", "stuck", at_time=0.02)
    engine.set_command([1.0, 2.0, 3.0, 4.0])
    engine.step(15)
    np.testing.assert_array_equal(engine.applied_effort, [1.0, 2.0, 3.0, 0.0])
    engine.set_command([-1.0, -2.0, -3.0, -4.0])
    engine.step(10)
    np.testing.assert_array_equal(engine.applied_effort, [-1.0, -2.0, -3.0, 0.0])
    engine.set_command([5.0, 5.0, 5.0, 5.0])
    engine.step()
    np.testing.assert_array_equal(engine.applied_effort, [5.0, 5.0, -3.0, 0.0])


# ------------------------------------------------------------------- brake
@pytest.mark.parametrize("name", ["pr_full", "xyrr_full"])
def test_brake_brings_actuated_joints_to_rest_within_the_effort_limits(name):
    spec = load_robot(name)
    limit = np.where(spec.actuated, 5.0, 0.0)  # small, so that the brake saturates
    engine = SimEngine(spec, effort_limit=limit)
    engine.reset(np.zeros(spec.n), np.linspace(1.0, 3.0, spec.n))
    engine.set_command(np.full(spec.n, 1.0))
    engine.brake(20.0)
    saturated = False
    for _ in range(8000):
        applied = engine.applied_effort
        assert np.all(np.abs(applied) <= limit)
        saturated |= bool(np.any(np.abs(applied) == limit))
        expected = np.clip(-20.0 * engine.qdot, -limit, limit)
        np.testing.assert_array_equal(applied, expected)
        engine.step()
    assert saturated
    assert np.abs(engine.qdot).max() < 1e-6
    engine.brake(None)  # released: the held command applies again
    np.testing.assert_array_equal(engine.applied_effort, np.full(spec.n, 1.0))


def test_brake_acts_only_on_actuated_joints_and_not_on_failed_ones():
    engine = SimEngine(load_robot("pr"))
    engine.reset(Q0, QD0)
    engine.brake(10.0)
    for _ in range(200):
        engine.step()
        assert engine.applied_effort[1] == 0.0
        assert engine.applied_effort[0] == pytest.approx(-10.0 * engine.qdot[0], abs=1e-12)
    engine = pr_full()
    engine.inject_fault("q2", "torque_loss")
    engine.brake(10.0)
    engine.step(100)
    assert engine.applied_effort[1] == 0.0 and engine.applied_effort[0] != 0.0


@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf"), "hard", True])
def test_bad_brake_damping_raises_naming_it(value):
    engine = pr_full()
    with pytest.raises(ValueError, match="^damping"):
        engine.brake(value)
    assert engine.brake_damping is None


# ------------------------------------------------- commands and reset checks
def test_set_command_clips_to_limits_and_zeroes_passive_joints():
    engine = SimEngine(load_robot("pr"))
    engine.set_command([250.0, 7.0])
    np.testing.assert_array_equal(engine.applied_effort, [100.0, 0.0])
    engine.set_command([-1e9, -7.0])
    np.testing.assert_array_equal(engine.data.ctrl, [-100.0])


@pytest.mark.parametrize("value", [[1.0], [1.0, 2.0, 3.0], [float("nan"), 0.0],
                                   [0.0, float("inf")], "ab"])
def test_bad_commands_raise_naming_effort_and_keep_the_held_command(value):
    engine = pr_full()
    engine.set_command([3.0, 1.0])
    with pytest.raises(ValueError, match="^effort"):
        engine.set_command(value)
    np.testing.assert_array_equal(engine.applied_effort, [3.0, 1.0])


@pytest.mark.parametrize("kwargs, field", [
    (dict(q=[0.0]), "q"),
    (dict(q=[0.0, float("nan")]), "q"),
    (dict(q=[11.0, 0.0]), "q"),          # slide beyond its 10 m range
    (dict(q=[0.0, 0.0], qdot=[1.0]), "qdot"),
    (dict(q=[0.0, 0.0], qdot=[1.0, float("inf")]), "qdot"),
    (dict(q=[0.0, 0.0], time=float("nan")), "time"),
])
def test_bad_reset_raises_naming_the_field_and_changes_nothing(kwargs, field):
    engine = pr_full()
    engine.set_command([3.0, 1.0])
    engine.step(7)
    before = (engine.q, engine.qdot, engine.time, engine.applied_effort)
    with pytest.raises(ValueError, match=f"^{field}"):
        engine.reset(**kwargs)
    after = (engine.q, engine.qdot, engine.time, engine.applied_effort)
    for a, b in zip(before, after):
        np.testing.assert_array_equal(a, b)


def test_reset_sets_state_and_clock_and_zeroes_the_command():
    engine = pr_full()
    engine.set_command([3.0, 1.0])
    engine.step(5)
    engine.reset([1.0, -0.5], [0.1, 0.2], time=4.0)
    np.testing.assert_array_equal(engine.q, [1.0, -0.5])
    np.testing.assert_array_equal(engine.qdot, [0.1, 0.2])
    assert engine.time == 4.0 and engine.step_count == 0
    np.testing.assert_array_equal(engine.applied_effort, [0.0, 0.0])
    engine.step(250)
    assert engine.time == 4.25
    with pytest.raises(ValueError, match="^n"):
        engine.step(-1)
