"""Which of uam's laws is designed for a robot, from its structural properties (no rclpy).

One table, :data:`LAW_RULES`, read top to bottom: the first rule whose ``applies`` holds
for the :class:`~uam_control.analysis.structural_properties.StructuralProperties` of the
robot as it is (after faults too) gives the laws per goal kind, or none with a reason.
The supervisor's law selection and the ``analyze_robot`` executable both read it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

__all__ = ["LawRule", "LAW_RULES", "designed_laws"]


@dataclass(frozen=True)
class LawRule:
    """A row of :data:`LAW_RULES`: a robot for which ``applies`` holds gets ``laws`` (goal
    kind -> law name) or, when ``laws`` is empty, none, with ``reason`` (a format string
    of ``p``, the :class:`StructuralProperties`)."""

    name: str
    applies: Callable[[StructuralProperties], bool]
    laws: Mapping[str, str]
    reason: str = ""


#: The laws designed for a robot as it is (after faults too): the first rule that applies
#: wins; a robot no rule applies to gets none, with the reason of its flat-output check.
LAW_RULES = (
    LawRule("all joints actuated", lambda p: p.n_passive == 0,
            {"regulate": "computed_torque", "track": "computed_torque"}),
    LawRule("integrable", lambda p: p.integrability.partly, {},
            "the passive joints' constraint is {p.integrability.summary}: the robot stays on "
            "a submanifold, no controller reaches arbitrary goals"),
    LawRule("P_a R_u horizontal", lambda p: p.structure == "pr"
            and p.actuated == (True, False) and not p.has_gravity,
            {"regulate": "iterative_steering"}),
    LawRule("R_a R_u horizontal", lambda p: p.joint_types == ("hinge",) * 2
            and p.actuated == (True, False) and not p.has_gravity,
            {"regulate": "elbow_steering"}),
    # the swing-up's conventions: gravity along +x, q = 0 hanging, (pi, 0) upright
    LawRule("Pendubot, Acrobot", lambda p: p.joint_types == ("hinge",) * 2 and p.has_gravity
            and p.n_passive == 1 and p.gravity[0] > 0.0 and p.gravity[1] == 0.0,
            {"regulate": "swingup"}),
    LawRule("R R under gravity, another direction", lambda p: p.joint_types == ("hinge",) * 2
            and p.has_gravity and p.n_passive == 1, {},
            "the swing-up is designed with gravity along +x (q = 0 hanging, (pi, 0) "
            "upright), this arm has gravity {p.gravity} m/s^2"),
    # dfl_tracking's chains: the x, y slides at the base drive n passive hinges
    LawRule("CP-hinged (XY)_a (nR)_u, n <= 3",
            lambda p: p.flat_output.cp_hinged and 1 <= p.flat_output.n <= 3
            and p.joint_types[:2] == ("slide_x", "slide_y") and sum(p.actuated) == 2,
            {"regulate": "dfl_tracking", "track": "dfl_tracking"}),
    LawRule("CP-hinged, other actuated base", lambda p: p.flat_output.cp_hinged
            and 1 <= p.flat_output.n <= 3, {},
            "{p.flat_output.description} is a flat output, but dfl_tracking is designed "
            "for an x, y slide base driving the passive hinges"),
    LawRule("CP-hinged, n > 3", lambda p: p.flat_output.cp_hinged, {},
            "a CP-hinged chain of {p.flat_output.n} passive hinges: the flat output is known, "
            "but dfl_tracking is designed for n <= 3"),
)


def designed_laws(p) -> tuple[dict, str]:
    """Goal kind -> law for the analyzed robot ``p`` (a :class:`StructuralProperties`),
    and why there is none ("" when there is one)."""
    for rule in LAW_RULES:
        if rule.applies(p):
            return dict(rule.laws), ("" if rule.laws else rule.reason.format(p=p))
    return {}, p.flat_output.description
