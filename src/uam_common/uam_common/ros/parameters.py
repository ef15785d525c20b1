"""Declare a node's :class:`~uam_common.parameters.ParameterSpec` table on an rclpy node.

The node shell calls :func:`declare_parameters` once at start-up: every spec
becomes a ROS parameter with its description, unit and range in the descriptor
(so ``ros2 param describe`` shows them), the values given on the command line
or in a params file are read back, and the one pure validator checks them all.
Parameters are read at start-up only: later ``ros2 param set`` calls are
refused with a reason rather than silently ignored.
"""

from __future__ import annotations

from typing import Any, Iterable

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

from uam_common.ros.node_main import StartupError
from uam_common.parameters import ParameterError, ParameterSpec, validate_parameters


def _descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    text = spec.description
    if spec.unit:
        text += f" [{spec.unit}]"
    if spec.choices:
        text += f" (one of {', '.join(map(str, spec.choices))})"
    if spec.min is not None or spec.max is not None:
        text += f" (range [{'' if spec.min is None else spec.min}, "
        text += f"{'' if spec.max is None else spec.max}])"
    # dynamic_typing: an integer typed on the command line for a float parameter
    # (``-p physics_dt:=1``) is coerced by the validator instead of failing in rcl.
    return ParameterDescriptor(name=spec.name, description=text, dynamic_typing=True,
                               read_only=False)


def declare_parameters(node, specs: Iterable[ParameterSpec]) -> dict[str, Any]:
    """Declare, read and validate every parameter; refuse later changes.

    Returns
    -------
    dict
        ``{name: value}`` checked by :func:`validate_parameters`.

    Raises
    ------
    StartupError
        Naming the bad parameter; the node then exits 1 with that message.
    """
    specs = tuple(specs)
    given: dict[str, Any] = {}
    for spec in specs:
        default = spec.default
        if default is None:
            default = [] if spec.type.endswith("_list") else ""
        param = node.declare_parameter(spec.name, default, _descriptor(spec))
        value = param.value
        if spec.default is None and value in ("", []):
            continue  # required and not given: the validator says so
        if spec.type.endswith("_list") and value is not None:
            value = list(value)
        given[spec.name] = value
    try:
        values = validate_parameters(specs, given)
    except ParameterError as error:
        raise StartupError(node.get_name(), str(error)) from error

    def refuse(changes):
        names = ", ".join(p.name for p in changes)
        return SetParametersResult(successful=False,
                                   reason=f"{names}: parameters are read at start-up only; "
                                          "restart the node to change them")
    node.add_on_set_parameters_callback(refuse)
    return values
