"""Time-varying LQR along a swing-up trajectory of the Pendubot or the Acrobot, no rclpy.

Issue 16's tracking law. A trajectory ``(x_k, u_k)`` sampled every ``dt`` (the
leaderboard's 2 ms, from :mod:`uam_control.laws.gravity.swingup_trajectory`) is a
solution of the *discrete* dynamics ``x_{k+1} = F(x_k, u_k)``, ``F`` one classical RK4
step with the torque held (:func:`uam_control.models.rr_rollout.rk4_step`). Deviations
``dx_k = x_k - x_ref,k`` then obey ``dx_{k+1} = A_k dx_k + B_k du_k`` to first order, with
``A_k = dF/dx``, ``B_k = dF/du`` differentiated *through the four RK4 stages*
(:func:`rk4_jacobians`, from the closed-form Jacobian of the continuous dynamics,
:func:`dynamics_jacobians`). Linearizing the integrator the plant actually runs, rather
than discretizing the continuous linearization, makes the gains exact for the
leaderboard's simulation and gives the optimizer (which imports these helpers) exact
gradients.

The gains come from the finite-horizon Riccati recursion

    K_k = (R_d + B_k^T P_{k+1} B_k)^-1 B_k^T P_{k+1} A_k,
    P_k = Q_d + A_k^T P_{k+1} (A_k - B_k K_k),

``Q_d = Q dt``, ``R_d = R dt`` (the continuous weights of :func:`lqr_gain`, so the same
numbers mean the same thing here and in the balance), started from ``P_N`` = the solution
of the discrete algebraic Riccati equation at the upright (:func:`upright_dare`): the
cost-to-go of the balance that takes over, so the last gains blend into the upright LQR
instead of jumping to it. :class:`TrajectoryTracking` applies ``u = u_ref,k - K_k dx_k``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_discrete_are

from uam_common.angles import wrap_angle
from uam_control.laws.control_law import ControlOutput
from uam_control.laws.gravity.lqr_balance import UPRIGHT, motor_effort

__all__ = ["dynamics", "dynamics_jacobians", "rk4_stages", "rk4_jacobians", "simulate",
           "upright_dare", "tvlqr_gains", "TrajectoryTracking"]


def _constants(model):
    gx, gy = model.gravity
    b1, b2 = model.friction
    return (model.a1, model.a2, model.a3, model.g1, model.g2, gx, gy, b1, b2)


def _terms(model, X, U):
    """Everything both the dynamics and their Jacobian need, vectorized over ``X[..., :]``."""
    a1, a2, a3, g1, g2, gx, gy, b1, b2 = _constants(model)
    q1, q2, v1, v2 = X[..., 0], X[..., 1], X[..., 2], X[..., 3]
    c2, s2 = np.cos(q2), np.sin(q2)
    m11, m12 = a1 + 2.0 * a3 * c2, a2 + a3 * c2
    det = m11 * a2 - m12 * m12
    i11, i12, i22 = a2 / det, -m12 / det, m11 / det
    h = a3 * s2
    q12 = q1 + q2
    s1 = gx * np.sin(q1) - gy * np.cos(q1)
    s12 = gx * np.sin(q12) - gy * np.cos(q12)
    r1 = U[..., 0] + h * (2.0 * v1 * v2 + v2 * v2) - g1 * s1 - g2 * s12 - b1 * v1
    r2 = U[..., 1] - h * v1 * v1 - g2 * s12 - b2 * v2
    return {"c2": c2, "s2": s2, "h": h, "q12": q12, "i11": i11, "i12": i12, "i22": i22,
            "acc1": i11 * r1 + i12 * r2, "acc2": i12 * r1 + i22 * r2}


def dynamics(model, X, U) -> np.ndarray:
    """``x' = f(x, tau)`` of :class:`RRModel`, vectorized.

    Parameters
    ----------
    model : RRModel
    X : array_like, shape (..., 4)
        ``(q1, q2, q1', q2')``, rad and rad/s.
    U : array_like, shape (..., 2)
        Joint torques, N m.

    Returns
    -------
    ndarray, shape (..., 4)
        ``(q1', q2', q1'', q2'')``, rad/s and rad/s^2.
    """
    X, U = np.asarray(X, dtype=float), np.asarray(U, dtype=float)
    t = _terms(model, X, U)
    return np.stack([X[..., 2], X[..., 3], t["acc1"], t["acc2"]], axis=-1)


def dynamics_jacobians(model, X, U):
    """``(df/dx, df/dtau)`` of :func:`dynamics`, shapes (..., 4, 4) and (..., 4, 2).

    ``q'' = M^-1 r`` with ``r = tau - h(q, q')``, so ``dq''/dz = M^-1 (dr/dz - dM/dz q'')``;
    ``M`` depends on ``q2`` only.
    """
    X, U = np.asarray(X, dtype=float), np.asarray(U, dtype=float)
    t = _terms(model, X, U)
    a1, a2, a3, g1, g2, gx, gy, b1, b2 = _constants(model)
    q1, q12, v1, v2 = X[..., 0], t["q12"], X[..., 2], X[..., 3]
    c2, s2, h = t["c2"], t["s2"], t["h"]
    ds1 = gx * np.cos(q1) + gy * np.sin(q1)
    ds12 = gx * np.cos(q12) + gy * np.sin(q12)
    acc1, acc2 = t["acc1"], t["acc2"]
    # Columns (dr1/dz - (dM/dz q'')_1, dr2/dz - (dM/dz q'')_2) for z = q1, q2, v1, v2.
    cols = [
        (-g1 * ds1 - g2 * ds12, -g2 * ds12),
        (a3 * c2 * (2.0 * v1 * v2 + v2 * v2) - g2 * ds12 + a3 * s2 * (2.0 * acc1 + acc2),
         -a3 * c2 * v1 * v1 - g2 * ds12 + a3 * s2 * acc1),
        (2.0 * h * v2 - b1, -2.0 * h * v1 + 0.0 * v2),
        (2.0 * h * (v1 + v2), -b2 + 0.0 * v2),
    ]
    i11, i12, i22 = t["i11"], t["i12"], t["i22"]
    Fx = np.zeros(X.shape[:-1] + (4, 4))
    Fx[..., 0, 2] = 1.0
    Fx[..., 1, 3] = 1.0
    for j, (c1, c2_) in enumerate(cols):
        Fx[..., 2, j] = i11 * c1 + i12 * c2_
        Fx[..., 3, j] = i12 * c1 + i22 * c2_
    Fu = np.zeros(X.shape[:-1] + (4, 2))
    Fu[..., 2, 0], Fu[..., 2, 1] = i11, i12
    Fu[..., 3, 0], Fu[..., 3, 1] = i12, i22
    return Fx, Fu


def rk4_stages(model, X, U, dt):
    """The four RK4 stage states and slopes of the steps from ``X`` under ``U``.

    Parameters
    ----------
    X : ndarray, shape (N, 4)
    U : ndarray, shape (N, 2)
        N m, held over each step.
    dt : float
        s.

    Returns
    -------
    states, slopes : ndarray, shape (4, N, 4)
        ``x, x + dt/2 k1, x + dt/2 k2, x + dt k3`` and ``k1 .. k4``.
    """
    X, U = np.asarray(X, dtype=float), np.asarray(U, dtype=float)
    states, slopes = np.empty((4,) + X.shape), np.empty((4,) + X.shape)
    states[0] = X
    for i, c in enumerate((0.5, 0.5, 1.0, None)):
        slopes[i] = dynamics(model, states[i], U)
        if c is not None:
            states[i + 1] = X + c * dt * slopes[i]
    return states, slopes


def rk4_jacobians(model, X, U, dt, actuated: int, with_dt: bool = False):
    """``A_k = dF/dx``, ``B_k = dF/du`` of one RK4 step ``F`` (held torque), vectorized.

    The chain rule through the stages: with ``F_i``, ``G_i`` the continuous Jacobians at
    stage ``i``, ``dk1 = F_1``, ``dk2 = F_2 (I + dt/2 dk1)``, ``dk3 = F_3 (I + dt/2 dk2)``,
    ``dk4 = F_4 (I + dt dk3)`` and ``A = I + dt/6 (dk1 + 2 dk2 + 2 dk3 + dk4)`` (likewise
    for ``u`` and, for the optimizer's time scaling, for ``dt``).

    Parameters
    ----------
    X : ndarray, shape (N, 4)
    U : ndarray, shape (N,)
        Torque on the actuated joint, N m (the other joint's is 0).
    dt : float
        s.
    actuated : {0, 1}
    with_dt : bool
        Also return ``dF/d(dt)``.

    Returns
    -------
    A : ndarray, shape (N, 4, 4)
    B : ndarray, shape (N, 4)
    C : ndarray, shape (N, 4), only if ``with_dt``
        ``dF/d(dt)``, (rad, rad/s) per s.
    """
    X = np.asarray(X, dtype=float)
    U2 = np.zeros(X.shape[:-1] + (2,))
    U2[..., actuated] = U
    states, slopes = rk4_stages(model, X, U2, dt)
    eye = np.eye(4)
    dk_x, dk_u, dk_h = [], [], []
    prev_x = prev_u = prev_h = None
    for i, c in enumerate((0.0, 0.5, 0.5, 1.0)):
        Fx, Fu = dynamics_jacobians(model, states[i], U2)
        Fu = Fu[..., actuated]
        if i == 0:
            kx, ku, kh = Fx, Fu, np.zeros_like(Fu)
        else:
            kx = Fx @ (eye + c * dt * prev_x)
            ku = Fu + c * dt * np.einsum("nij,nj->ni", Fx, prev_u)
            kh = np.einsum("nij,nj->ni", Fx, c * slopes[i - 1] + c * dt * prev_h)
        dk_x.append(kx)
        dk_u.append(ku)
        dk_h.append(kh)
        prev_x, prev_u, prev_h = kx, ku, kh
    w = (1.0, 2.0, 2.0, 1.0)
    A = eye + dt / 6.0 * sum(wi * k for wi, k in zip(w, dk_x))
    B = dt / 6.0 * sum(wi * k for wi, k in zip(w, dk_u))
    if not with_dt:
        return A, B
    C = (sum(wi * k for wi, k in zip(w, slopes)) / 6.0
         + dt / 6.0 * sum(wi * k for wi, k in zip(w, dk_h)))
    return A, B, C


def simulate(model, x0, U, dt, actuated: int) -> np.ndarray:
    """States of the RK4 steps under the held torques ``U`` (the leaderboard's plant).

    Plain ``math`` in one loop: numpy's per-call overhead on 2-vectors would be most of
    the optimizer's time. Agrees with :func:`uam_control.models.rr_rollout.rk4_step` to
    rounding.

    Parameters
    ----------
    x0 : array_like, shape (4,)
    U : array_like, shape (N,)
        Torque on the actuated joint over each step, N m.
    dt : float
        s.

    Returns
    -------
    ndarray, shape (N + 1, 4)
    """
    a1, a2, a3, g1, g2, gx, gy, b1, b2 = _constants(model)
    sin, cos = math.sin, math.cos

    def f(q1, q2, v1, v2, u1, u2):
        c2 = cos(q2)
        m11, m12 = a1 + 2.0 * a3 * c2, a2 + a3 * c2
        det = m11 * a2 - m12 * m12
        h = a3 * sin(q2)
        q12 = q1 + q2
        s12 = gx * sin(q12) - gy * cos(q12)
        r1 = u1 + h * (2.0 * v1 * v2 + v2 * v2) - g1 * (gx * sin(q1) - gy * cos(q1)) \
            - g2 * s12 - b1 * v1
        r2 = u2 - h * v1 * v1 - g2 * s12 - b2 * v2
        return (a2 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    U = [float(u) for u in np.asarray(U, dtype=float).reshape(-1)]
    out = np.empty((len(U) + 1, 4))
    q1, q2, v1, v2 = (float(v) for v in x0)
    out[0] = q1, q2, v1, v2
    hh, h6 = 0.5 * dt, dt / 6.0
    for k, u in enumerate(U):
        u1, u2 = (u, 0.0) if actuated == 0 else (0.0, u)
        a, b = f(q1, q2, v1, v2, u1, u2)
        c, d = f(q1 + hh * v1, q2 + hh * v2, v1 + hh * a, v2 + hh * b, u1, u2)
        e, g = f(q1 + hh * (v1 + hh * a), q2 + hh * (v2 + hh * b), v1 + hh * c,
                 v2 + hh * d, u1, u2)
        p1, p2 = v1 + hh * c, v2 + hh * d                       # stage-3 velocities
        m, n = f(q1 + dt * p1, q2 + dt * p2, v1 + dt * e, v2 + dt * g, u1, u2)
        q1 += h6 * (v1 + 2.0 * (v1 + hh * a) + 2.0 * p1 + (v1 + dt * e))
        q2 += h6 * (v2 + 2.0 * (v2 + hh * b) + 2.0 * p2 + (v2 + dt * g))
        v1 += h6 * (a + 2.0 * (c + e) + m)
        v2 += h6 * (b + 2.0 * (d + g) + n)
        out[k + 1] = q1, q2, v1, v2
    return out


def upright_dare(model, actuated: int, dt: float, Q=(10.0, 10.0, 1.0, 1.0), R: float = 1.0):
    """``(K, P)`` of the infinite-horizon discrete LQR at the upright, shapes (4,), (4, 4).

    On the RK4 step's linearization at ``(pi, 0, 0, 0)``, ``u = 0``, with ``Q_d = Q dt``,
    ``R_d = R dt``; as ``dt -> 0``, ``K`` tends to :func:`lqr_gain`'s continuous gain.
    """
    A, B = rk4_jacobians(model, UPRIGHT[None, :], np.zeros(1), dt, actuated)
    A, B = A[0], B[0][:, None]
    Qd = np.diag(np.asarray(Q, dtype=float)) * dt
    Rd = np.array([[float(R) * dt]])
    P = solve_discrete_are(A, B, Qd, Rd)
    K = np.linalg.solve(Rd + B.T @ P @ B, B.T @ P @ A).reshape(4)
    return K, P


def tvlqr_gains(A, B, Q, R, P_final):
    """Finite-horizon discrete Riccati recursion (module docstring), backward.

    Parameters
    ----------
    A : ndarray, shape (N, 4, 4)
    B : ndarray, shape (N, 4)
    Q : ndarray, shape (4, 4)
        Per-step state weight (``Q dt``).
    R : float
        Per-step torque weight (``R dt``), (N m)^-2.
    P_final : ndarray, shape (4, 4)
        Cost-to-go after the last step.

    Returns
    -------
    K : ndarray, shape (N, 4)
        ``u_k = u_ref,k - K_k dx_k``.
    P : ndarray, shape (N + 1, 4, 4)
    """
    n = len(A)
    K = np.empty((n, 4))
    P = np.empty((n + 1, 4, 4))
    P[n] = P_final
    for k in range(n - 1, -1, -1):
        Pk1, Ak, bk = P[k + 1], A[k], B[k]
        pb = Pk1 @ bk
        K[k] = (pb @ Ak) / (float(R) + bk @ pb)
        Pk = Q + Ak.T @ Pk1 @ (Ak - np.outer(bk, K[k]))
        P[k] = 0.5 * (Pk + Pk.T)                          # keep it symmetric to rounding
    return K, P



class TrajectoryTracking:
    """TVLQR tracking of a :class:`SwingUpTrajectory` (a ``ControlLaw``, phase "swingup").

    ``u = u_ref,k - K_k (x - x_ref,k)`` for the sample ``k`` whose step contains
    ``time - start_time``, the angle errors wrapped to ``[-pi, pi)``, clipped to
    ``effort_limit``; the passive joint's effort is exactly 0, and a non-finite time or
    state gets zero effort and a note. After the trajectory's last step the output says
    ``done=True``: with a ``balance`` law (e.g. :class:`LQRBalance`) its answer is
    returned (seamless: the plan ends at the upright with zero torque, where both laws
    answer ~0); without one the law keeps ``u = u_ref,N - K_N (x - x_ref,N)``, the final
    feedforward (0 for an upright at rest) with the upright's discrete LQR gain, which
    the last TVLQR gains have converged to.

    Parameters
    ----------
    model : RRModel
        The controller's model (the plant may differ).
    trajectory : SwingUpTrajectory
        ``t`` (N+1,) s on a uniform grid, ``x`` (N+1, 4), ``u`` (N+1,) N m, ``actuated``.
    effort_limit : float
        N m.
    Q, R
        Continuous-time weights, as for :func:`lqr_gain` (scaled by ``dt`` per step).
    start_time : float or None
        s, the controller time of the trajectory's ``t[0]``; None: the time of the first
        :meth:`update` (a law built in the background starts when it is first asked).
    balance : ControlLaw, optional
        Takes over after the trajectory.

    Attributes
    ----------
    K : ndarray, shape (N + 1, 4)
        The gain of each sample, ``K[N]`` the upright's (:func:`upright_dare`).
    P : ndarray, shape (N + 1, 4, 4)
        The Riccati cost-to-go of each sample.
    """

    name = "tvlqr_swingup"
    #: A swing-up that must be caught where its plan ends (SwingUpBalance).
    hands_over_at_end = True

    def __init__(self, model, trajectory, effort_limit: float = 6.0,
                 Q=(10.0, 10.0, 1.0, 1.0), R: float = 1.0, start_time: float = 0.0,
                 balance=None):
        self.model, self.trajectory = model, trajectory
        self.actuated = int(trajectory.actuated)
        self.effort_limit = float(effort_limit)
        self.start_time = None if start_time is None else float(start_time)
        self.balance = balance
        t = np.asarray(trajectory.t, dtype=float)
        self.dt = float(t[1] - t[0])
        self.x_ref = np.asarray(trajectory.x, dtype=float)
        self.u_ref = np.asarray(trajectory.u, dtype=float)
        self.n_steps = len(t) - 1
        A, B = rk4_jacobians(model, self.x_ref[:-1], self.u_ref[:-1], self.dt, self.actuated)
        K_final, P_final = upright_dare(model, self.actuated, self.dt, Q, R)
        Qd = np.diag(np.asarray(Q, dtype=float)) * self.dt
        K, self.P = tvlqr_gains(A, B, Qd, float(R) * self.dt, P_final)
        # After the end the gain is the upright's: the policy P_final stands for.
        self.K = np.vstack([K, K_final[None, :]])

    def index(self, time: float) -> int:
        """The sample whose step contains ``time`` (s), clamped to ``[0, N]``."""
        # The 1e-6 step: a time on the grid, computed in floating point, may fall just
        # short of k dt, and belongs to sample k.
        k = int(math.floor((float(time) - self.start_time) / self.dt + 1e-6))
        return min(max(k, 0), self.n_steps)

    def error(self, k: int, q, qdot) -> np.ndarray:
        """``x - x_ref,k`` with the angles wrapped, shape (4,)."""
        r = self.x_ref[k]
        return np.array([wrap_angle(float(q[0]) - r[0]), wrap_angle(float(q[1]) - r[1]),
                         float(qdot[0]) - r[2], float(qdot[1]) - r[3]])

    def update(self, time: float, q, qdot) -> ControlOutput:
        """The effort for the state ``q`` (2,) rad, ``qdot`` (2,) rad/s measured at
        ``time`` (s, controller clock); ``extras["index"]`` is the sample tracked."""
        if not math.isfinite(float(time)):
            return ControlOutput(effort=np.zeros(2), acceleration=np.zeros(0),
                                 reference_position=np.full(2, np.nan),
                                 reference_velocity=np.full(2, np.nan), phase="swingup",
                                 note="invalid time (non-finite): zero effort")
        if self.start_time is None:
            self.start_time = float(time)
        k = self.index(time)
        done = k >= self.n_steps
        if done and self.balance is not None:
            out = self.balance.update(time, q, qdot)
            out.done = True
            return out
        dx = self.error(k, q, qdot)
        effort, note = motor_effort(float(self.u_ref[k]) - float(self.K[k] @ dx),
                                    self.actuated, self.effort_limit)
        return ControlOutput(effort=effort, acceleration=np.zeros(0),
                             reference_position=self.x_ref[k, :2].copy(),
                             reference_velocity=self.x_ref[k, 2:].copy(),
                             phase="swingup", done=bool(done), note=note,
                             extras={"index": k})
