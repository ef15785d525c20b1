"""Rest-to-rest quintic in joint space, the reference of computed torque (no rclpy)."""

from __future__ import annotations

import numpy as np

__all__ = ["rest_to_rest_quintic", "QuinticReference"]


class QuinticReference:
    """``reference(t) -> (q, qdot, qddot)`` from rest at ``q_start`` to rest at ``q_goal``.

    A callable object rather than a closure so that :class:`~.computed_torque.
    ComputedTorque` can hand its numbers to its compiled kernel.

    Attributes
    ----------
    q0 : ndarray, shape (n,)
        Start (m or rad).
    dq : ndarray, shape (n,)
        ``q_goal - q_start``.
    T : float
        Duration (s), > 0.
    start_time : float
        Time of ``tau = 0`` (s).
    """

    __slots__ = ("q0", "dq", "T", "start_time")

    def __init__(self, q_start, q_goal, duration: float, start_time: float):
        self.q0 = np.asarray(q_start, dtype=float).copy()
        self.dq = np.asarray(q_goal, dtype=float) - self.q0
        self.T = float(duration)
        if not self.T > 0.0:
            raise ValueError(f"duration: must be > 0, got {duration}")
        self.start_time = start_time

    def __call__(self, t: float):
        T = self.T
        tau = min(max((t - self.start_time) / T, 0.0), 1.0)
        s = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau * tau * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        return self.q0 + s * self.dq, ds * self.dq, dds * self.dq


def rest_to_rest_quintic(q_start, q_goal, duration: float, start_time: float):
    """``reference(t) -> (q, qdot, qddot)`` from rest at ``q_start`` to rest at ``q_goal``.

    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = (t - start_time)/duration clamped to
    [0, 1]: zero velocity and acceleration at both ends. Arrays have shape (n,). Returns
    a :class:`QuinticReference`.
    """
    return QuinticReference(q_start, q_goal, duration, start_time)
