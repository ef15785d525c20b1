"""Offline swing-up trajectory of the Pendubot or the Acrobot, optimized for the leaderboard.

Issue 16's swing-up plan: hanging at rest to the upright ``(pi, 0, 0, 0)`` at rest, the
torque of the one motor a smooth function of time, chosen to maximize the RealAI Gym
Real AI Score of the tracked run (:class:`~uam_control.laws.gravity.tvlqr.TrajectoryTracking`,
then the upright LQR).

Method: direct multiple shooting. The torque is a clamped cubic B-spline in normalized
time ``s = t / T`` with ``n_coef`` uniform coefficients; the last two are 0, so the plan
ends with zero torque *and* zero torque rate, which is what the balance applies at the
upright (no step at the hand-over, which the smoothness criterion would charge). The
spline's convex-hull property turns box bounds on the coefficients into ``|u(t)| <=
effort_limit - margin``, the margin leaving the TVLQR authority. The state follows the
leaderboard's own discrete dynamics (RK4, torque held per step,
:func:`~uam_control.laws.gravity.tvlqr.simulate`), so on the nominal model the tracked
run reproduces the plan to rounding and the feedback is zero. The horizon is cut into
``n_segments`` shooting segments (:class:`_Shooting` says why); SLSQP (scipy) minimizes
the cost under the equality constraints that the segments join and the last ends at
the upright, with exact gradients from an adjoint pass through the RK4 Jacobians of
:func:`~uam_control.laws.gravity.tvlqr.rk4_jacobians`. Why a spline rather than a torque
per step (collocation, iLQR): a dozen smooth parameters is what the smoothness term
rewards anyway, it keeps SLSQP's dense QP small, and the plan is dynamically exact on
the 2 ms grid by construction.

Two stages: (1) the duration ``T`` is a variable too, on a coarse grid (10 ms at the
starting duration) whose steps ``h = T / N`` scale with it (``dF/dh`` is in the
adjoint); (2) ``T`` is rounded to the 2 ms grid, the segments re-joined and the
coefficients re-optimized with ``h = 2 ms`` exactly for a few iterations. After each
stage a few minimum-norm Newton steps close the defects to rounding, and the returned
plan is one RK4 run from rest under the final torques.

The cost is the score's own expression (v2 by default, or v1) of smooth surrogates of
the leaderboard's criteria over the plan (the balance adds nothing on the nominal
model):

* swing-up time: the last crossing of the success height, interpolated between
  samples (the leaderboard takes the next sample, <= 2 ms later);
* energy ``sum |dq_a u|`` and integrated torque with ``|z| ~ sqrt(z^2 + eps^2) - eps``;
  the peak torque (v1 only) as a soft maximum;
* torque cost ``h sum u^2``, velocity cost ``h sum |q'|^2``;
* smoothness ``std(diff(u))`` over the leaderboard's 5000 steps, the plan's steps
  rescaled to 2 ms in stage 1 (``sum d^2`` scales as ``2 ms / h``).

Deterministic: every start is zero torque with the segment nodes on the straight line
from rest to the upright, at each of a fixed list of durations (a local method keeps
the basin it starts in: which way the arm winds up, how many swings); the best
feasible one is refined.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BSpline
from scipy.optimize import minimize

from uam_control.laws.gravity.lqr_balance import UPRIGHT
from uam_control.laws.gravity.tvlqr import rk4_jacobians, simulate

__all__ = ["SwingUpTrajectory", "optimize_swingup", "surrogate_criteria",
           "DEFAULT_DURATIONS", "LEADERBOARD_STEPS"]

#: s: the leaderboard's step, and its number of steps in the 10 s run.
DT = 0.002
LEADERBOARD_STEPS = 5000
#: The cost is multiplied by this for SLSQP (see ``_Shooting.solve``).
COST_SCALE = 10.0
#: Starting durations (s) per actuated joint. In trials (stage 1 from 1.5 .. 3 s) the
#: starts fell into a few basins; these two each reach the best one found, so either
#: alone would do and the pair guards against a start going astray.
DEFAULT_DURATIONS = {0: (2.0, 2.4), 1: (1.6, 2.0)}

# The leaderboard's weights (uam_experiments.leaderboard_score, which the control core does
# not import; the tests check that they agree).
V2_NORMALIZE = {"swingup_time": 20.0, "energy": 60.0, "tau_cost": 20.0,
                "tau_smoothness": 0.1, "velocity_cost": 400.0}
V1_WEIGHTS = {"swingup_time": 0.2, "max_tau": 0.1, "energy": 0.1, "integ_tau": 0.1,
              "tau_cost": 0.1, "tau_smoothness": 0.2, "velocity_cost": 0.2}
V1_NORMALIZE = {"swingup_time": 10.0, "max_tau": 6.0, "energy": 100.0, "integ_tau": 60.0,
                "tau_cost": 360.0, "tau_smoothness": 12.0, "velocity_cost": 1000.0}


@dataclass
class SwingUpTrajectory:
    """An optimized swing-up on the 2 ms grid.

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        s, from 0.
    x : ndarray, shape (N + 1, 4)
        ``(q1, q2, q1', q2')``, rad and rad/s; ``x[0] = 0`` (hanging at rest), ``x[N]``
        at the upright.
    u : ndarray, shape (N + 1,)
        Torque on the actuated joint held over each step, N m; ``u[N] = 0``.
    actuated : int
        0 (Pendubot) or 1 (Acrobot).
    objective : str
        ``"v2"`` or ``"v1"``: the score whose expression was minimized.
    coefficients : ndarray, shape (n_coef,)
        The torque spline's coefficients (N m), the last two 0.
    cost : float
        That expression (``1 - score`` of the plan's surrogates).
    criteria : dict
        The surrogates at the optimum (SI units).
    terminal_error : float
        ``max |x_N - upright|`` (angles wrapped), rad or rad/s.
    duration : float
        ``t[-1]``, s.
    elapsed : float
        Wall time of the optimization, s.
    history : list of dict
        Per start: duration guess, optimized duration, cost, feasibility, SLSQP
        iterations and evaluations; then stage 2's cost, iterations and defect.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    actuated: int
    objective: str
    coefficients: np.ndarray
    cost: float
    criteria: dict
    terminal_error: float
    duration: float
    elapsed: float
    history: list = field(default_factory=list)


def _basis(n_coef: int, s) -> np.ndarray:
    """Clamped uniform cubic B-spline basis on [0, 1] at ``s`` (M,), shape (M, n_coef)."""
    inner = np.linspace(0.0, 1.0, n_coef - 2)
    knots = np.concatenate([[0.0] * 3, inner, [1.0] * 3])
    return BSpline.design_matrix(np.clip(s, 0.0, 1.0), knots, 3).toarray()


def surrogate_criteria(X, U, h, actuated: int, l1: float, l2: float, eps: float = 1e-4,
                       beta: float = 20.0):
    """The smooth criteria of the module docstring and their gradients.

    Parameters
    ----------
    X : ndarray, shape (N + 1, 4)
    U : ndarray, shape (N + 1,)
        N m, ``U[N]`` the torque after the plan (0).
    h : float
        Step, s.
    l1, l2 : float
        Link lengths, m (the success height is ``0.9 (l1 + l2)``).
    eps : float
        J, the smoothing of ``|.|`` in the energy; ``beta`` (1/(N m)) the soft maximum's.

    Returns
    -------
    values : dict
        Criterion -> float.
    grads : dict
        Criterion -> ``(dX (N+1, 4), dU (N+1,), dh float)``.
    """
    N = len(X) - 1
    a = int(actuated)
    q1, q12 = X[:, 0], X[:, 0] + X[:, 1]
    vals, grads = {}, {}
    zX = lambda: np.zeros_like(X)                                  # noqa: E731
    # Swing-up time: last crossing of the height, linear between samples.
    thr = 0.9 * (l1 + l2)
    y = -l1 * np.cos(q1) - l2 * np.cos(q12)
    gX = zX()
    below = np.nonzero(y <= thr)[0]
    if len(below) and below[-1] == N:           # not up at the end: the whole plan
        vals["swingup_time"], g_h = h * N, float(N)
    else:
        k = int(below[-1]) if len(below) else 0
        dy = y[k + 1] - y[k]
        frac = (thr - y[k]) / dy if len(below) else 0.0
        vals["swingup_time"], g_h = h * (k + frac), k + frac
        if len(below):
            for i, dfr in ((k, (thr - y[k + 1]) / dy ** 2), (k + 1, -(thr - y[k]) / dy ** 2)):
                s1, s12 = math.sin(X[i, 0]), math.sin(X[i, 0] + X[i, 1])
                gX[i, 0] += h * dfr * (l1 * s1 + l2 * s12)
                gX[i, 1] += h * dfr * l2 * s12
    grads["swingup_time"] = (gX, np.zeros(N + 1), g_h)
    # Energy.
    dq = np.diff(X[:, a])
    z = dq * U[:-1]
    r = np.sqrt(z * z + eps * eps)
    vals["energy"] = float(np.sum(r - eps))
    w = z / r
    gX, gU = zX(), np.zeros(N + 1)
    gU[:-1] = w * dq
    gX[1:, a] += w * U[:-1]
    gX[:-1, a] -= w * U[:-1]
    grads["energy"] = (gX, gU, 0.0)
    # Torque cost and integrated torque.
    u = U[:-1]
    vals["tau_cost"] = float(h * np.sum(u * u))
    gU = np.zeros(N + 1)
    gU[:-1] = 2.0 * h * u
    grads["tau_cost"] = (zX(), gU, float(np.sum(u * u)))
    ra = np.sqrt(u * u + eps * eps)
    vals["integ_tau"] = float(h * np.sum(ra - eps))
    gU = np.zeros(N + 1)
    gU[:-1] = h * u / ra
    grads["integ_tau"] = (zX(), gU, float(np.sum(ra - eps)))
    # Soft maximum of |u| (v1 only).
    ua = np.sqrt(U * U + eps * eps)
    m = ua.max()
    ex = np.exp(beta * (ua - m))
    vals["max_tau"] = float(m + math.log(ex.sum()) / beta)
    grads["max_tau"] = (zX(), ex / ex.sum() * U / ua, 0.0)
    # Smoothness over the leaderboard's steps.
    d = np.diff(U)
    M, scale = float(LEADERBOARD_STEPS), DT / h
    mean = (U[-1] - U[0]) / M
    var = max(scale * float(d @ d) / M - mean * mean, 1e-18)
    sig = math.sqrt(var)
    vals["tau_smoothness"] = sig
    gd = scale * d / (M * sig)
    gU = np.zeros(N + 1)
    gU[1:] += gd
    gU[:-1] -= gd
    gU[0] += mean / (M * sig)
    gU[-1] -= mean / (M * sig)
    grads["tau_smoothness"] = (zX(), gU, -scale * float(d @ d) / (M * h * 2.0 * sig))
    # Velocity cost.
    v = X[:-1, 2:]
    vals["velocity_cost"] = float(h * np.sum(v * v))
    gX = zX()
    gX[:-1, 2:] = 2.0 * h * v
    grads["velocity_cost"] = (gX, np.zeros(N + 1), float(np.sum(v * v)))
    return vals, grads


def _objective(values: dict, objective: str):
    """``1 - score`` of the surrogates and its weight on each criterion."""
    if objective == "v2":
        weights, cost = {}, 0.0
        for k, n in V2_NORMALIZE.items():
            th = math.tanh(math.pi * values[k] / n)
            cost += th / 5.0
            weights[k] = math.pi / n * (1.0 - th * th) / 5.0
        return cost, weights
    if objective == "v1":
        weights = {k: w / V1_NORMALIZE[k] for k, w in V1_WEIGHTS.items()}
        return sum(weights[k] * values[k] for k in weights), weights
    raise ValueError(f"objective: 'v1' or 'v2', got {objective!r}")


def _terminal(x, goal):
    """``x - goal`` with the angles wrapped, shape (4,): any upright will do."""
    e = x - goal
    e[:2] = (e[:2] + math.pi) % (2.0 * math.pi) - math.pi
    return e


class _Shooting:
    """Cost, defects and their exact gradients of one multiple-shooting problem.

    ``p = (c, s_1 .. s_{M-1}, T)``: the free spline coefficients (``n_coef - 2``), the
    states (4 each) at the starts of segments 1 .. M-1 (segment 0 starts at ``x0``) and,
    in stage 1 (``n_steps`` given rather than ``step``), the duration (s). The equality
    constraints are the segments' defects ``x_end,i - s_{i+1}`` and, for the last one,
    ``x_N - upright`` (angles wrapped). Splitting the horizon is what makes the problem
    solvable: the arm is chaotic and the upright unstable, so the state after 2 s depends
    on the first torques with gains in the hundreds (single shooting stalls), while over
    a fraction of a second the map is mild. At a solution the segments join and the plan
    is one RK4 solution. One evaluation per ``p``, cached: SLSQP asks separately.
    """

    def __init__(self, model, actuated, x0, goal, n_coef, objective, l2, n_segments,
                 n_steps=None, step=None, duration=None):
        self.model, self.a, self.x0, self.goal = model, int(actuated), x0, goal
        self.n_coef, self.objective, self.l2 = n_coef, objective, l2
        self.free_duration = step is None
        self.N = int(n_steps) if self.free_duration else int(round(duration / step))
        self.step, self.M = step, int(n_segments)
        self.edges = [int(round(i * self.N / self.M)) for i in range(self.M + 1)]
        self.P = n_coef - 2
        s = np.arange(self.N + 1) / self.N
        self.S = _basis(n_coef, s)[:, : self.P]                 # last two coefficients 0
        self._key, self._out = None, None

    def split(self, p):
        """``(c, starts (M, 4), h)`` of ``p``."""
        p = np.asarray(p, dtype=float)
        c = p[: self.P]
        starts = np.vstack([self.x0, p[self.P: self.P + 4 * (self.M - 1)].reshape(-1, 4)])
        h = float(p[-1]) / self.N if self.free_duration else self.step
        return c, starts, h

    def evaluate(self, p):
        """``(cost, dcost/dp, defects (4M,), ddefects/dp (4M, len(p)), X (N+1, 4),
        U (N+1,), h, criteria)`` at ``p``; X is the stitched trajectory (segment i's
        states, row ``edges[i]`` its node), U in N m, h in s."""
        key = np.asarray(p, dtype=float).tobytes()
        if key == self._key:
            return self._out
        c, starts, h = self.split(p)
        N, M, P, e = self.N, self.M, self.P, self.edges
        U = self.S @ c
        X = np.empty((N + 1, 4))                  # stitched: row e_i is the node s_i
        defects = np.empty((M, 4))
        for i in range(M):
            seg = simulate(self.model, starts[i], U[e[i]: e[i + 1]], h, self.a)
            X[e[i]: e[i + 1]] = seg[:-1]
            nxt = starts[i + 1] if i + 1 < M else self.goal
            defects[i] = seg[-1] - nxt
            if i + 1 == M:
                X[N] = seg[-1]
                defects[i, :2] = (defects[i, :2] + math.pi) % (2.0 * math.pi) - math.pi
        vals, grads = surrogate_criteria(X, U, h, self.a, self.model.l1, self.l2)
        cost, weights = _objective(vals, self.objective)
        gX = sum(weights[k] * grads[k][0] for k in weights)
        gU = sum(weights[k] * grads[k][1] for k in weights)
        gh = sum(weights[k] * grads[k][2] for k in weights)
        A, B, C = rk4_jacobians(self.model, X[:-1], U[:-1], h, self.a, with_dt=True)
        AT = np.ascontiguousarray(np.transpose(A, (0, 2, 1)))
        # Adjoint pass per segment, five seeds: the cost and the segment's four defects.
        n_var = len(np.asarray(p))
        grad = np.zeros(n_var)
        jac = np.zeros((4 * M, n_var))
        du = np.zeros((N + 1, 5))
        du[N, 0] = gU[N]
        dh = np.zeros(5)
        dh[0] = gh
        for i in range(M - 1, -1, -1):
            lam = np.zeros((4, 5))
            lam[:, 1:] = np.eye(4)
            if i + 1 == M:
                lam[:, 0] = gX[N]
            dh_seg = np.zeros(4)
            for k in range(e[i + 1] - 1, e[i] - 1, -1):
                du[k] = B[k] @ lam
                du[k, 0] += gU[k]
                step_h = C[k] @ lam
                dh[0] += step_h[0]
                dh_seg += step_h[1:]
                lam = AT[k] @ lam
                lam[:, 0] += gX[k]
            rows = slice(4 * i, 4 * i + 4)
            jac[rows, :P] = (self.S[e[i]: e[i + 1]].T @ du[e[i]: e[i + 1], 1:]).T
            if i > 0:
                cols = slice(P + 4 * (i - 1), P + 4 * i)
                grad[cols] = lam[:, 0]
                jac[rows, cols] = lam[:, 1:].T
            if i + 1 < M:
                jac[rows, P + 4 * i: P + 4 * i + 4] = -np.eye(4)
            if self.free_duration:
                jac[rows, -1] = dh_seg / N
        grad[:P] = self.S.T @ du[:, 0]
        if self.free_duration:
            grad[-1] = dh[0] / N
        self._key = key
        self._out = (cost, grad, defects.reshape(-1), jac, X, U, h, vals)
        return self._out

    def solve(self, p0, bounds, maxiter):
        """SLSQP from ``p0``; the ``scipy.optimize.OptimizeResult``."""
        # The cost is scaled up so that SLSQP's merit function does not let the defects
        # dominate it (fewer iterations in trials; the optimum is the same).
        def cost(p):
            out = self.evaluate(p)
            return COST_SCALE * out[0], COST_SCALE * out[1]

        return minimize(cost, p0, jac=True, method="SLSQP",
                        bounds=bounds,
                        constraints=[{"type": "eq", "fun": lambda p: self.evaluate(p)[2],
                                      "jac": lambda p: self.evaluate(p)[3]}],
                        options={"maxiter": maxiter, "ftol": 1e-10})


def _bounds(prob, bound, duration=None):
    """Coefficients within ``+-bound`` (N m); nodes loosely (they only help SLSQP's QP)."""
    node = [(-4.0 * math.pi, 4.0 * math.pi)] * 2 + [(-40.0, 40.0)] * 2
    out = [(-bound, bound)] * prob.P + node * (prob.M - 1)
    return out + ([(0.5 * duration, 2.0 * duration)] if prob.free_duration else [])


def _polish(prob, p, bounds, iterations=8, tol=1e-12):
    """Minimum-norm Newton steps on the defects alone: SLSQP stops at ~1e-6, and the plan
    should join up to rounding so that one RK4 run from ``x0`` reproduces it."""
    lo, hi = np.array(bounds).T
    for _ in range(iterations):
        _, _, d, J = prob.evaluate(p)[:4]
        if np.abs(d).max() < tol:
            break
        p = np.clip(p - J.T @ np.linalg.solve(J @ J.T, d), lo, hi)
    return p


def _nodes_at(prob, t, X):
    """States at ``prob``'s segment starts, linearly interpolated from samples ``(t, X)``."""
    times = np.array(prob.edges[1:-1]) * prob.step
    return np.column_stack([np.interp(times, t, X[:, j]) for j in range(4)]).reshape(-1)


def optimize_swingup(model, actuated: int, effort_limit: float = 6.0, margin: float = 0.5,
                     objective: str = "v2", l2: float = 0.3, durations=None,
                     n_coef: int = 16, n_segments: int = 8, coarse_step: float = 0.01,
                     maxiter: int = 300, refine_iter: int = 30,
                     tol: float = 1e-6) -> SwingUpTrajectory:
    """Optimize the swing-up (module docstring) from rest hanging; the plan on the 2 ms grid.

    Parameters
    ----------
    model : RRModel
        Controller's model.
    actuated : {0, 1}
        The motor's joint (0: Pendubot, 1: Acrobot).
    effort_limit, margin : float
        N m; the plan keeps ``|u| <= effort_limit - margin``.
    objective : {"v2", "v1"}
        Which score's expression to minimize.
    l2 : float
        Length of link 2, m (the end effector's height).
    durations : sequence of float, optional
        Starting durations (s), one start each; :data:`DEFAULT_DURATIONS` by default.
    n_coef : int
        Spline coefficients (the last two fixed at 0).
    n_segments : int
        Shooting segments.
    coarse_step : float
        s, the RK4 step of stage 1 (at its starting duration).
    maxiter : int
        SLSQP iterations per start (stage 1).
    refine_iter : int
        SLSQP iterations of stage 2 (each evaluation costs ``coarse_step / 2 ms`` times
        more, and stage 2 only corrects for the finer grid, so few).
    tol : float
        Largest terminal error (rad, rad/s) of the re-simulated plan.

    Returns
    -------
    SwingUpTrajectory

    Raises
    ------
    RuntimeError
        No start reached the upright, or the refined plan misses it by more than ``tol``.
    """
    start = _time.perf_counter()
    a = int(actuated)
    x0 = np.zeros(4)
    goal = UPRIGHT.copy()
    bound = float(effort_limit) - float(margin)
    durations = DEFAULT_DURATIONS[a] if durations is None else tuple(durations)
    history, best = [], None
    for T0 in durations:
        # Stage 1 from zero torque and nodes on the straight line to the upright: the
        # optimizer finds its own pumping, the line only gives the nodes somewhere to go.
        n = int(round(T0 / coarse_step))
        prob = _Shooting(model, a, x0, goal, n_coef, objective, l2, n_segments, n_steps=n)
        w = np.array(prob.edges[1:-1]) / n
        nodes = np.column_stack([math.pi * w, 0 * w, math.pi / T0 + 0 * w, 0 * w])
        p0 = np.concatenate([np.zeros(prob.P), nodes.reshape(-1), [T0]])
        bounds = _bounds(prob, bound, T0)
        res = prob.solve(p0, bounds, maxiter)
        p = _polish(prob, res.x, bounds)
        cost, _, d, _, X, _, h, _ = prob.evaluate(p)
        feasible = float(np.abs(d).max()) < 1e-6
        history.append({"duration_guess": T0, "duration": float(p[-1]), "cost": float(cost),
                        "feasible": feasible, "iterations": int(res.nit),
                        "evaluations": int(res.nfev)})
        if feasible and (best is None or cost < best[0]):
            best = (cost, p, np.arange(len(X)) * h, X)
    if best is None:
        raise RuntimeError(f"swing-up optimization found no feasible plan: {history}")
    # Stage 2: on the 2 ms grid, the duration rounded to it.
    _, p1, t1, X1 = best
    prob = _Shooting(model, a, x0, goal, n_coef, objective, l2, n_segments, step=DT,
                     duration=round(float(p1[-1]) / DT) * DT)
    bounds = _bounds(prob, bound)
    p = _polish(prob, np.concatenate([p1[: prob.P], _nodes_at(prob, t1, X1)]), bounds)
    res = prob.solve(p, bounds, refine_iter)
    p = _polish(prob, res.x, bounds)
    cost, _, d, _, _, U, _, _ = prob.evaluate(p)
    history.append({"stage": 2, "cost": float(cost), "iterations": int(res.nit),
                    "evaluations": int(res.nfev), "defect": float(np.abs(d).max())})
    # The plan is one RK4 run from x0 under U: the tracked run starts there.
    X = simulate(model, x0, U[:-1], DT, a)
    err = float(np.abs(_terminal(X[-1], goal)).max())
    if err > tol:
        raise RuntimeError(f"swing-up refinement missed the upright by {err:.2e}: {history}")
    vals, _ = surrogate_criteria(X, U, DT, a, model.l1, l2)
    N = len(U) - 1
    return SwingUpTrajectory(t=np.arange(N + 1) * DT, x=X, u=U, actuated=a,
                             objective=objective,
                             coefficients=np.concatenate([p[: prob.P], [0.0, 0.0]]),
                             cost=_objective(vals, objective)[0], criteria=vals,
                             terminal_error=err, duration=N * DT,
                             elapsed=_time.perf_counter() - start, history=history)
