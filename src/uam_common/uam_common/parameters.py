"""Parameter declarations and their one validator (no rclpy).

Every node declares its parameters once, as a tuple of :class:`ParameterSpec`
(name, type, default, unit, range, description), in the spirit of
generate_parameter_library. The same pure function, :func:`validate_parameters`,
checks values coming from a ROS parameter file, from an experiment file or
from a test, so a configuration that passes the tests is one the nodes accept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import yaml

#: The Python types a parameter may have; lists are homogeneous.
SCALAR_TYPES = ("bool", "int", "float", "str")
LIST_TYPES = ("bool_list", "int_list", "float_list", "str_list")


class ParameterError(ValueError):
    """A parameter value was rejected; ``name`` is the offending parameter."""

    def __init__(self, name: str, reason: str):
        super().__init__(f"parameter '{name}': {reason}")
        self.name = name
        self.reason = reason


@dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter.

    Parameters
    ----------
    name : str
        Dotted ROS parameter name, e.g. ``"robot.effort_limit"``.
    type : str
        One of ``bool, int, float, str`` or ``bool_list, int_list, float_list,
        str_list``.
    default : Any
        Value used when the parameter is not given. ``None`` makes it required.
    unit : str
        SI unit of the value (``""`` when dimensionless).
    description : str
        What the parameter does, for ``ros2 param describe`` and the README.
    min, max : float, optional
        Inclusive bounds on a number or on every element of a number list.
    choices : tuple, optional
        Allowed values of a ``str`` parameter (or of every element of a list).
    length : int or str, optional
        Required list length, or the name of another list parameter whose
        length this one must match.
    finite : bool
        Reject NaN and +-inf (default True for floats).
    """

    name: str
    type: str
    default: Any
    unit: str = ""
    description: str = ""
    min: float | None = None
    max: float | None = None
    choices: tuple = ()
    length: int | str | None = None
    finite: bool = True
    exclusive_min: bool = False

    def __post_init__(self) -> None:
        if self.type not in SCALAR_TYPES + LIST_TYPES:
            raise ValueError(f"spec '{self.name}': unknown type {self.type!r}")


def _coerce_scalar(name: str, kind: str, value: Any) -> Any:
    if kind == "bool":
        if isinstance(value, bool):
            return value
        raise ParameterError(name, f"expected a bool, got {value!r}")
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(name, f"expected an integer, got {value!r}")
        return int(value)
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(name, f"expected a number, got {value!r}")
        return float(value)
    if kind == "str":
        if not isinstance(value, str):
            raise ParameterError(name, f"expected a string, got {value!r}")
        return value
    raise AssertionError(kind)


def _check_number(spec: ParameterSpec, value: float, where: str) -> None:
    if isinstance(value, float) and spec.finite and not math.isfinite(value):
        raise ParameterError(spec.name, f"{where}must be finite, got {value!r}")
    if spec.min is not None:
        if spec.exclusive_min and not value > spec.min:
            raise ParameterError(spec.name, f"{where}must be > {spec.min}, got {value!r}")
        if not spec.exclusive_min and value < spec.min:
            raise ParameterError(spec.name, f"{where}must be >= {spec.min}, got {value!r}")
    if spec.max is not None and value > spec.max:
        raise ParameterError(spec.name, f"{where}must be <= {spec.max}, got {value!r}")


def _check_value(spec: ParameterSpec, value: Any) -> Any:
    if spec.type in SCALAR_TYPES:
        out = _coerce_scalar(spec.name, spec.type, value)
        if spec.type in ("int", "float"):
            _check_number(spec, out, "")
        if spec.choices and out not in spec.choices:
            raise ParameterError(spec.name, f"must be one of {list(spec.choices)}, got {out!r}")
        return out
    kind = spec.type[: -len("_list")]
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ParameterError(spec.name, f"expected a list of {kind}, got {value!r}")
    out = []
    for i, element in enumerate(value):
        item = _coerce_scalar(f"{spec.name}[{i}]", kind, element)
        if kind in ("int", "float"):
            _check_number(spec, item, f"element {i} ")
        if spec.choices and item not in spec.choices:
            raise ParameterError(
                spec.name, f"element {i} must be one of {list(spec.choices)}, got {item!r}")
        out.append(item)
    if isinstance(spec.length, int) and len(out) != spec.length:
        raise ParameterError(spec.name, f"expected {spec.length} elements, got {len(out)}")
    return out


