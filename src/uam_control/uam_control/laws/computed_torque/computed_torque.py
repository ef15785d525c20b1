"""Computed torque for fully actuated robots (no rclpy).

``tau = M(q) (qdd_ref + Kd (qd_ref - qdot) + Kp (q_ref - q)) + h(q, qdot)``, clipped to
the effort limits. It is eq. (4) with no passive joint; the fault scenarios run it on the
fully actuated variants (``pr_full``, ``xyrr_full``) until an actuator fails.
"""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

import numpy as np

from uam_control.laws.control_law import ControlOutput

__all__ = ["ComputedTorque"]


def _vector(name, value, n, positive=False):
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    arr = arr.reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have {n} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if positive and np.any(arr <= 0.0):
        raise ValueError(f"{name} must be > 0, got {arr.tolist()}")
    return arr.copy()


class ComputedTorque:
    """Set-point (or trajectory) regulation of a fully actuated robot.

    Parameters
    ----------
    model : RobotModel
        ``inertia(q)``, ``bias(q, qdot)``, ``n``.
    goal : array_like, shape (n,)
        Set point ``q_ref`` (m or rad); the reference velocity and acceleration are 0.
    kp, kd : float or array_like (n,)
        Gains (1/s^2, 1/s), > 0. Critically damped: ``kd = 2 sqrt(kp)``.
    effort_limit : float or array_like (n,)
        ``|tau_i| <= effort_limit_i`` (N or N m); > 0.
    angular : sequence of bool, optional
        Joints whose position error is wrapped to (-pi, pi] (hinges regulated modulo
        2 pi). Default: none.
    tolerance, velocity_tolerance : float
        ``done`` when every ``|q - q_ref| < tolerance`` and ``|qdot| < velocity_tolerance``.
    reference : callable, optional
        ``reference(time) -> (q_ref, qd_ref, qdd_ref)`` to track a trajectory instead.
    """

    name = "computed_torque"

    def __init__(self, model, goal, kp, kd, effort_limit, angular: Optional[Sequence[bool]] = None,
                 tolerance: float = 1e-3, velocity_tolerance: float = 1e-3,
                 reference: Optional[Callable] = None):
        n = int(model.n)
        self.model = model
        self.n = n
        self.goal = _vector("goal", goal, n)
        self.kp = _vector("kp", kp, n, positive=True)
        self.kd = _vector("kd", kd, n, positive=True)
        self.effort_limit = _vector("effort_limit", effort_limit, n, positive=True)
        self.angular = np.zeros(n, bool) if angular is None else np.asarray(angular, bool)
        if self.angular.shape != (n,):
            raise ValueError(f"angular must have {n} entries")
        for nm, v in (("tolerance", tolerance), ("velocity_tolerance", velocity_tolerance)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{nm} must be finite and > 0, got {v}")
        self.tolerance = float(tolerance)
        self.velocity_tolerance = float(velocity_tolerance)
        self.reference = reference
        self._zero = np.zeros(n)

    def update(self, time: float, q, qdot) -> ControlOutput:
        """Effort for the state at ``time``; never raises on a bad state (zero effort)."""
        q = np.asarray(q, dtype=float).reshape(-1)
        qdot = np.asarray(qdot, dtype=float).reshape(-1)
        if q.shape != (self.n,) or qdot.shape != (self.n,) or not (
                np.all(np.isfinite(q)) and np.all(np.isfinite(qdot))):
            return ControlOutput(np.zeros(self.n), np.zeros(self.n), self.goal.copy(),
                                 np.zeros(self.n), phase="regulation",
                                 note="invalid state (wrong length or non-finite): zero effort")
        if self.reference is None:
            q_ref, qd_ref, qdd_ref = self.goal, self._zero, self._zero
        else:
            q_ref, qd_ref, qdd_ref = (np.asarray(x, dtype=float) for x in self.reference(time))
        e = q_ref - q
        if self.angular.any():
            e = np.where(self.angular, (e + math.pi) % (2.0 * math.pi) - math.pi, e)
        qdd = qdd_ref + self.kd * (qd_ref - qdot) + self.kp * e
        tau = self.model.inertia(q) @ qdd + self.model.bias(q, qdot)
        note = ""
        if np.any(np.abs(tau) > self.effort_limit):
            tau = np.clip(tau, -self.effort_limit, self.effort_limit)
            note = "effort saturated"
        done = bool(np.all(np.abs(e) < self.tolerance)
                    and np.all(np.abs(qdot) < self.velocity_tolerance))
        return ControlOutput(effort=tau, acceleration=qdd, reference_position=np.array(q_ref),
                             reference_velocity=np.array(qd_ref), phase="hold" if done else
                             "regulation", iteration=0, done=done, note=note)
