"""The closed-form model of each kinematic structure the laws know (no rclpy)."""

from __future__ import annotations

from uam_common.robot_spec import RobotSpec
from uam_control.models.pr_model import PRModel
from uam_control.models.rr_model import RRModel
from uam_control.models.xyrr_model import XYRRModel

#: Robot structure (``RobotSpec.structure``) -> model class with ``from_spec``.
MODEL_OF_STRUCTURE = {"pr": PRModel, "xyrr": XYRRModel, "rr": RRModel}


def closed_form_model(spec: RobotSpec):
    """``M(q)``, bias and momentum terms of ``spec``'s structure, from its numbers."""
    return MODEL_OF_STRUCTURE[spec.structure].from_spec(spec)
