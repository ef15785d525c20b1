"""The simple laws every robot has: idle, brake and hold (no rclpy).

They are the safe states the controller falls back to: ``idle`` commands zero
effort, ``brake`` damps the actuated joints, ``hold`` keeps the actuated joints
at a position with a PD law through the robot's model. None of them moves a
passive joint on purpose: on an underactuated robot, a passive link that is
moving keeps moving (there is no friction to take its energy) while the
actuated joints are held.
"""

from __future__ import annotations

import numpy as np

from uam_control.laws.control_law import ControlOutput
from uam_control.laws.pfl.pfl import pfl_effort


def _nan(n: int) -> np.ndarray:
    return np.full(n, np.nan)


class IdleLaw:
    """Zero effort on every joint."""

    name = "idle"

    def __init__(self, n: int, actuated: np.ndarray):
        self.n = n
        self.actuated = np.asarray(actuated, dtype=bool)

    def update(self, time: float, q, qdot) -> ControlOutput:
        return ControlOutput(np.zeros(self.n), np.zeros(int(self.actuated.sum())),
                             _nan(self.n), _nan(self.n), phase="idle")


class BrakeLaw:
    """Viscous brake on the actuated joints: tau = -damping * qdot, clipped.

    Parameters
    ----------
    actuated : ndarray of bool, shape (n,)
    damping : float
        N s/m or N m s/rad.
    effort_limit : ndarray, shape (n,)
    """

    name = "brake"

    def __init__(self, actuated, damping: float, effort_limit):
        self.actuated = np.asarray(actuated, dtype=bool)
        self.n = self.actuated.size
        self.damping = float(damping)
        self.limit = np.asarray(effort_limit, dtype=float)

    def update(self, time: float, q, qdot) -> ControlOutput:
        tau = np.where(self.actuated, -self.damping * np.asarray(qdot, dtype=float), 0.0)
        tau = np.clip(tau, -self.limit, self.limit)
        reference_velocity = np.where(self.actuated, 0.0, np.nan)
        return ControlOutput(tau, np.zeros(int(self.actuated.sum())), _nan(self.n),
                             reference_velocity, phase="brake")


class HoldLaw:
    """PD hold of the actuated joints at ``target`` through partial feedback linearization.

    a = kp (q_a* - q_a) - kd q_a', realised by eq. (4) with the controller's model
    (on a fully actuated robot this is computed torque to a fixed point).

    Parameters
    ----------
    model : RobotModel
        ``inertia(q)``, ``bias(q, qdot)``.
    actuated : ndarray of bool, shape (n,)
    target : ndarray, shape (n,)
        Positions to hold (only the actuated entries are used).
    kp, kd : float
        1/s^2, 1/s.
    effort_limit : ndarray, shape (n,)
    """

    name = "hold"

    def __init__(self, model, actuated, target, kp: float, kd: float, effort_limit):
        self._pfl_effort = pfl_effort
        self.model = model
        self.actuated = np.asarray(actuated, dtype=bool)
        self.n = self.actuated.size
        self.a_idx = np.flatnonzero(self.actuated)
        self.u_idx = np.flatnonzero(~self.actuated)
        self.target = np.asarray(target, dtype=float)
        self.kp, self.kd = float(kp), float(kd)
        self.limit = np.asarray(effort_limit, dtype=float)

    def update(self, time: float, q, qdot) -> ControlOutput:
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        a = self.kp * (self.target[self.a_idx] - q[self.a_idx]) - self.kd * qdot[self.a_idx]
        tau = self._pfl_effort(self.model.inertia(q), self.model.bias(q, qdot), self.a_idx,
                               self.u_idx, a)
        tau = np.clip(tau, -self.limit, self.limit)
        ref_q = np.where(self.actuated, self.target, np.nan)
        ref_v = np.where(self.actuated, 0.0, np.nan)
        done = bool(np.all(np.abs(q[self.a_idx] - self.target[self.a_idx]) < 1e-3))
        return ControlOutput(tau, a, ref_q, ref_v, phase="hold", done=done)
