"""The controller's tick logic: one command per state, fixed rate, safe outputs, switching."""

import math

import numpy as np
import pytest

from uam_control.laws.control_law import ControlOutput
from uam_control.controller.controller_core import ControllerCore
from uam_control.laws.registry import make_law
from uam_control.laws.settings import LawSettings
from uam_control.laws.law_request import LawError, LawRequest
from uam_sim.engine import SimEngine
from uam_common.robot_spec import load_robot

from conftest import wait_for

SETTINGS = LawSettings()


def factory(period=1e-3):
    def build(robot, effective, request, t, q, qdot):
        return make_law(robot, effective, request, t, q, qdot, SETTINGS, period)
    return build


class CountingLaw:
    """A law that counts its evaluations and returns a given effort."""

    name = "counting"

    def __init__(self, effort):
        self.calls = 0
        self.effort = effort

    def update(self, time, q, qdot):
        self.calls += 1
        return ControlOutput(np.array(self.effort, dtype=float), np.zeros(1),
                             np.zeros(2), np.zeros(2), phase="test")


def core_with(law, rate=1000.0, robot="pr"):
    spec = load_robot(robot)
    core = ControllerCore(spec, rate, lambda *args: law)
    core.request_law(LawRequest("idle"))
    return core


def test_every_state_gets_a_command_and_the_law_runs_at_its_own_rate():
    law = CountingLaw([1.0, 0.0])
    core = core_with(law, rate=250.0)  # every 4th state of a 1 kHz stream
    ticks = [core.on_state(k * 1e-3, np.zeros(2), np.zeros(2)) for k in range(40)]
    assert len(ticks) == 40 and all(t.effort.shape == (2,) for t in ticks)
    assert law.calls == 10
    assert [t.evaluated for t in ticks[:8]] == [True, False, False, False] * 2
    assert core.missed_deadlines == 0


def test_a_repeated_state_gets_the_same_command_without_running_the_law_again():
    law = CountingLaw([2.0, 0.0])
    core = core_with(law)
    first = core.on_state(0.5, np.zeros(2), np.zeros(2))
    again = core.on_state(0.5, np.zeros(2), np.zeros(2))
    assert again is first and law.calls == 1


def test_skipped_ticks_are_counted_as_missed_deadlines():
    law = CountingLaw([0.0, 0.0])
    core = core_with(law)
    core.on_state(0.000, np.zeros(2), np.zeros(2))
    core.on_state(0.001, np.zeros(2), np.zeros(2))
    core.on_state(0.005, np.zeros(2), np.zeros(2))  # ticks at 2, 3, 4 ms went by
    assert core.missed_deadlines == 3


@pytest.mark.parametrize("bad", [[math.nan, 0.0], [math.inf, 0.0], [1.0, 2.0, 3.0]])
def test_a_law_that_returns_a_bad_effort_is_replaced_by_the_brake(bad):
    core = core_with(CountingLaw(bad))
    tick = core.on_state(0.0, np.zeros(2), np.array([0.5, 0.0]))
    assert np.all(np.isfinite(tick.effort))
    assert tick.effort[0] == pytest.approx(-SETTINGS.brake.damping * 0.5) or \
        abs(tick.effort[0]) <= load_robot("pr").effort_limit[0]
    assert tick.effort[1] == 0.0
    assert "braking" in tick.output.note


def test_efforts_are_clipped_to_the_limits_of_the_robot_as_the_law_treats_it():
    core = core_with(CountingLaw([1e6, 7.0]), robot="pr_full")
    tick = core.on_state(0.0, np.zeros(2), np.zeros(2))
    assert tick.effort.tolist() == [100.0, 7.0] and tick.saturated
    # After a fault on q2 the same law output loses its q2 part.
    core.request_law(LawRequest("idle", passive_joints=("q2",)))
    core.law = None
    core.factory = lambda *args: CountingLaw([1e6, 7.0])
    tick = core.on_state(0.001, np.zeros(2), np.zeros(2))
    assert tick.effort.tolist() == [100.0, 0.0]


