"""A derated actuator delivers a fraction f of what it is sent: the controller sends
output / f, so that the plant gets what the law asked, within the actuator's limit."""

import threading

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.controller.controller_core import ControllerCore
from uam_control.laws.control_law import ControlOutput
from uam_control.laws.law_request import LawRequest
from uam_control.laws.registry import make_law
from uam_control.laws.settings import LawSettings
from uam_sim.engine import SimEngine

from conftest import wait_for

pytestmark = pytest.mark.timeout(120)

DERATED_Q2 = dict(derated_joints=("q2",), delivered_fractions=(0.5,))


class FixedLaw:
    """Returns a given effort; remembers the limits it was built for."""

    def __init__(self, effort, effective=None):
        self.effort = np.array(effort, dtype=float)
        self.effective = effective

    def update(self, time, q, qdot):
        return ControlOutput(self.effort.copy(), np.zeros(1), np.zeros(2), np.zeros(2),
                             phase="test")


def core_for(effort, request, **kw):
    laws = []

    def factory(robot, effective, req, t, q, qdot):
        laws.append(FixedLaw(effort, effective))
        return laws[-1]
    core = ControllerCore(load_robot("pr_full"), 1000.0, factory, **kw)
    core.request_law(request)
    return core, laws


def test_the_law_sees_the_derated_limit():
    core, laws = core_for([0.0, 0.0], LawRequest("hold", **DERATED_Q2))
    core.on_state(0.0, np.zeros(2), np.zeros(2))
    assert laws[-1].effective.effort_limit.tolist() == [100.0, 25.0]


def test_within_the_derated_limit_the_delivered_effort_is_the_laws_output():
    output = [10.0, -20.0]
    core, _ = core_for(output, LawRequest("hold", **DERATED_Q2))
    tick = core.on_state(0.0, np.zeros(2), np.zeros(2))
    assert tick.effort.tolist() == [10.0, -40.0]              # sent
    delivered = np.array([1.0, 0.5]) * tick.effort            # what the actuators deliver
    assert delivered.tolist() == output and not tick.saturated


def test_beyond_the_derated_limit_the_output_is_clipped_there_and_sent_at_the_actuator_limit():
    core, _ = core_for([150.0, -30.0], LawRequest("hold", **DERATED_Q2))
    tick = core.on_state(0.0, np.zeros(2), np.zeros(2))
    assert tick.effort.tolist() == [100.0, -50.0]             # the actuators' own limits
    assert (np.array([1.0, 0.5]) * tick.effort).tolist() == [100.0, -25.0]
    assert tick.saturated


def test_a_request_without_derating_sends_the_output_as_it_is():
    core, _ = core_for([10.0, -20.0], LawRequest("hold"))
    assert core.on_state(0.0, np.zeros(2), np.zeros(2)).effort.tolist() == [10.0, -20.0]


def test_while_a_derated_law_is_built_in_the_background_the_running_law_is_compensated():
    release = threading.Event()
    robot = load_robot("pr_full")

    def factory(r, effective, request, t, q, qdot):
        if request.derated_joints:
            release.wait(10.0)
        return FixedLaw([0.0, 20.0], effective)
    core = ControllerCore(robot, 1000.0, factory, build_in_background=True)
    core.request_law(LawRequest("hold"))
    assert core.on_state(0.0, np.zeros(2), np.zeros(2)).effort.tolist() == [0.0, 20.0]
    core.request_law(LawRequest("hold", **DERATED_Q2))
    tick = core.on_state(0.001, np.zeros(2), np.zeros(2))
    assert core.building == "hold"
    assert tick.effort.tolist() == [0.0, 40.0]   # the new estimate of q2's actuator already
    release.set()
    assert wait_for(lambda: core.building == "", 10.0)
    assert core.on_state(0.002, np.zeros(2), np.zeros(2)).effort.tolist() == [0.0, 40.0]


def test_on_the_plant_with_q2_at_half_gain_computed_torque_gets_the_effort_it_asks_for():
    robot = load_robot("pr_full")
    engine = SimEngine(robot, physics_dt=1e-3)
    engine.reset([1.0, -0.5])
    engine.inject_fault("q2", "partial", 0.5, 0.0)

    def factory(r, effective, request, t, q, qdot):
        return make_law(r, effective, request, t, q, qdot, LawSettings(), 1e-3)
    core = ControllerCore(robot, 1000.0, factory)
    core.request_law(LawRequest("computed_torque", (0.0, 0.7), 2.0, **DERATED_Q2))
    for _ in range(300):
        tick = core.on_state(engine.time, engine.q, engine.qdot)
        engine.set_command(tick.effort)
        engine.step(1)
        asked = np.clip(tick.output.effort, -np.array([100.0, 25.0]), [100.0, 25.0])
        np.testing.assert_allclose(engine.applied_effort, asked, rtol=1e-12, atol=1e-12)
    assert np.abs(tick.output.effort[1]) > 0.1   # the motion asked something of q2
