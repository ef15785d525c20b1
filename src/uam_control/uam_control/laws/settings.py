"""Every law's settings in one frozen object, and the parameters they come from."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from uam_common.parameters import ParameterSpec
from uam_common.settings import parameter_specs, settings_from
from uam_control.laws.computed_torque.settings import ComputedTorqueSettings
from uam_control.laws.dfl.settings import DflSettings
from uam_control.laws.gravity.settings import SwingUpSettings
from uam_control.laws.safe.settings import BrakeSettings, HoldSettings
from uam_control.laws.steering.elbow.settings import ElbowSteeringSettings
from uam_control.laws.steering.settings import SteeringSettings
from uam_control.models.model_settings import ModelSettings

#: Parameter prefix -> settings class of one family.
FAMILIES = {"model.": ModelSettings, "hold.": HoldSettings, "brake.": BrakeSettings,
            "computed_torque.": ComputedTorqueSettings, "steering.": SteeringSettings,
            "elbow_steering.": ElbowSteeringSettings, "dfl.": DflSettings,
            "swingup.": SwingUpSettings}


@dataclass(frozen=True)
class LawSettings:
    """The settings every law is built from, one attribute per family."""

    model: ModelSettings = field(default_factory=ModelSettings)
    hold: HoldSettings = field(default_factory=HoldSettings)
    brake: BrakeSettings = field(default_factory=BrakeSettings)
    computed_torque: ComputedTorqueSettings = field(default_factory=ComputedTorqueSettings)
    steering: SteeringSettings = field(default_factory=SteeringSettings)
    elbow_steering: ElbowSteeringSettings = field(default_factory=ElbowSteeringSettings)
    dfl: DflSettings = field(default_factory=DflSettings)
    swingup: SwingUpSettings = field(default_factory=SwingUpSettings)


LAW_PARAMETERS: tuple[ParameterSpec, ...] = tuple(
    spec for prefix, cls in FAMILIES.items() for spec in parameter_specs(cls, prefix))


def law_settings_from(values: Mapping[str, Any], validate: bool = True) -> LawSettings:
    """The LawSettings of flat controller parameters (other names are ignored)."""
    return LawSettings(**{prefix.rstrip("."): settings_from(cls, values, prefix, validate)
                          for prefix, cls in FAMILIES.items()})
