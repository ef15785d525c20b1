"""Typed, frozen settings whose fields are the parameter declarations (no rclpy).

A family of parameters (``steering.*``, ``fault_detection.*``...) is declared once, as
the fields of a frozen dataclass: each field carries its :class:`ParameterSpec` (type,
default, unit, range, description). From that one declaration come

* the specs a node declares to ROS (:func:`parameter_specs`, names ``prefix + field``),
* the typed object the code reads (:func:`settings_from`, after
  :func:`~uam_common.parameters.validate_parameters`; lists become tuples).

Example
-------
>>> @dataclass(frozen=True)
... class HoldSettings:
...     kp: float = setting("float", 100.0, "1/s^2", "PD stiffness", min=0.0)
>>> parameter_specs(HoldSettings, "hold.")[0].name
'hold.kp'
>>> settings_from(HoldSettings, {"hold.kp": 50.0}, "hold.").kp
50.0
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType
from typing import Any, Mapping, Sequence, TypeVar

from uam_common.parameters import ParameterSpec, validate_parameters

__all__ = ["setting", "parameter_specs", "settings_from", "per_joint_map"]

T = TypeVar("T")
_SPEC = "uam_parameter"


def setting(type: str, default: Any, unit: str = "", description: str = "",
            **checks: Any) -> Any:
    """A dataclass field declared as a parameter (``checks``: ParameterSpec's ranges).

    List defaults are stored as tuples, so that the frozen object holds no mutable value.
    """
    field_default = tuple(default) if isinstance(default, list) else default
    spec_default = list(default) if isinstance(default, tuple) else default
    return dataclasses.field(
        default=field_default,
        metadata={_SPEC: dict(type=type, default=spec_default, unit=unit,
                              description=description, **checks)})


def parameter_specs(settings_class: type, prefix: str = "") -> tuple[ParameterSpec, ...]:
    """One ParameterSpec per field of ``settings_class``, named ``prefix + field``."""
    specs = []
    for f in dataclasses.fields(settings_class):
        declared = f.metadata.get(_SPEC)
        if declared is None:
            raise TypeError(f"{settings_class.__name__}.{f.name} is not declared with setting()")
        length = declared.get("length")
        if isinstance(length, str) and not length.startswith(prefix):
            declared = dict(declared, length=prefix + length)
        specs.append(ParameterSpec(prefix + f.name, **declared))
    return tuple(specs)


def settings_from(settings_class: type[T], values: Mapping[str, Any], prefix: str = "",
                  validate: bool = True) -> T:
    """The frozen ``settings_class`` of the ``prefix.*`` entries of ``values``.

    Parameters
    ----------
    values : mapping
        Flat ``{dotted_name: value}``; names outside ``prefix`` are ignored, missing ones
        take their declared default.
    validate : bool
        Check the values against the declarations first (raises ParameterError naming
        the field); ``False`` for values a node has already validated.
    """
    specs = parameter_specs(settings_class, prefix)
    own = {s.name: values[s.name] for s in specs if s.name in values}
    checked = validate_parameters(specs, own) if validate else own
    kwargs = {}
    for f, spec in zip(dataclasses.fields(settings_class), specs):
        value = checked.get(spec.name, spec.default)
        kwargs[f.name] = tuple(value) if isinstance(value, list) else value
    return settings_class(**kwargs)


def per_joint_map(joint_names: Sequence[str], values: Sequence[Any]) -> Mapping[str, Any]:
    """A read-only ``{joint name: value}`` of a per-joint list in robot order."""
    if len(joint_names) != len(values):
        raise ValueError(f"expected {len(joint_names)} values (one per joint), "
                         f"got {len(values)}")
    return MappingProxyType(dict(zip(joint_names, values)))
