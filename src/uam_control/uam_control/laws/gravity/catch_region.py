"""Where the upright LQR catches a swinging arm: an estimate of its region of attraction (no rclpy).

A swing-up law brings the Pendubot or the Acrobot near the upright; the LQR balance of
:mod:`~uam_control.laws.gravity.lqr_balance` takes over once the state is inside a region
it is known to bring back. The region used here is a sublevel set of the LQR's own
Lyapunov function,

    Omega_rho = { dx : V(dx) = dx^T P dx <= rho },   dx = x - x* (angles wrapped),

with ``P`` the continuous Riccati solution. On the linearization ``V`` decreases
everywhere; on the arm (full nonlinear dynamics, the torque clipped to the motor's
limit) it decreases in a neighbourhood only. :func:`estimate_catch_region` estimates
the largest ``rho`` for which it decreases on all of ``Omega_rho`` by sampling (the
sampling method of Tedrake's *Underactuated Robotics*, ch. "Lyapunov analysis"):

    rho* = min { V(dx) : dV/dt(dx) >= 0 }  over samples dx,

``dV/dt = 2 dx^T P f(x* + dx, clip(-K dx))``. A sublevel set on which ``V`` strictly
decreases is invariant and every solution in it converges to the upright, so
``Omega_rho*`` is (up to the sampling) inside the region of attraction. The estimate is
conservative (the true region is larger: trajectories may leave a level set and come
back); the tests check it against the second method, closed-loop simulation from the
boundary of ``Omega_rho*``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uam_common.angles import wrap_angles
from uam_control.laws.gravity.tvlqr import dynamics

__all__ = ["CatchRegion", "estimate_catch_region", "simulate_catch_region", "caught",
           "lyapunov_rate", "lyapunov_rates"]


@dataclass(frozen=True)
class CatchRegion:
    """``{dx : dx^T P dx <= rho}``.

    Attributes
    ----------
    P : ndarray, shape (4, 4)
        Lyapunov matrix (rad^-2, (rad/s)^-2 blocks, scaled by the LQR cost).
    rho : float
        Level of the sublevel set.
    samples : int
        How many states the estimate looked at (0: given, not estimated).
    """

    P: np.ndarray
    rho: float
    samples: int = 0

    def value(self, dx) -> float:
        """``V(dx) = dx^T P dx`` of an error ``dx`` (shape (4,), wrapped angles)."""
        dx = np.asarray(dx, dtype=float)
        return float(dx @ self.P @ dx)

    def contains(self, dx, fraction: float = 1.0) -> bool:
        """Whether ``V(dx) <= fraction * rho`` (False for a non-finite ``dx``)."""
        v = self.value(dx)
        return bool(np.isfinite(v) and v <= fraction * self.rho)


def _closed_loop_rates(model, actuated: int, dx, u) -> np.ndarray:
    """``d(dx)/dt`` at ``x* + dx`` (shape (N, 4)) under motor torques ``u`` (N,), from
    :func:`~uam_control.laws.gravity.tvlqr.dynamics` (the closed form, vectorized)."""
    tau = np.zeros((len(dx), 2))
    tau[:, int(actuated)] = u
    return dynamics(model, dx + np.array([np.pi, 0.0, 0.0, 0.0]), tau)


def lyapunov_rates(model, actuated: int, K, P, effort_limit: float, dx) -> np.ndarray:
    """``dV/dt`` at ``x* + dx`` under ``u = clip(-K dx)`` on the nonlinear arm, for many
    errors at once (``dx`` shape (N, 4) about the upright ``(pi, 0, 0, 0)``; returns
    shape (N,))."""
    dx = np.atleast_2d(np.asarray(dx, dtype=float))
    u = np.clip(-dx @ np.asarray(K, dtype=float), -effort_limit, effort_limit)
    xdot = _closed_loop_rates(model, actuated, dx, u)
    return 2.0 * np.einsum("ni,ij,nj->n", dx, P, xdot)


def caught(model, actuated: int, K, effort_limit: float, dx, horizon: float = 3.0,
           dt: float = 0.002, tolerance: float = 1e-2) -> np.ndarray:
    """Whether the clipped LQR brings each error ``dx`` (shape (N, 4)) back to the
    upright: RK4 at ``dt`` (the torque held over each step, as the simulator does) for
    ``horizon`` s, then every wrapped error within ``tolerance`` (rad, rad/s). Returns
    shape (N,) bool."""
    x = np.atleast_2d(np.asarray(dx, dtype=float)).copy()
    K = np.asarray(K, dtype=float)

    def wrapped(e):
        e = e.copy()
        e[:, :2] = wrap_angles(e[:, :2])
        return e

    def rhs(e, u):
        return _closed_loop_rates(model, actuated, e, u)

    for _ in range(int(round(horizon / dt))):
        u = np.clip(-wrapped(x) @ K, -effort_limit, effort_limit)
        k1 = rhs(x, u)
        k2 = rhs(x + 0.5 * dt * k1, u)
        k3 = rhs(x + 0.5 * dt * k2, u)
        k4 = rhs(x + dt * k3, u)
        x = x + dt / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
        x[~np.isfinite(x).all(axis=1)] = np.inf       # diverged: stays failed
    e = wrapped(np.where(np.isfinite(x), x, 1e9))
    return np.all(np.abs(e) <= tolerance, axis=1)


def lyapunov_rate(model, actuated: int, K, P, effort_limit: float, dx) -> float:
    """:func:`lyapunov_rates` of one error ``dx``, shape (4,)."""
    return float(lyapunov_rates(model, actuated, K, P, effort_limit, dx)[0])


def estimate_catch_region(model, actuated: int, K, P, effort_limit: float,
                          directions: int = 20000, levels: int = 160, decades: float = 8.0,
                          rho_max: float | None = None, seed: int = 0) -> CatchRegion:
    """The sampled estimate ``rho*`` of the largest sublevel set of ``V`` on which it
    decreases (module docstring).

    Along each of ``directions`` rays from the upright (uniform on the ellipsoids of
    ``V``), ``dV/dt`` is evaluated on ``levels`` log-spaced levels of ``V`` over
    ``decades`` below ``rho_max``; a ray is verified up to the level below its first
    ``dV/dt >= 0``, and ``rho*`` is the least of those. (The decades are many because
    ``P`` can be very anisotropic: with a large torque weight a level that is tiny in
    ``q1`` still holds large velocity errors.)

    Parameters
    ----------
    model : RRModel
        The controller's model of the arm.
    actuated : {0, 1}
    K : array, shape (4,)
        LQR gain of ``u = -K dx``.
    P : array, shape (4, 4)
        Its Riccati solution.
    effort_limit : float
        N m, the motor's bound (the clipped law is the one analysed).
    directions, levels : int
        The sampling (the level resolution is ``10 ** (decades / levels)``, 12 % by
        default).
    decades : float
        How far below ``rho_max`` the levels start (powers of ten).
    rho_max : float, optional
        Largest level looked at (default: the level of a 1 rad error in ``q1`` alone,
        far beyond any region the LQR catches).
    seed : int
        Seed of the (deterministic) direction generator.
    """
    P = np.asarray(P, dtype=float)
    L = np.linalg.cholesky(P)                       # P = L L^T
    if rho_max is None:
        rho_max = float(P[0, 0])
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((directions, 4))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = np.linalg.solve(L.T, d.T).T               # V(ray) = 1
    grid = rho_max * np.logspace(-float(decades), 0.0, levels)
    verified = np.full(directions, rho_max)
    open_rays = np.ones(directions, dtype=bool)
    below = 0.0
    for level in grid:
        index = np.flatnonzero(open_rays)
        if index.size == 0:
            break
        rates = lyapunov_rates(model, actuated, K, P, effort_limit,
                               rays[index] * np.sqrt(level))
        failed = index[rates >= 0.0]
        verified[failed] = below
        open_rays[failed] = False
        below = level
    return CatchRegion(P=P, rho=float(verified.min()), samples=int(directions * levels))


def simulate_catch_region(model, actuated: int, K, P, effort_limit: float,
                          lower: float, directions: int = 128, levels: int = 24,
                          decades: float = 2.0, horizon: float = 2.5, seed: int = 0,
                          dt: float = 0.002) -> CatchRegion:
    """The second estimate: the largest sublevel set of ``V`` all of whose sampled
    states the clipped LQR is seen to bring back (:func:`caught`, on the nonlinear arm).

    Along ``directions`` rays (uniform on the ellipsoids of ``V``), states on ``levels``
    log-spaced levels from ``lower`` (a level known to be caught, e.g. the Lyapunov
    estimate) up ``decades`` powers of ten are simulated; a ray holds up to the level
    below its first miss, and the estimate is the least over the rays. Less conservative
    than the Lyapunov estimate (a trajectory may leave a level set and come back), and
    an estimate only: between the rays and levels sampled, states may be missed, so
    the catch test takes a fraction of it.
    """
    P = np.asarray(P, dtype=float)
    L = np.linalg.cholesky(P)
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((directions, 4))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = np.linalg.solve(L.T, d.T).T
    grid = float(lower) * np.logspace(0.0, float(decades), levels)
    states = (rays[:, None, :] * np.sqrt(grid)[None, :, None]).reshape(-1, 4)
    ok = caught(model, actuated, K, effort_limit, states, horizon, dt).reshape(
        directions, levels)
    verified = np.full(directions, grid[-1])
    for i in range(directions):
        misses = np.flatnonzero(~ok[i])
        if misses.size:
            # (a miss at the first level: the Lyapunov one, certified, still holds)
            verified[i] = grid[misses[0] - 1] if misses[0] > 0 else grid[0]
    return CatchRegion(P=P, rho=float(verified.min()), samples=int(directions * levels))
