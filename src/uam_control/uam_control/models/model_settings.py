"""The controller's belief about the robot: scaled copies of the robot file's values."""

from __future__ import annotations

from dataclasses import dataclass

from uam_common.robot_spec import RobotSpec
from uam_common.settings import setting


@dataclass(frozen=True)
class ModelSettings:
    """``model.*``: a model mismatch studied without editing the simulated robot."""

    mass_scale: float = setting("float", 1.0, "",
                                "model masses = robot masses x this (the controller's laws, "
                                "the supervisor's fault observer)", min=0.1, max=10.0)
    inertia_scale: float = setting("float", 1.0, "",
                                   "model inertias = robot inertias x this (the controller's "
                                   "laws, the supervisor's fault observer)", min=0.1, max=10.0)

    def believed(self, robot: RobotSpec) -> RobotSpec:
        """The robot as the controller believes it to be (masses and inertias scaled)."""
        if self.mass_scale == 1.0 and self.inertia_scale == 1.0:
            return robot
        return robot.with_changes(link_mass=robot.link_mass * self.mass_scale,
                                  link_inertia=robot.link_inertia * self.inertia_scale)