def test_a_request_that_does_not_fit_the_robot_is_refused_and_changes_nothing():
    core = ControllerCore(load_robot("pr"), 1000.0, factory())
    with pytest.raises(LawError) as error:
        core.request_law(LawRequest("computed_torque", (0.0, 0.0)))
    assert error.value.field == "law"
    with pytest.raises(LawError) as error:
        core.request_law(LawRequest("iterative_steering", (0.0,)))
    assert error.value.field == "goal_position"
    with pytest.raises(LawError):
        core.request_law(LawRequest("dfl_tracking", (0.0, 0.0)))
    assert core.law_name == "idle"


def test_computed_torque_through_the_core_brings_pr_full_to_its_set_point_in_mujoco():
    robot = load_robot("pr_full")
    core = ControllerCore(robot, 1000.0, factory())
    core.request_law(LawRequest("computed_torque", (0.0, math.pi / 4), duration=2.0))
    sim = SimEngine(robot)
    sim.reset([1.0, -math.pi / 4])
    for _ in range(3500):
        tick = core.on_state(sim.time, sim.q, sim.qdot)
        assert np.all(np.abs(tick.effort) <= robot.effort_limit)
        sim.set_command(tick.effort)
        sim.step()
    assert np.max(np.abs(sim.q - [0.0, math.pi / 4])) < 1e-4
    assert np.max(np.abs(sim.qdot)) < 1e-4
    assert tick.output.done


def test_hold_keeps_the_actuated_joint_where_it_was_when_the_law_started():
    robot = load_robot("pr")
    core = ControllerCore(robot, 1000.0, factory())
    sim = SimEngine(robot)
    sim.reset([0.3, 1.0], [0.5, 0.0])
    core.request_law(LawRequest("hold"))
    for _ in range(3000):
        sim.set_command(core.on_state(sim.time, sim.q, sim.qdot).effort)
        sim.step()
    assert abs(sim.q[0] - 0.3) < 1e-3 and abs(sim.qdot[0]) < 1e-3


def test_in_the_background_a_slow_build_does_not_hold_up_the_answers():
    import threading
    import time

    spec = load_robot("pr_full")
    release = threading.Event()
    old, new = CountingLaw([3.0, 4.0]), CountingLaw([5.0, 6.0])

    def slow_factory(robot, effective, request, t, q, qdot):
        if request.law == "idle":    # what runs until the first law is built
            return CountingLaw([0.0, 0.0])
        if request.law == "hold":
            return old
        release.wait(10.0)  # a plan search that takes as long as the test wants
        return new

    core = ControllerCore(spec, 1000.0, slow_factory, build_in_background=True)
    core.request_law(LawRequest("hold"))
    ticks = [core.on_state(k * 1e-3, np.zeros(2), np.zeros(2)) for k in range(5)]
    # even the first law is built in the background
    assert wait_for(lambda: not core.building, timeout=10)
    # q2's actuator failed: the new law is for the P_a R_u robot.
    core.request_law(LawRequest("brake", passive_joints=("q2",)))
    started = time.perf_counter()
    ticks = [core.on_state(k * 1e-3, np.zeros(2), np.zeros(2)) for k in range(5, 50)]
    assert time.perf_counter() - started < 1.0  # answered while the build waits
    assert core.building == "brake" and core.law is old
    # The running law answers within the new robot's limits: nothing on the failed joint.
    assert all(t.effort[1] == 0.0 and t.effort[0] == 3.0 for t in ticks)
    release.set()
    assert wait_for(lambda: not core.building, timeout=10)
    tick = core.on_state(0.050, np.zeros(2), np.zeros(2))
    assert core.law is new and core.law_name == "brake"
    assert list(tick.effort) == [5.0, 0.0]
    assert "built in the background" in core.last_note


def test_in_the_background_a_refused_build_leaves_the_running_law():
    spec = load_robot("pr")
    old = CountingLaw([1.0, 0.0])

    def failing(robot, effective, request, t, q, qdot):
        if request.law == "idle":
            return CountingLaw([0.0, 0.0])
        if request.law == "hold":
            return old
        raise ValueError("goal_position: unreachable")

    core = ControllerCore(spec, 1000.0, failing, build_in_background=True)
    core.request_law(LawRequest("hold"))
    core.on_state(0.0, np.zeros(2), np.zeros(2))
    assert wait_for(lambda: not core.building, timeout=10)
    core.request_law(LawRequest("brake"))
    core.on_state(0.001, np.zeros(2), np.zeros(2))
    assert wait_for(lambda: not core.building, timeout=10)
    tick = core.on_state(0.002, np.zeros(2), np.zeros(2))
    assert core.law is old and list(tick.effort) == [1.0, 0.0]
    assert "refused" in core.last_note and "unreachable" in core.last_note


