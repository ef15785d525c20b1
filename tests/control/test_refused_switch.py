"""A law that cannot be built for the robot as it now is: the controller holds that robot and
the supervisor ends the goal saying so (no law for a robot that no longer exists stays in
force)."""

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from uam_common.robot_spec import load_robot
from uam_control.controller.controller_core import ControllerCore
from uam_control.laws.law_request import LawError, LawRequest
from uam_control.laws.registry import make_law
from uam_control.laws.settings import LawSettings
from uam_control.supervisor.phase_machine import Goal, Phase, PhaseMachine

pytestmark = pytest.mark.timeout(60)

ROBOT = load_robot("xyrr_full")
GOAL = (2.0, 2.0, 1.0, 0.5)


def factory_refusing(law_name):
    """The registry's builders, except that ``law_name`` cannot be planned."""
    def build(robot, effective, request, t, q, qdot):
        if request.law == law_name:
            raise LawError("xi_search", "no regular plan from this state")
        return make_law(robot, effective, request, t, q, qdot, LawSettings(), 1e-3)
    return build


@pytest.mark.parametrize("background", [False, True])
def test_a_request_for_a_changed_robot_that_cannot_be_built_holds_that_robot(background):
    core = ControllerCore(ROBOT, 1000.0, factory_refusing("dfl_tracking"),
                          build_in_background=background)
    q, v = np.array([1.0, 1.0, 0.0, 0.4]), np.array([0.3, -0.2, 1.0, -0.5])
    clock = iter(range(1, 100000))

    def until(law):
        for _ in range(2000):     # (a background build takes a few states)
            tick = core.on_state(next(clock) * 1e-3, q, v)
            if core.law_name == law:
                return tick
            time.sleep(1e-3)
        raise AssertionError(f"law {core.law_name}, not {law}: {core.last_note}")

    core.request_law(LawRequest("computed_torque", GOAL, sequence=1))
    until("computed_torque")
    core.request_law(LawRequest("dfl_tracking", GOAL, 10.0, passive_joints=("q3", "q4"),
                                sequence=2))
    tick = until("hold")
    assert core.request.sequence == 2
    assert list(core.effective.actuated) == [True, True, False, False]
    assert np.all(tick.effort[2:] == 0.0)               # nothing on the lost joints
    assert "refused" in core.fallback_note and "holding" in core.fallback_note


def test_a_refused_new_request_for_the_same_robot_is_answered_with_a_hold_of_its_own():
    # The supervisor learns of it (its command answered with a hold under its sequence)
    # and ends the goal; before, the law in force went on and the goal waited for its
    # timeout (a second refused goal in a row was never answered).
    core = ControllerCore(ROBOT, 1000.0, factory_refusing("computed_torque"))
    q, v = np.array([1.0, 1.0, 0.0, 0.4]), np.zeros(4)
    core.request_law(LawRequest("hold", sequence=1))
    core.on_state(0.0, q, v)
    for sequence in (2, 3):
        core.request_law(LawRequest("computed_torque", GOAL, sequence=sequence))
        core.on_state(sequence * 1e-3, q, v)
        assert core.law_name == "hold" and core.request.sequence == sequence
        assert "refused" in core.fallback_note and "holding" in core.fallback_note


def test_a_refused_rebuild_of_the_law_in_force_leaves_it_running():
    # (a re-plan after the calibration moved is a rebuild under the same sequence)
    calls = []

    def build(robot, effective, request, t, q, qdot):
        calls.append(request.sequence)
        if len(calls) > 1:
            raise LawError("xi_search", "no regular plan from this state")
        return make_law(robot, effective, request, t, q, qdot, LawSettings(), 1e-3)
    core = ControllerCore(ROBOT, 1000.0, build)
    q, v = np.array([1.0, 1.0, 0.0, 0.4]), np.zeros(4)
    request = LawRequest("computed_torque", GOAL, sequence=4)
    core.request_law(request)
    core.on_state(0.0, q, v)
    core._refused(request, LawError("xi_search", "no plan"), 1e-3, (q, v))
    assert core.law_name == "computed_torque" and core.request.sequence == 4
    assert core.fallback_note == "" and "refused" in core.last_note


def test_the_supervisor_ends_the_goal_when_its_law_is_answered_with_a_hold():
    m = PhaseMachine(ROBOT)
    m.start_goal(Goal("regulate", GOAL, 1e-3, 1e-3, 100.0, 0.0), 0.0)
    report = SimpleNamespace(joint_name="q3", kind="torque_loss", delivered_fraction=math.nan,
                             stuck_effort=math.nan)
    m.on_fault([report], 1.0)
    assert m.active_law == "dfl_tracking"
    # Statuses of the previous law, or of an older command, change nothing.
    assert m.on_controller_status("computed_torque", "regulation", 0, False, 1.001,
                                  m.sequence - 1) == []
    actions = m.on_controller_status("hold", "hold", 0, False, 1.2, m.sequence,
                                     "request dfl_tracking (#2) refused: no plan")
    (finish,) = [a for a in actions if a.kind == "finish"]
    assert not finish.success and "could not run dfl_tracking" in finish.message
    assert "no plan" in finish.message and m.goal is None and m.phase == Phase.FAULT
