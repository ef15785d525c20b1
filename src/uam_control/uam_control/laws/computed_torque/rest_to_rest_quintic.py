"""Rest-to-rest quintic in joint space, the reference of computed torque (no rclpy)."""

from __future__ import annotations

import numpy as np


def rest_to_rest_quintic(q_start, q_goal, duration: float, start_time: float):
    """``reference(t) -> (q, qdot, qddot)`` from rest at ``q_start`` to rest at ``q_goal``.

    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = (t - start_time)/duration clamped to
    [0, 1]: zero velocity and acceleration at both ends. Arrays have shape (n,).
    """
    q0 = np.asarray(q_start, dtype=float).copy()
    dq = np.asarray(q_goal, dtype=float) - q0
    T = float(duration)
    if not T > 0.0:
        raise ValueError(f"duration: must be > 0, got {duration}")

    def reference(t: float):
        tau = min(max((t - start_time) / T, 0.0), 1.0)
        s = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau * tau * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        return q0 + s * dq, ds * dq, dds * dq

    return reference
