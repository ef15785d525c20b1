"""What every control law of the core looks like (no rclpy).

A law is an object with ``update(time, q, qdot) -> ControlOutput``, in the
spirit of ros2_controllers' ``update(time, period)``: time and state come in,
an effort for every joint goes out, and nothing else is read. Vectors are in
the robot's joint order (``RobotSpec.joint_names``) and SI units; efforts are
zero on passive joints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass
class ControlOutput:
    """One tick of a control law.

    Attributes
    ----------
    effort : ndarray, shape (n,)
        Joint efforts in N or N m, zero on passive joints, within the limits.
    acceleration : ndarray, shape (m,)
        The PFL input ``a`` (acceleration of the actuated joints, m/s^2 or
        rad/s^2) the effort realises; empty for laws that do not use PFL.
    reference_position, reference_velocity : ndarray, shape (n,)
        What the law is steering toward at this instant (NaN where a joint has
        no reference, e.g. a passive joint during alignment).
    phase : str
        The law's own phase (``"alignment"``, ``"contraction"``, ...).
    iteration : int
        Contraction iteration (steering) or 0.
    done : bool
        The law has reached its goal and is holding it.
    note : str
        Why the law did something unusual (a degenerate state, a re-plan);
        empty when nothing happened.
    """

    effort: np.ndarray
    acceleration: np.ndarray
    reference_position: np.ndarray
    reference_velocity: np.ndarray
    phase: str = ""
    iteration: int = 0
    done: bool = False
    note: str = ""
    extras: dict = field(default_factory=dict)


class ControlLaw(Protocol):
    """The interface the controller node and the offline runner call."""

    name: str

    def update(self, time: float, q: np.ndarray, qdot: np.ndarray) -> ControlOutput:
        """Compute the effort for the state measured at ``time`` (s)."""
        ...
