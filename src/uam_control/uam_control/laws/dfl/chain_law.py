"""The dfl_tracking law of the (XY)_a (nR)_u CP-hinged chains, built from a request (no rclpy).

The paper's own XYRR robot in the horizontal plane keeps its hand-derived pipeline
(:mod:`.tracking_law`: eqs. (12)-(15), ERRATA 6-8, plans from moving states, escapes from
the singularity). Every other chain of the family (n = 1, 2, 3 passive links, with or
without gravity: ``xyr``, ``xyr_vertical``, ``xyrr_vertical``, ``xyrrr``,
``xyrrr_vertical``, and the fully actuated arms after their revolute actuators fail) runs
the one implementation parameterised by n: :class:`.chain_flatness.ChainFlatness`,
:func:`.chain_plan.plan_rest_to_rest`, :class:`.chain_tracking.ChainDFLTracking`.

A start at rest (``REST_SPEED``) gets a rest-to-rest plan; under gravity its links must hang
or stand to ``START_REST_TOLERANCE`` (a held robot is never exactly vertical: it is snapped,
and the feedback takes up the difference). A moving start (a switch after a fault) gets a
plan from the measured state (:func:`.chain_plan.plan_from_state`), stretched up to 4x.
"""

from __future__ import annotations

import numpy as np

from uam_common.robot_spec import RobotSpec

from .chain_flatness import ChainFlatness
from .chain_plan import ChainPlanError, ChainRestPlan, plan_from_state, plan_rest_to_rest
from .chain_tracking import ChainDFLTracking

__all__ = ["is_paper_xyrr", "chain_plan", "build_chain_dfl", "PlanView",
           "START_REST_TOLERANCE", "REST_SPEED"]

#: rad: how far from the vertical a link of a start at rest under gravity may be.
START_REST_TOLERANCE = 1e-3
#: m/s, rad/s: joint speeds up to which the start counts as at rest.
REST_SPEED = 1e-3
#: From a moving state, motion times tried after the requested one (multiples of it).
MOVING_START_STRETCH = (2.0, 4.0)


def is_paper_xyrr(spec: RobotSpec) -> bool:
    """The (XY)_a(RR)_u robot of Sect. VI-A in the horizontal plane (its own pipeline)."""
    return spec.structure == "xyrr" and not np.any(spec.gravity)


class PlanView:
    """A :class:`.ChainRestPlan` as the controller node publishes plans: ``duration``,
    ``state(t) -> (q, qdot)`` (n + 2 each) and ``effort(t)`` (n + 2, zero on the hinges)."""

    def __init__(self, plan: ChainRestPlan):
        self._plan = plan
        self.duration = float(plan.duration)

    def state(self, t):
        s = self._plan.state(float(t))
        return np.asarray(s.q, dtype=float), np.asarray(s.qdot, dtype=float)

    def effort(self, t) -> np.ndarray:
        s = self._plan.state(float(t))
        out = np.zeros(self._plan.flatness.n + 2)
        out[:2] = s.force
        return out


def chain_plan(spec: RobotSpec, q, qdot, goal, duration: float) -> ChainRestPlan:
    """The rest-to-rest plan of ``spec`` (as the controller believes it) from ``q``.

    Raises
    ------
    ChainPlanError
        Naming the field: ``q_start`` (moving, or not at rest under gravity), ``q_goal``
        (not a rest configuration, other branch), ``duration``, ``effort_limit``, ...
    """
    flat = ChainFlatness.from_spec(spec)
    limits = np.column_stack([spec.position_min[:2], spec.position_max[:2]])
    options = dict(effort_limit=spec.effort_limit[:2], carriage_limits=limits)
    if np.all(np.abs(np.asarray(qdot, dtype=float)) <= REST_SPEED):
        return plan_rest_to_rest(flat, q, goal, duration, rest_tolerance=START_REST_TOLERANCE,
                                 **options)
    # From a moving state (a switch after a fault, a goal that preempts one) the motion
    # has to undo the velocity it starts with: longer times are tried before refusing.
    first = None
    for T in [duration] + [k * duration for k in MOVING_START_STRETCH]:
        try:
            return plan_from_state(flat, q, qdot, goal, T, rest_tolerance=START_REST_TOLERANCE,
                                   **options)
        except ChainPlanError as error:
            if error.field in ("q_goal",) and "rest configuration" in str(error):
                raise
            first = first or error
    raise ChainPlanError(first.field, f"{str(first).partition(': ')[2]} (from the moving "
                                      f"state; motion times tried: {duration:g} s and "
                                      f"{', '.join(f'{k * duration:g}' for k in MOVING_START_STRETCH)}"
                                      f" s)")


def build_chain_dfl(spec: RobotSpec, q, qdot, goal, duration: float, start_time: float,
                    control_period: float, pole: float, name: str = "dfl_tracking"):
    """A running :class:`.ChainDFLTracking` from ``q`` (at rest) to ``goal`` in ``duration`` s.

    Its ``published_plan`` attribute is the :class:`PlanView` the controller publishes.
    """
    plan = chain_plan(spec, q, qdot, goal, duration)
    law = ChainDFLTracking(plan.flatness, plan, abs(float(pole)),
                           effort_limit=spec.effort_limit[:2], control_period=control_period,
                           start_time=start_time)
    law.name = name
    law.published_plan = PlanView(plan)
    return law
