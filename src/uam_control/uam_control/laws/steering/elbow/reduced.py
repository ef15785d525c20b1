"""The R_a R_u arm under partial feedback linearization: the reduced dynamics (no rclpy).

With the PFL (paper eq. 4) the shoulder follows any commanded acceleration exactly,
``q1'' = a``, and the passive elbow obeys the second row of ``M q'' + c = tau`` with
``tau2 = 0`` (eq. 6):

    q2'' = -(m21(q2) a + c2(q2, q1')) / m22
         = -(1 + k cos q2) a - k sin q2 q1'^2,            k = a3 / a2,

since ``m21 = a2 + a3 cos q2``, ``m22 = a2`` and ``c2 = a3 sin q2 q1'^2``
(:mod:`.parameters`). There is no ``q2'`` on the right: the passive joint coasts at
constant velocity while ``q1`` rests (``a = 0``, ``q1' = 0``).

In the error state of a goal ``(q1d, q2d)``

    x = (x1, x2, x3, x4) = (q1 - q1d, q1', q2 - q2d, q2')       (rad, rad/s, rad, rad/s)

the reduced dynamics read ``x' = f(x) + g(x) a`` with

    f(x) = (x2, 0, x4, -k sin(q2d + x3) x2^2),
    g(x) = (0, 1, 0, gamma(q2d + x3)),      gamma(q2) = -(1 + k cos q2).

The effort that realises ``a`` is ``tau1 = (m11 - m12^2/m22) a + c1 - (m12/m22) c2``
(:func:`ReducedDynamics.effort`, eq. 4 in closed form).

:meth:`ReducedDynamics.rollout` integrates this system (classic RK4, fixed step) for a
batch of inputs at once: the transition phase sizes its pulses by shooting on it.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from uam_control.laws.steering.elbow.parameters import ElbowParameters

__all__ = ["ReducedDynamics", "gamma"]


def gamma(k: float, q2):
    """``-(1 + k cos q2)``: the passive acceleration per unit of ``a`` at rest.

    Parameters
    ----------
    k : float
        ``a3 / a2``.
    q2 : float or ndarray
        Elbow angle(s), rad.
    """
    return -(1.0 + k * np.cos(q2))


class ReducedDynamics:
    """``x' = f(x) + g(x) a`` of the PFL-reduced arm, in the error state of a goal.

    Parameters
    ----------
    params : ElbowParameters
        Inertia constants.
    goal : array_like, shape (2,)
        ``(q1d, q2d)``, rad.
    """

    def __init__(self, params: ElbowParameters, goal):
        self.params = params
        self.k = params.k
        self.q1d, self.q2d = (float(v) for v in goal)

    # ------------------------------------------------------------------ state maps
    def error_state(self, q, qdot) -> np.ndarray:
        """``x = (q1 - q1d, q1', q2 - q2d, q2')`` (shape (4,)); q2 - q2d is not wrapped."""
        return np.array([float(q[0]) - self.q1d, float(qdot[0]),
                         float(q[1]) - self.q2d, float(qdot[1])])

    # ------------------------------------------------------------------ dynamics
    def passive_acceleration(self, q2, v1, a):
        """``q2''`` (rad/s^2) for elbow angle ``q2`` (rad), ``q1'`` (rad/s) and ``a``
        (rad/s^2); broadcasts over arrays."""
        return -(1.0 + self.k * np.cos(q2)) * a - self.k * np.sin(q2) * v1 * v1

    def rhs(self, x, a) -> np.ndarray:
        """``x'`` for ``x`` of shape (4,) or (4, N) and ``a`` scalar or (N,)."""
        x = np.asarray(x, dtype=float)
        q2 = self.q2d + x[2]
        return np.array([x[1], a + 0.0 * x[1], x[3],
                         self.passive_acceleration(q2, x[1], a)])

    def effort(self, q2: float, v1: float, v2: float, a: float) -> float:
        """Eq. (4): shoulder torque ``tau1`` (N m) that makes ``q1'' = a``."""
        p = self.params
        s, c = math.sin(q2), math.cos(q2)
        m12 = p.a2 + p.a3 * c
        c1 = -p.a3 * s * (2.0 * v1 * v2 + v2 * v2)
        c2 = p.a3 * s * v1 * v1
        return p.reduced_inertia(q2) * a + c1 - m12 / p.a2 * c2

    def efforts(self, q2, v1, v2, a) -> np.ndarray:
        """:meth:`effort` for arrays (broadcast), N m."""
        p = self.params
        s, c = np.sin(q2), np.cos(q2)
        m12 = p.a2 + p.a3 * c
        c1 = -p.a3 * s * (2.0 * v1 * v2 + v2 * v2)
        c2 = p.a3 * s * v1 * v1
        return (p.a1 - p.a2 - p.a3 ** 2 * c * c / p.a2) * a + c1 - m12 / p.a2 * c2

    # ------------------------------------------------------------------ integration
    def rollout(self, x0, acceleration: Callable[[float], np.ndarray], duration: float,
                steps: int) -> np.ndarray:
        """Integrate from ``x0`` over ``duration`` s with RK4 in ``steps`` steps.

        Parameters
        ----------
        x0 : array_like, shape (4,) or (4, N)
            Initial error state(s).
        acceleration : callable
            ``acceleration(t) -> a``, scalar or shape (N,) (one input per column).
        duration : float
            s, > 0.
        steps : int
            RK4 steps (>= 1).

        Returns
        -------
        ndarray, shape (steps + 1, 4) or (steps + 1, 4, N)
            The states at ``t = i duration / steps``.
        """
        x = np.array(x0, dtype=float)
        h = float(duration) / int(steps)
        out = np.empty((int(steps) + 1,) + x.shape)
        out[0] = x
        for i in range(int(steps)):
            t = i * h
            a0 = acceleration(t)
            am = acceleration(t + 0.5 * h)
            a1 = acceleration(t + h)
            k1 = self.rhs(x, a0)
            k2 = self.rhs(x + 0.5 * h * k1, am)
            k3 = self.rhs(x + 0.5 * h * k2, am)
            k4 = self.rhs(x + h * k3, a1)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            out[i + 1] = x
        return out