def validate_parameters(specs: Iterable[ParameterSpec], values: Mapping[str, Any],
                        allow_unknown: bool = False) -> dict[str, Any]:
    """Check and complete a flat parameter dictionary.

    Parameters
    ----------
    specs : iterable of ParameterSpec
        The declarations of one node.
    values : mapping
        Flat ``{dotted_name: value}`` as given by the user; missing names take
        their default.
    allow_unknown : bool
        Keep names without a declaration instead of rejecting them.

    Returns
    -------
    dict
        Every declared name with its checked value (floats as ``float``).

    Raises
    ------
    ParameterError
        Naming the first parameter that is unknown, missing, of the wrong type,
        out of range, or of the wrong length. Nothing is partially applied.
    """
    specs = tuple(specs)
    by_name = {s.name: s for s in specs}
    for name in values:
        if name not in by_name and not allow_unknown:
            raise ParameterError(name, "unknown parameter")
    out: dict[str, Any] = {}
    for spec in specs:
        if spec.name in values:
            out[spec.name] = _check_value(spec, values[spec.name])
        elif spec.default is None:
            raise ParameterError(spec.name, "is required")
        else:
            out[spec.name] = _check_value(spec, spec.default)
    for spec in specs:
        if isinstance(spec.length, str):
            other = out.get(spec.length)
            if other is None:
                raise ValueError(f"spec '{spec.name}': length refers to unknown '{spec.length}'")
            if len(out[spec.name]) != len(other):
                raise ParameterError(
                    spec.name,
                    f"expected {len(other)} elements (one per entry of '{spec.length}'),"
                    f" got {len(out[spec.name])}")
    if allow_unknown:
        for name, value in values.items():
            out.setdefault(name, value)
    return out


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Turn nested YAML mappings into ROS-style dotted names."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            flat.update(flatten(value, name))
        else:
            flat[name] = value
    return flat


def load_ros_parameters_file(path: str, node_name: str = "/**") -> dict[str, Any]:
    """Read the ``ros__parameters`` block of one node from a ROS 2 params file.

    Parameters
    ----------
    path : str
        A YAML file in the format ``--ros-args --params-file`` reads.
    node_name : str
        The top-level key to read; ``"/**"`` (the wildcard) by default.

    Returns
    -------
    dict
        Flat ``{dotted_name: value}``.
    """
    with open(path, encoding="utf-8") as stream:
        document = yaml.safe_load(stream) or {}
    if node_name not in document:
        raise ParameterError(node_name, f"no such node section in {path}")
    block = document[node_name]
    if not isinstance(block, Mapping) or "ros__parameters" not in block:
        raise ParameterError(node_name, f"section has no ros__parameters in {path}")
    return flatten(block["ros__parameters"])


def defaults(specs: Iterable[ParameterSpec]) -> dict[str, Any]:
    """The default value of every declared parameter."""
    return {s.name: s.default for s in specs}


@dataclass
class ParameterTable:
    """A named group of specs, for documentation (``--help`` and README)."""

    title: str
    specs: tuple[ParameterSpec, ...] = field(default_factory=tuple)

    def markdown(self) -> str:
        rows = ["| name | type | default | unit | range | description |",
                "|---|---|---|---|---|---|"]
        for s in self.specs:
            rng = ""
            if s.choices:
                rng = " / ".join(map(str, s.choices))
            elif s.min is not None or s.max is not None:
                lo = "" if s.min is None else f"{s.min}"
                hi = "" if s.max is None else f"{s.max}"
                rng = f"[{lo}, {hi}]"
            rows.append(f"| `{s.name}` | {s.type} | {s.default!r} | {s.unit} | {rng} |"
                        f" {s.description} |")
        return f"### {self.title}\n" + "\n".join(rows)
