"""The closed-form model of each kinematic structure the laws know (no rclpy)."""

from __future__ import annotations

from uam_common.robot_spec import RobotSpec
from uam_control.models.planar_chain import PlanarChainModel
from uam_control.models.pr_model import PRModel
from uam_control.models.rr_model import RRModel
from uam_control.models.xyrr_model import XYRRModel

#: Robot structure (``RobotSpec.structure``) -> model class with ``from_spec``.
MODEL_OF_STRUCTURE = {"pr": PRModel, "xyrr": XYRRModel, "rr": RRModel}


def closed_form_model(spec: RobotSpec):
    """``M(q)``, bias and momentum terms of ``spec``'s structure, from its numbers: the
    hand-derived model of the paper's robots and the two-link arms, the generic
    :class:`PlanarChainModel` of any other chain."""
    hand_derived = MODEL_OF_STRUCTURE.get(spec.structure)
    if hand_derived is None or (hand_derived is not RRModel and any(spec.gravity)):
        return PlanarChainModel.from_spec(spec)   # the horizontal models have no gravity
    return hand_derived.from_spec(spec)
