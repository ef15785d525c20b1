"""What each actuator can still do after the isolated faults, and the robot that leaves (no rclpy).

A fault report (:class:`~uam_control.faults.fault_detection.FaultReport`) says how an
actuator failed; the supervisor keeps, per joint, one :class:`ActuatorHealth`:

=========  =======================  =============================================
state      from report kind         the joint in the effective robot
=========  =======================  =============================================
ok         (no report)              as built
lost       torque_loss, unknown     passive
derated    partial                  actuated, effort limit ``fraction * limit``
stuck      stuck                    passive, with a constant effort ``s`` on it
=========  =======================  =============================================

An ``unknown`` fault is treated as a loss: an actuator whose behaviour is not
understood is not trusted with a law. A derated actuator delivers ``fraction`` of
what it is sent, so the laws plan within ``fraction * limit`` and the controller
sends ``output / fraction`` (at most the actuator's own limit): the delivered effort
is what the law asked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from uam_common.robot_spec import RobotSpec

__all__ = ["ActuatorHealth", "OK", "health_from_report", "effective_from_health", "describe_health",
           "rest_balances"]

#: Health states.
STATES = ("ok", "lost", "derated", "stuck")

#: A re-estimate of a derated fraction or a stuck effort that differs by less than this
#: (fraction of 1, resp. of the actuator's limit) is the same fault reported again.
SAME_FAULT = 0.05


@dataclass(frozen=True)
class ActuatorHealth:
    """What one actuator can do.

    Attributes
    ----------
    state : {"ok", "lost", "derated", "stuck"}
    fraction : float
        Delivered / commanded effort, in (0, 1] (``derated``; 1 when ok, 0 when lost or
        stuck).
    stuck_effort : float
        N or N m, the constant effort a stuck actuator delivers whatever it is sent
        (NaN otherwise).
    """

    state: str
    fraction: float = 1.0
    stuck_effort: float = math.nan

    @property
    def works(self) -> bool:
        """The actuator delivers what it is sent, in part at least (ok or derated)."""
        return self.state in ("ok", "derated")

    def same_as(self, other: "ActuatorHealth", limit: float) -> bool:
        """``other`` describes the same fault (``limit``: the actuator's, N or N m)."""
        if self.state != other.state:
            return False
        if self.state == "derated":
            return abs(self.fraction - other.fraction) <= SAME_FAULT
        if self.state == "stuck":
            return abs(self.stuck_effort - other.stuck_effort) <= SAME_FAULT * limit
        return True

    def describe(self) -> str:
        """E.g. ``lost``, ``derated to 50 %``, ``stuck at -1.5``."""
        if self.state == "derated":
            return f"derated to {100.0 * self.fraction:.0f} %"
        if self.state == "stuck":
            return f"stuck at {self.stuck_effort:+.3g}"
        return self.state


OK = ActuatorHealth("ok")


def health_from_report(report) -> ActuatorHealth:
    """The health a fault report implies.

    Parameters
    ----------
    report : FaultReport or alike
        With ``kind`` ("torque_loss", "partial", "stuck", "unknown"),
        ``delivered_fraction`` (partial) and ``stuck_effort`` (stuck, N or N m).

    Raises
    ------
    ValueError
        Naming ``kind`` when it is none of those.
    """
    kind = report.kind
    if kind == "partial":
        fraction = float(report.delivered_fraction)
        # A partial loss estimated at (or beyond) nothing left is a loss; one at or
        # above 1 is no loss the controller can compensate.
        if not math.isfinite(fraction) or fraction <= 0.0:
            return ActuatorHealth("lost", 0.0)
        return ActuatorHealth("derated", min(fraction, 1.0))
    if kind == "stuck":
        return ActuatorHealth("stuck", 0.0, float(report.stuck_effort))
    if kind in ("torque_loss", "unknown"):
        return ActuatorHealth("lost", 0.0)
    raise ValueError(f"kind: unknown fault kind '{kind}'; known: torque_loss, partial, "
                     f"stuck, unknown")


def effective_from_health(robot: RobotSpec, health: Mapping[str, ActuatorHealth]) -> RobotSpec:
    """The robot as the laws must treat it.

    Lost and stuck joints are passive (effort limit 0); a derated joint stays
    actuated with limit ``fraction * limit`` (N or N m).
    """
    if not health:
        return robot
    passive = [name for name, h in health.items() if not h.works]
    effective = robot.with_passive(passive) if passive else robot
    derated = {name: h.fraction for name, h in health.items() if h.state == "derated"}
    if not derated:
        return effective
    limits = effective.effort_limit.copy()
    for name, fraction in derated.items():
        limits[robot.index(name)] *= fraction
    return effective.with_changes(effort_limit=limits)


def describe_health(health: Mapping[str, ActuatorHealth]) -> str:
    """E.g. ``q2 derated to 50 %, q3 lost`` ("" when every actuator is ok)."""
    return ", ".join(f"{name} {h.describe()}" for name, h in health.items() if h.state != "ok")


def rest_balances(robot: RobotSpec, joint_name: str, effort: float) -> bool:
    """Can a constant effort ``effort`` (N or N m) on passive joint ``joint_name`` be
    balanced with the robot at rest?

    At rest (q' = q'' = 0) the Coriolis and centrifugal terms and the viscous friction
    vanish, so the passive row of M(q) q'' + c(q, q') + g(q) + B q' = tau reads
    g_j(q) = effort: only a static force (gravity) can balance it. The robots of
    :class:`RobotSpec` move in the horizontal plane, g = 0, so only a zero effort
    balances; any other accelerates the joint whatever the actuated joints do, and no
    rest configuration (hence no regulate or track goal) exists.
    """
    robot.index(joint_name)   # (KeyError naming an unknown joint)
    # The range of g_j(q) over the configurations: {0} for a robot without gravity (a
    # robot with gravity in its plane of motion would give the range of its g_j).
    lowest = highest = 0.0
    return lowest <= float(effort) <= highest
