"""The goal of iterative steering and its goal frame.

Planning is done in the goal frame of :func:`.steering_command.goal_frame`:
``phi = wrap(sigma (q2 - S))``, ``v = sigma q2'`` with ``S = pi round(q2d / pi)``; the goal
is ``phi_d = |q2d - S|`` in (0, pi/2) and the reduced model keeps its form. The contraction
region is ``0 < phi < phi_d, v > 0`` (the paper's regions, with q2 and q2d in the same open
quadrant modulo 2 pi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uam_control.laws.steering import steering_command as sc

__all__ = ["SteeringGoal"]


@dataclass(frozen=True)
class SteeringGoal:
    """``(q1d, q2d)`` and the goal frame ``phi = wrap(sigma (q2 - S))``, ``v = sigma q2'``.

    Attributes
    ----------
    q1d : float
        Prism goal, m.
    q2d : float
        Passive goal actually regulated to, rad: ``S + sigma phi_d``.
    q2d_requested : float
        Passive goal as asked, rad.
    S, sigma, phi_d : float
        Goal frame: ``S = pi round(q2d / pi)``, ``sigma = +-1``, ``phi_d`` in
        ``[boundary_margin, pi/2 - boundary_margin]``.
    note : str
        Why ``q2d`` differs from ``q2d_requested`` (empty when it does not).
    """

    q1d: float
    q2d: float
    q2d_requested: float
    S: float
    sigma: float
    phi_d: float
    note: str = ""

    @classmethod
    def from_goal(cls, goal, boundary_margin: float) -> "SteeringGoal":
        """The goal ``(q1d, q2d)`` (m, rad); a q2d on a quadrant boundary, where no
        contraction region exists, is moved ``boundary_margin`` (rad) into the nearest
        open quadrant.

        Raises
        ------
        ValueError
            If ``goal`` is not 2 finite numbers.
        """
        g = np.asarray(goal, dtype=float).reshape(-1)
        if g.shape != (2,) or not np.all(np.isfinite(g)):
            raise ValueError(f"goal must be 2 finite numbers (q1d, q2d), got {goal!r}")
        q2d = float(g[1])
        S, sigma, phi_d = sc.goal_frame(q2d)
        note, bm = "", boundary_margin
        if phi_d < bm:
            note = (f"goal q2d = {q2d:.6g} is within {bm} rad of q2 = {S:.6g} (link "
                    f"along the prism), where no contraction region exists: "
                    f"regulating to q2d = {S + sigma * bm:.6g}")
            phi_d = bm
        elif phi_d > math.pi / 2 - bm:
            note = (f"goal q2d = {q2d:.6g} is within {bm} rad of a quadrant boundary "
                    f"q2 = pi/2 + k pi, where contraction needs unbounded "
                    f"accelerations: regulating to "
                    f"q2d = {S + sigma * (math.pi / 2 - bm):.6g}")
            phi_d = math.pi / 2 - bm
        return cls(float(g[0]), S + sigma * phi_d, q2d, S, sigma, phi_d, note)

    def frame(self, q2: float, w: float):
        """``(phi, v)`` of the passive state ``(q2, q2')`` (rad, rad/s)."""
        return sc.to_goal_frame(q2, w, self.S, self.sigma)

    def projected(self, q1: float, q2: float, v1: float, w: float, k2: float):
        """Passive state once q1 is back at (q1d, 0): ``(q2 + s (q1d - q1)/k2,
        q2' - s q1'/k2)``, ``s = sin q2`` (rad, rad/s; k2 in m).

        First order of the reduced model: ``d/dt (q2' - sin(q2) q1'/k2) = -cos(q2) q2' q1'
        / k2`` is second order, so realigning q1 shifts q2 by ``sin(q2) dq1 / k2`` and q2'
        by ``-sin(q2) q1' / k2``. Every decision and every plan uses this projected state,
        so a re-alignment (or an iteration started with q1 off q1d) changes nothing the
        planner did not expect.
        """
        s = math.sin(q2) / k2
        return q2 + s * (self.q1d - q1), w - s * v1
