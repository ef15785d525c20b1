"""The RealAI Gym leaderboard's simulation of a two-link arm, on the closed-form model (no rclpy).

The leaderboard (issue 16) integrates the arm with classical RK4 at ``dt = 2 ms``, the
torque computed from the state at the start of each step and held over it, clipped to the
motor limits. :func:`rk4_step` is one such step and :func:`rollout` a closed loop of a
``ControlLaw``, recorded as the leaderboard records it: ``T[0] = t0`` with ``X[0] = x0``,
then one sample per step, ``U[k]`` the torque applied over ``[T[k], T[k+1]]``. The MuJoCo
simulator is the stack's plant; this is the second, independent integrator the offline
design loops (trajectory optimization, region-of-attraction estimates) and the tests use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["rk4_step", "rollout", "Rollout", "LEADERBOARD_DT"]

#: s: the leaderboard's integration step and control period.
LEADERBOARD_DT = 0.002


def _rhs(model, x, tau):
    return np.concatenate([x[2:], model.forward_dynamics(x[:2], x[2:], tau)])


def rk4_step(model, x, tau, dt: float) -> np.ndarray:
    """One RK4 step of ``x = (q1, q2, q1', q2')`` under the torque ``tau`` (shape (2,),
    N m) held over ``dt`` (s); returns the next state, shape (4,)."""
    x = np.asarray(x, dtype=float)
    k1 = _rhs(model, x, tau)
    k2 = _rhs(model, x + 0.5 * dt * k1, tau)
    k3 = _rhs(model, x + 0.5 * dt * k2, tau)
    k4 = _rhs(model, x + dt * k3, tau)
    return x + dt / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)


@dataclass
class Rollout:
    """A closed-loop run: ``T`` (N,) s, ``X`` (N, 4) rad and rad/s, ``U`` (N, 2) N m (the
    torque applied from each sample to the next; the last row repeats the law's answer at
    the final state), ``phases`` the law's phase at each sample."""

    T: np.ndarray
    X: np.ndarray
    U: np.ndarray
    phases: list


def rollout(model, law, x0, t_final: float = 10.0, dt: float = LEADERBOARD_DT,
            effort_limit=(np.inf, np.inf), plant=None) -> Rollout:
    """Run ``law`` (``update(t, q, qdot) -> ControlOutput``) on the arm from ``x0``.

    Parameters
    ----------
    model : RRModel
        The plant (``plant`` overrides it, for a controller/plant model mismatch).
    effort_limit : 2 floats
        N m; the applied torque is clipped to it (the leaderboard's ``get_real_applied_u``).
    """
    plant = model if plant is None else plant
    n = int(round(t_final / dt))
    limit = np.asarray(effort_limit, dtype=float)
    T = np.arange(n + 1) * dt
    X = np.zeros((n + 1, 4))
    U = np.zeros((n + 1, 2))
    phases = []
    X[0] = np.asarray(x0, dtype=float)
    for k in range(n + 1):
        out = law.update(float(T[k]), X[k, :2], X[k, 2:])
        U[k] = np.clip(np.asarray(out.effort, dtype=float), -limit, limit)
        phases.append(out.phase)
        if k < n:
            X[k + 1] = rk4_step(plant, X[k], U[k], dt)
    return Rollout(T, X, U, phases)
