"""Settings declared once as dataclass fields give both the ROS specs and the typed object."""

from dataclasses import FrozenInstanceError, dataclass

import pytest

from uam_common.parameters import ParameterError, validate_parameters
from uam_common.settings import parameter_specs, per_joint_map, setting, settings_from


@dataclass(frozen=True)
class ExampleSettings:
    kp: float = setting("float", 36.0, "1/s^2", "stiffness", min=0.0, exclusive_min=True)
    adapt: bool = setting("bool", True, "", "adapt online")
    start: tuple = setting("float_list", [0.4, 0.0], "m/s^2", "start", length=2)
    mode: str = setting("str", "zoh", "", "input", choices=("zoh", "sampled"))


def test_specs_carry_the_declared_name_type_default_unit_and_range():
    kp, adapt, start, mode = parameter_specs(ExampleSettings, "example.")
    assert (kp.name, kp.type, kp.default, kp.unit, kp.min) == ("example.kp", "float", 36.0,
                                                             "1/s^2", 0.0)
    assert adapt.default is True and start.default == [0.4, 0.0] and mode.choices == (
        "zoh", "sampled")


def test_defaults_of_the_object_and_of_the_specs_are_the_same_values():
    defaults = settings_from(ExampleSettings, {}, "example.")
    assert defaults == ExampleSettings()
    specs = validate_parameters(parameter_specs(ExampleSettings, "example."), {})
    assert settings_from(ExampleSettings, specs, "example.") == defaults


def test_values_are_validated_and_the_object_is_frozen_with_tuples_for_lists():
    s = settings_from(ExampleSettings, {"example.kp": 4, "example.start": [1.0, 2.0],
                                        "other.kp": "ignored"}, "example.")
    assert s.kp == 4.0 and isinstance(s.kp, float) and s.start == (1.0, 2.0)
    with pytest.raises(FrozenInstanceError):
        s.kp = 1.0


@pytest.mark.parametrize("name,value", [("example.kp", 0.0), ("example.kp", float("nan")),
                                        ("example.start", [1.0]), ("example.mode", "cubic"),
                                        ("example.adapt", 1)])
def test_a_bad_value_raises_naming_the_parameter(name, value):
    with pytest.raises(ParameterError) as error:
        settings_from(ExampleSettings, {name: value}, "example.")
    assert error.value.name == name


def test_a_field_not_declared_with_setting_is_refused():
    @dataclass(frozen=True)
    class Undeclared:
        kp: float = 1.0
    with pytest.raises(TypeError, match="kp"):
        parameter_specs(Undeclared)


def test_per_joint_map_is_keyed_by_joint_name_and_read_only():
    gains = per_joint_map(("q1", "q2"), [40.0, 60.0])
    assert gains["q2"] == 60.0
    with pytest.raises(TypeError):
        gains["q1"] = 0.0
    with pytest.raises(ValueError, match="one per joint"):
        per_joint_map(("q1", "q2"), [1.0])
