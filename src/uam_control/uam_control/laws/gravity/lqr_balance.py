"""LQR balance of a two-link arm upright on its one motor (Pendubot, Acrobot), no rclpy.

Issue 16's catch-and-balance law. Around the upright ``x* = (pi, 0, 0, 0)`` (``q = 0``
hangs: :mod:`uam_control.models.rr_model`) the arm is ``M(q*) q'' = -dG/dq(q*) (q - q*) -
b q' + e_a u`` to first order (the velocity terms are of second order there), i.e.
``x' = A (x - x*) + B u`` with

    A = [[0, I], [-M^-1 dG/dq, -M^-1 diag(b)]],   B = [0; M^-1 e_a],

``e_a`` the actuated joint. :func:`lqr_gain` solves the continuous algebraic Riccati
equation (scipy) for ``u = -K (x - x*)``; :class:`LQRBalance` applies it, the angles
wrapped to the nearest upright, the torque clipped to the motor's limit. How far from the
upright it catches the arm (its region of attraction) is not estimated here yet.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_continuous_are

from uam_common.angles import wrap_angle
from uam_control.laws.control_law import ControlOutput

__all__ = ["UPRIGHT", "upright_linearization", "lqr_gain", "lqr_solution", "LQRBalance",
           "motor_effort"]

#: The upright rest state (rad, rad, rad/s, rad/s).
UPRIGHT = np.array([math.pi, 0.0, 0.0, 0.0])


def upright_linearization(model, actuated: int):
    """``(A, B)`` of the arm around the upright, shapes (4, 4) and (4, 1).

    Parameters
    ----------
    model : RRModel
    actuated : {0, 1}
        The driven joint (0: Pendubot, 1: Acrobot).
    """
    q = UPRIGHT[:2]
    M = model.inertia(q)
    # dG/dq in closed form: G = (g1 s(q1) + g2 s(q12), g2 s(q12)) with s(a) =
    # gx sin a - gy cos a, so ds/da = gx cos a + gy sin a.
    gx, gy = model.gravity
    d1 = gx * math.cos(q[0]) + gy * math.sin(q[0])
    d12 = gx * math.cos(q[0] + q[1]) + gy * math.sin(q[0] + q[1])
    dG = np.array([[model.g1 * d1 + model.g2 * d12, model.g2 * d12],
                   [model.g2 * d12, model.g2 * d12]])
    Minv = np.linalg.inv(M)
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -Minv @ dG
    A[2:, 2:] = -Minv @ np.diag(model.friction)
    e = np.zeros(2)
    e[int(actuated)] = 1.0
    B = np.zeros((4, 1))
    B[2:, 0] = Minv @ e
    return A, B


def lqr_solution(model, actuated: int, Q=(10.0, 10.0, 1.0, 1.0), R: float = 1.0):
    """``(K, P)``: the gain, shape (4,), of ``u = -K (x - x*)`` minimizing ``int (dx^T Q dx
    + R u^2) dt`` on the linearization (``Q`` diagonal: rad^-2, (rad/s)^-2; ``R``: (N
    m)^-2), and the Riccati solution ``P``, shape (4, 4), whose ``dx^T P dx`` is the
    closed loop's Lyapunov function (the catch region's measure)."""
    A, B = upright_linearization(model, actuated)
    Qm = np.diag(np.asarray(Q, dtype=float))
    Rm = np.array([[float(R)]])
    P = solve_continuous_are(A, B, Qm, Rm)
    return (np.linalg.solve(Rm, B.T @ P)).reshape(4), P


def lqr_gain(model, actuated: int, Q=(10.0, 10.0, 1.0, 1.0), R: float = 1.0) -> np.ndarray:
    """``K`` of :func:`lqr_solution`, shape (4,)."""
    return lqr_solution(model, actuated, Q, R)[0]


def motor_effort(u: float, actuated: int, effort_limit: float) -> tuple[np.ndarray, str]:
    """``(effort, note)``: the torque ``u`` (N m) of the one motor clipped to its limit, in
    an effort vector of shape (2,) that is 0 on the passive joint; a non-finite ``u``
    (a non-finite state) gives zero effort and says so."""
    note = ""
    if not math.isfinite(u):
        u, note = 0.0, "invalid state (non-finite): zero effort"
    effort = np.zeros(2)
    effort[int(actuated)] = max(-effort_limit, min(effort_limit, u))
    return effort, note



class LQRBalance:
    """``u = -K (x - x*)`` on the actuated joint, clipped to ``effort_limit`` (a
    ``ControlLaw``).

    Parameters
    ----------
    model : RRModel
    actuated : {0, 1}
    effort_limit : float
        N m, the motor's bound.
    Q, R
        As for :func:`lqr_gain`.
    """

    name = "lqr_balance"

    def __init__(self, model, actuated: int, effort_limit: float, Q=(10.0, 10.0, 1.0, 1.0),
                 R: float = 1.0):
        self.model, self.actuated = model, int(actuated)
        self.effort_limit = float(effort_limit)
        self.K, self.P = lqr_solution(model, self.actuated, Q, R)

    def error(self, q, qdot) -> np.ndarray:
        """``x - x*`` with the angles wrapped to the nearest upright, shape (4,)."""
        return np.array([wrap_angle(float(q[0]) - math.pi), wrap_angle(float(q[1])),
                         float(qdot[0]), float(qdot[1])])

    def update(self, time: float, q, qdot) -> ControlOutput:
        dx = self.error(q, qdot)
        effort, note = motor_effort(-float(self.K @ dx), self.actuated, self.effort_limit)
        return ControlOutput(effort=effort, acceleration=np.zeros(0),
                             reference_position=UPRIGHT[:2].copy(), reference_velocity=np.zeros(2),
                             phase="balance", done=bool(np.abs(dx).max() < 1e-3), note=note)