class FixedCalibration:
    """A calibration that has found a common factor from ``rows_at`` s of states on."""

    def __init__(self, factor, rows_at):
        from uam_control.estimation.model_calibration import CalibrationSettings
        self.settings = CalibrationSettings()
        self.factor, self.rows_at, self.t, self.discarded = factor, rows_at, 0.0, []

    def update(self, t, q, qdot, effort, known):
        self.t = t

    @property
    def rows(self):   # one more row every state from rows_at on
        return int(round(1000 * self.t)) if self.t >= self.rows_at else 0

    def estimate(self):
        from uam_control.estimation.model_calibration import ScaleEstimate
        if self.rows == 0:
            return None
        return ScaleEstimate(self.factor, self.factor, 1e-6, 1e-6, 100, True, True)

    def calibrated(self, robot):
        return robot.with_changes(link_mass=robot.link_mass * self.factor,
                                  link_inertia=robot.link_inertia * self.factor)

    def discard_recent(self, joints):
        self.discarded.append(list(joints))


def test_a_running_law_gets_its_efforts_scaled_by_the_calibrated_factor_and_a_new_one_its_model():
    built = []
    law = CountingLaw([10.0, 0.0])

    def build(robot, effective, request, t, q, qdot):
        built.append(float(robot.link_mass[0]))
        return law
    spec = load_robot("pr_full")
    calibration = FixedCalibration(1.2, rows_at=0.05)
    core = ControllerCore(spec, 1000.0, build, calibration=calibration)
    core.request_law(LawRequest("hold"))
    efforts = [core.on_state(k * 1e-3, np.zeros(2), np.zeros(2)).effort[0] for k in range(100)]
    assert efforts[10] == pytest.approx(10.0) and efforts[-1] == pytest.approx(12.0)
    assert built == [pytest.approx(spec.link_mass[0])]
    core.request_law(LawRequest("hold", sequence=2))
    assert core.on_state(0.2, np.zeros(2), np.zeros(2)).effort[0] == pytest.approx(10.0)
    assert built[-1] == pytest.approx(1.2 * spec.link_mass[0])    # built with the estimate
    # a request that fails q2 drops that joint's recent rows
    core.request_law(LawRequest("hold", passive_joints=("q2",), sequence=3))
    assert calibration.discarded == [[1]]


def test_a_dfl_law_is_re_planned_once_when_the_calibration_moves_and_not_again_if_refused():
    calls = []
    law = CountingLaw([1.0, 1.0, 0.0, 0.0])

    class Tracking(CountingLaw):
        def update(self, time, q, qdot):
            out = super().update(time, q, qdot)
            out.phase = "tracking"
            return out

    tracking = Tracking([1.0, 1.0, 0.0, 0.0])

    def build(robot, effective, request, t, q, qdot):
        calls.append((t, float(robot.link_mass[0])))
        if len(calls) > 1:
            raise LawError("duration", "no plan from this state")
        return tracking
    spec = load_robot("xyrr")
    calibration = FixedCalibration(0.9, rows_at=0.05)
    core = ControllerCore(spec, 1000.0, build, calibration=calibration)
    core.request_law(LawRequest("dfl_tracking", goal=(1.0, 2.0, 0.0, 0.7), duration=10.0))
    for k in range(200):
        core.on_state(k * 1e-3, np.array([1.0, 1.0, 0.0, 0.4]), np.zeros(4))
    assert [round(t, 3) for t, _ in calls] == [0.0, 0.051]   # re-planned once, refused
    assert calls[1][1] == pytest.approx(0.9 * spec.link_mass[0])
    assert core.law is tracking and "refused" in core.last_note
    assert law.calls == 0
    # the effort of the running law is left as it is (DFL is re-planned, not scaled)
    assert core.effort_scale == 1.0
