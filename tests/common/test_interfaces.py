"""Every uam_msgs interface round-trips through rclpy's CDR serialization."""

import math

import pytest
from rclpy.serialization import deserialize_message, serialize_message

import uam_msgs.action as actions
import uam_msgs.msg as msgs
import uam_msgs.srv as srvs

MESSAGES = [msgs.ActuatorFault, msgs.ControllerCommand, msgs.ControllerStatus,
            msgs.SupervisorState]
SERVICES = [srvs.InjectFault, srvs.ResetSim]
ACTIONS = [actions.Regulate, actions.TrackTrajectory]


def all_types():
    types = list(MESSAGES)
    for srv in SERVICES:
        types += [srv.Request, srv.Response]
    for action in ACTIONS:
        types += [action.Goal, action.Result, action.Feedback]
    return types


def filled(msg_type, seed=1):
    """An instance with a distinct non-default value in every field (recursively)."""
    msg = msg_type()
    for i, (name, kind) in enumerate(msg.get_fields_and_field_types().items()):
        value = seed + i
        if kind.startswith("sequence<double") or kind.startswith("double["):
            setattr(msg, name, [value + 0.25, -value * 1.5, math.pi])
        elif kind.startswith("sequence<string"):
            setattr(msg, name, [f"j{value}", "q2"])
        elif kind == "double":
            setattr(msg, name, value + 0.125)
        elif kind in ("uint8", "uint32", "uint64", "int32"):
            setattr(msg, name, value)
        elif kind == "boolean":
            setattr(msg, name, bool(value % 2) or True)
        elif kind == "string":
            setattr(msg, name, f"value-{value}")
        elif kind == "std_msgs/Header":
            msg.header.stamp.sec = 12
            msg.header.stamp.nanosec = 345
            msg.header.frame_id = "world"
        else:
            raise AssertionError(f"{msg_type.__name__}.{name}: add a filler for {kind}")
    return msg


@pytest.mark.parametrize("msg_type", all_types(), ids=lambda t: t.__qualname__)
def test_interface_round_trips_through_cdr_with_every_field_set(msg_type):
    original = filled(msg_type)
    data = serialize_message(original)
    copy = deserialize_message(data, msg_type)
    assert copy == original
    assert copy != msg_type() or not msg_type.get_fields_and_field_types()


def test_every_response_and_result_has_success_and_message():
    for kind in [s.Response for s in SERVICES] + [a.Result for a in ACTIONS]:
        fields = kind.get_fields_and_field_types()
        assert fields.get("success") == "boolean", kind
        assert fields.get("message") == "string", kind


def test_status_and_state_messages_are_stamped_and_name_their_joints():
    for kind in MESSAGES:
        fields = kind.get_fields_and_field_types()
        assert fields.get("header") == "std_msgs/Header", kind
    for kind in (msgs.ControllerStatus, msgs.SupervisorState):
        assert "joint_names" in kind.get_fields_and_field_types()


def test_phase_law_and_fault_kind_constants_exist():
    assert msgs.SupervisorState.PHASE_CONTRACTION == "contraction"
    assert {msgs.SupervisorState.PHASE_IDLE, msgs.SupervisorState.PHASE_ALIGNMENT,
            msgs.SupervisorState.PHASE_TRANSITION, msgs.SupervisorState.PHASE_REALIGNMENT,
            msgs.SupervisorState.PHASE_TRACKING, msgs.SupervisorState.PHASE_HOLD,
            msgs.SupervisorState.PHASE_DONE, msgs.SupervisorState.PHASE_FAULT} == {
        "idle", "alignment", "transition", "realignment", "tracking", "hold", "done", "fault"}
    assert msgs.ControllerStatus.LAW_ITERATIVE_STEERING == "iterative_steering"
    assert msgs.ActuatorFault.KIND_TORQUE_LOSS == srvs.InjectFault.Request.TORQUE_LOSS == 1
    assert msgs.ActuatorFault.KIND_STUCK == srvs.InjectFault.Request.STUCK == 3
