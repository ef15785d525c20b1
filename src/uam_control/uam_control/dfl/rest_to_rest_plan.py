"""Rest-to-rest trajectory planning on the flat outputs (Sect. VI-A, ERRATA 8), no rclpy.

Each output ``z_i(t)``, ``t in [0, T]``, is a degree-11 polynomial meeting twelve
boundary conditions: ``z, z', ..., z^(5)`` at both ends, computed from the rest states
and the chosen compensator end values ``xi = (xi1, xi1', xi1'', xi1''')`` (ERRATA 8):

    z = z(q),  z' = 0,  z'' = xi1 e4,  z''' = xi1' e4,
    z'''' = xi1'' e4 - xi1^2 t34/(k4 - lambda34) n4,
    z''''' = xi1''' e4 - 4 xi1 xi1' t34/(k4 - lambda34) n4.

The plan is then checked on a dense grid for the regularity conditions (17): ``xi1`` keeps
its sign and stays away from 0 (``xi1^2 = |z''|^2``) and ``c34 = cos(q4)`` stays away
from 0 (q4 relative); failures raise :class:`PlanError` naming the condition and the time.
The joint trajectory, compensator state, input ``a`` and effort of the plan follow from
the inverse flatness map (ERRATA 7) and the linearizing input with ``v = z_d^(6)``.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from .flat_outputs import XYRRFlatness

__all__ = ["PlanError", "RestToRestPlan", "plan_rest_to_rest", "search_rest_to_rest",
           "DEFAULT_XI_START", "DEFAULT_XI_GOAL", "DEFAULT_XI1_SEARCH"]

#: Default compensator values at t = 0 and t = T: ERRATA 9's choice for the paper's
#: example (xi1 = 0.4 m/s^2 at the start, 0.2 m/s^2 at the goal, higher derivatives 0).
#: It reproduces the paper's +360 degree turn of the last two links.
DEFAULT_XI_START = (0.4, 0.0, 0.0, 0.0)
DEFAULT_XI_GOAL = (0.2, 0.0, 0.0, 0.0)

_TWO_PI = 2.0 * math.pi


class PlanError(ValueError):
    """A plan was refused.

    Attributes
    ----------
    parameter : str
        The argument or condition at fault (``"duration"``, ``"xi_start"``,
        ``"regularity.xi1"``, ``"regularity.c34"``, ``"effort_limit"``, ...).
    time : float or None
        Plan time (s) where the condition fails, when it is a condition along the path.
    """

    def __init__(self, parameter: str, message: str, time: float | None = None):
        where = f" at t = {time:.6g} s" if time is not None else ""
        super().__init__(f"{parameter}: {message}{where}")
        self.parameter = parameter
        self.time = time


def _vector(name, value, n):
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise PlanError(name, f"must be {n} numbers, got {value!r}") from None
    if arr.size != n:
        raise PlanError(name, f"must have length {n}, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise PlanError(name, f"must be finite, got {arr.tolist()}")
    return arr


@dataclass
class RestToRestPlan:
    """A planned rest-to-rest motion; build it with :func:`plan_rest_to_rest`.

    Attributes
    ----------
    q_start, q_goal : ndarray, shape (4,)
        Joint rest configurations (m, m, rad, rad; q4 relative).
    duration : float
        T (s).
    xi_start, xi_goal : ndarray, shape (4,)
        Compensator values at 0 and T.
    coefficients : ndarray, shape (2, 12)
        ``z_i(t) = sum_k coefficients[i, k] (t/T)^k``.
    xi1_sign, c34_sign : float
        Branches of the inverse flatness map along the plan (+-1).
    report : dict
        Checks and sizes measured on the grid (see :func:`plan_rest_to_rest`).
    """

    model: object
    q_start: np.ndarray
    q_goal: np.ndarray
    duration: float
    xi_start: np.ndarray
    xi_goal: np.ndarray
    coefficients: np.ndarray
    xi1_sign: float
    c34_sign: float
    report: dict = field(default_factory=dict)

    def __post_init__(self):
        self._flat = XYRRFlatness(self.model)
        T = float(self.duration)
        # Derivative coefficients in *time* (already divided by T^j), highest power first,
        # as plain floats: Horner on lists is the cheapest evaluation in the hot path.
        self._horner = []
        for i in range(2):
            rows = []
            c = [float(v) for v in self.coefficients[i]]
            for j in range(7):
                scale = T ** (-j)
                d = [c[k] * math.perm(k, j) * scale for k in range(j, 12)]
                rows.append(d[::-1])
            self._horner.append(rows)
        # The same as one matrix: row k holds the s^k coefficients of the 14 outputs
        # z_i^(j) (column 2 j + i), for evaluating several times with one product.
        P = np.zeros((12, 14))
        for i in range(2):
            for j in range(7):
                d = self._horner[i][j][::-1]
                P[:len(d), 2 * j + i] = d
        self._P = P
        self._powers = np.arange(12.0)
        self._grid_t: list = []
        self._grid_th4: list = []

    # ---------------------------------------------------------------- flat outputs
    def flat_scalar(self, t: float, clamp: bool = True):
        """``z_d^(j)(t)``, j = 0..6, as 14 floats ``(z1, z2, z1', z2', ..., z1^(6), z2^(6))``.

        ``t`` is clamped to ``[0, T]`` unless ``clamp`` is False (then the polynomials
        are extrapolated, which the tracking law's one-period prediction uses when T is
        not a multiple of its period).
        """
        T = self.duration
        if clamp:
            s = 0.0 if t <= 0.0 else (1.0 if t >= T else t / T)
        else:
            s = t / T
        out = [0.0] * 14
        for i in range(2):
            rows = self._horner[i]
            for j in range(7):
                acc = 0.0
                for c in rows[j]:
                    acc = acc * s + c
                out[2 * j + i] = acc
        return out

    def flat_rows(self, t) -> np.ndarray:
        """``z_d^(j)`` at a few times, *extrapolated* outside [0, T] (hot path).

        Parameters
        ----------
        t : array_like, shape (K,)

        Returns
        -------
        ndarray, shape (K, 14)
            Row k is ``(z1, z2, z1', z2', ..., z1^(6), z2^(6))`` at ``t[k]``.
        """
        s = np.asarray(t, dtype=float) / self.duration
        return np.power.outer(s, self._powers) @ self._P

    def flat(self, t) -> np.ndarray:
        """``z_d^(j)(t)`` for an array of times.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times (s), clamped to ``[0, T]``.

        Returns
        -------
        ndarray, shape (N, 7, 2)
            ``[k, j, i]`` is the j-th derivative of output i at ``t[k]``.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.clip(t / self.duration, 0.0, 1.0)
        out = np.empty((t.size, 7, 2))
        for i in range(2):
            for j in range(7):
                out[:, j, i] = np.polyval(self._horner[i][j], s)
        return out

    # ---------------------------------------------------------------- states and inputs
    def sample(self, t) -> dict:
        """Everything the plan implies, at an array of times (for checks and plots).

        Parameters
        ----------
        t : array_like, shape (N,)
            Times in ``[0, T]`` (s), any order and density.

        Returns
        -------
        dict of ndarray
            ``t`` (N,); ``z`` (N, 7, 2) flat outputs and derivatives; ``q``, ``qdot``
            (N, 4) joint coordinates, angles continuous and starting at ``q_start``;
            ``xi`` (N, 4) compensator state; ``a`` (N, 2) base acceleration (m/s^2);
            ``tau`` (N, 4) PFL effort (N) with the controller's model; ``c34`` (N,),
            ``psi`` (N,) regularity quantities.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        Z = self.flat(t)
        cols = [Z[:, j, i] for j in range(6) for i in range(2)]
        f = self._flat
        with np.errstate(all="ignore"):
            x, y, th3, th4, xd, yd, w3, w4, x0, x1, x2, x3 = f.inverse_abs(
                cols, self.xi1_sign, self.c34_sign)
            ax, ay, _, _, psi, cD = f.input_abs(th3, th4, w3, w4, x0, x1, x2, x3,
                                               Z[:, 6, 0], Z[:, 6, 1])
        # atan2 gives th4 mod 2 pi. A planned motion is anchored to the dense check grid
        # (any sample times work); while planning, the grid itself is unwrapped and anchored
        # to the start. th3 - th4 is continuous by construction (atan branch).
        D = th3 - th4
        if self._grid_t:
            ref = np.interp(t, self._grid_t, self._grid_th4)
            th4 = th4 + _TWO_PI * np.round((ref - th4) / _TWO_PI)
        else:
            th4 = np.unwrap(th4)
            th4s = self.q_start[2] + self.q_start[3]
            th4 = th4 + _TWO_PI * np.round((th4s - th4[0]) / _TWO_PI)
        th3 = th4 + D
        q = np.stack([x, y, th3, th4 - th3], axis=1)
        qdot = np.stack([xd, yd, w3, w4 - w3], axis=1)
        tx, ty = self.model.pfl_effort_xy(q[:, 2], q[:, 3], qdot[:, 0], qdot[:, 1],
                                          qdot[:, 2], qdot[:, 3], ax, ay)
        tau = np.stack([tx, ty, np.zeros_like(tx), np.zeros_like(tx)], axis=1)
        return dict(t=t, z=Z, q=q, qdot=qdot, xi=np.stack([x0, x1, x2, x3], axis=1),
                    a=np.stack([ax, ay], axis=1), tau=tau, c34=cD, psi=psi)

    def _th4_near(self, t: float, th4_raw: float) -> float:
        """Shift a raw atan2 angle by 2 pi k to the unwrapped grid value nearest t."""
        g = self._grid_t
        if not g:
            return th4_raw
        k = bisect.bisect_left(g, t)
        k = min(max(k, 0), len(g) - 1)
        ref = self._grid_th4[k]
        return th4_raw + _TWO_PI * round((ref - th4_raw) / _TWO_PI)

    def reference_scalar(self, t: float, Zd=None):
        """Plan joint position and velocity at one time (no input), fast path.

        Returns
        -------
        tuple
            ``(q, qdot)``: lists of 4 floats, angles continuous with the plan grid.
        """
        if Zd is None:
            Zd = self.flat_scalar(t)
        x, y, th3, th4, xd, yd, w3, w4 = self._flat.inverse_abs(
            Zd[:12], self.xi1_sign, self.c34_sign)[:8]
        th4c = self._th4_near(t, th4)
        th3 = th3 + (th4c - th4)
        return [x, y, th3, th4c - th3], [xd, yd, w3, w4 - w3]

    def state_scalar(self, t: float, Zd=None):
        """Plan state at one time, fast path.

        Parameters
        ----------
        t : float
            Plan time (s), clamped to [0, T].
        Zd : sequence of 14 floats, optional
            ``flat_scalar(t)`` if already computed.

        Returns
        -------
        tuple
            ``(q, qdot, xi, a)``: lists of 4, 4, 4 and 2 floats (joint coordinates;
            angles continuous with the plan grid).
        """
        if Zd is None:
            Zd = self.flat_scalar(t)
        f = self._flat
        x, y, th3, th4, xd, yd, w3, w4, x0, x1, x2, x3 = f.inverse_abs(
            Zd[:12], self.xi1_sign, self.c34_sign)
        th4c = self._th4_near(t, th4)
        th3 = th3 + (th4c - th4)
        ax, ay, _, _, _, _ = f.input_abs(th3, th4c, w3, w4, x0, x1, x2, x3, Zd[12], Zd[13])
        return ([x, y, th3, th4c - th3], [xd, yd, w3, w4 - w3], [x0, x1, x2, x3], [ax, ay])

    def state(self, t: float):
        """Plan state at one time as arrays.

        Returns
        -------
        q, qdot, xi : ndarray, shape (4,)
        a : ndarray, shape (2,)
            Base acceleration of the plan (m/s^2).
        """
        q, qd, xi, a = self.state_scalar(float(t))
        return np.array(q), np.array(qd), np.array(xi), np.array(a)

    def effort(self, t: float) -> np.ndarray:
        """PFL effort of the plan at time t (N), shape (4,), zero on passive joints."""
        q, qd, _, a = self.state_scalar(float(t))
        tx, ty = self.model.pfl_effort_xy(q[2], q[3], qd[0], qd[1], qd[2], qd[3], a[0], a[1])
        return np.array([tx, ty, 0.0, 0.0])

    def summary(self) -> str:
        """One line per reported quantity (for logs and reports)."""
        return "\n".join(f"{k}: {v}" for k, v in self.report.items())


def _boundary(flat, q, xi):
    """``z, ..., z^(5)`` at a rest state (ERRATA 8), as 12 floats."""
    th3, th4 = float(q[2]), float(q[2] + q[3])
    return flat.forward_abs(float(q[0]), float(q[1]), th3, th4, 0.0, 0.0, 0.0, 0.0,
                            *[float(v) for v in xi])


def plan_rest_to_rest(model, q_start, q_goal, duration, xi_start=DEFAULT_XI_START,
                      xi_goal=DEFAULT_XI_GOAL, *, samples: int | None = None,
                      xi1_min: float = 0.02, c34_min: float = 0.05,
                      effort_limit=None, position_min=None, position_max=None
                      ) -> RestToRestPlan:
    """Plan a rest-to-rest motion by interpolating the flat outputs.

    Parameters
    ----------
    model : XYRRModel
        The controller's model (k3 = l3 is required).
    q_start, q_goal : array_like, shape (4,)
        Joint rest configurations ``(x, y, q3, q4)``, q4 relative (m, m, rad, rad).
    duration : float
        T > 0 (s).
    xi_start, xi_goal : array_like, shape (4,)
        Compensator values ``(xi1, xi1', xi1'', xi1''')`` at 0 and T (m/s^2 ... m/s^5).
        ``xi1`` must be nonzero and of the same sign at both ends. They shape the whole
        motion (ERRATA 8): the default (0.4, 0, 0, 0) -> (0.2, 0, 0, 0) is ERRATA 9's.
    samples : int, optional
        Grid size of the checks (default ``max(4001, 400 T + 1)``).
    xi1_min : float
        Refuse if ``|xi1|`` falls below ``xi1_min * min(|xi1(0)|, |xi1(T)|)`` anywhere
        (a near-zero xi1 means a near-singular compensator: huge link rates).
    c34_min : float
        Refuse if ``|cos q4|`` (q4 relative) falls below this anywhere.
    effort_limit : array_like, shape (4,), optional
        Refuse if the plan's PFL effort exceeds these (N; 0 = passive, not checked).
        Defaults to ``model.effort_limit``; pass ``False`` to skip.
    position_min, position_max : array_like, shape (4,), optional
        Refuse if x or y leave these ranges.

    Returns
    -------
    RestToRestPlan
        With ``report``: ``min_xi1`` (and ``t_min_xi1``), ``min_c34`` (and
        ``t_min_c34``), ``rotation_link3_deg``, ``rotation_link4_deg``,
        ``peak_acceleration`` (max |a|, m/s^2), ``peak_acceleration_xy`` (max |a_x|,
        max |a_y|), ``peak_effort`` (N), ``x_range``, ``y_range`` (m),
        ``end_error_start``, ``end_error_goal`` (max |q - q_plan| at the ends).

    Raises
    ------
    PlanError
        Naming the argument (``q_start``, ``q_goal``, ``duration``, ``xi_start``,
        ``xi_goal``) or the violated condition (``regularity.xi1``, ``regularity.c34``,
        ``effort_limit``, ``position_limit``), with the time where it fails.
    """
    q0 = _vector("q_start", q_start, 4)
    qd = _vector("q_goal", q_goal, 4)
    xs = _vector("xi_start", xi_start, 4)
    xg = _vector("xi_goal", xi_goal, 4)
    try:
        T = float(duration)
    except (TypeError, ValueError):
        raise PlanError("duration", f"must be a number, got {duration!r}") from None
    if not math.isfinite(T) or T <= 0.0:
        raise PlanError("duration", f"must be finite and > 0, got {duration!r}")
    if xs[0] == 0.0:
        raise PlanError("xi_start", "xi1 must be nonzero (regularity condition psi != 0)")
    if xg[0] == 0.0:
        raise PlanError("xi_goal", "xi1 must be nonzero (regularity condition psi != 0)")
    if xs[0] * xg[0] < 0.0:
        raise PlanError("regularity.xi1",
                        f"xi_goal[0] = {xg[0]:g} has the opposite sign of xi_start[0] = "
                        f"{xs[0]:g}; xi1 = +-|z''| would have to cross 0 on the way")
    c0, cg = math.cos(q0[3]), math.cos(qd[3])
    if abs(c0) < c34_min:
        raise PlanError("q_start", f"cos(q4) = {c0:.3g}: link 4 (nearly) orthogonal to link 3 "
                        "(regularity condition c34 != 0)")
    if abs(cg) < c34_min:
        raise PlanError("q_goal", f"cos(q4) = {cg:.3g}: link 4 (nearly) orthogonal to link 3 "
                        "(regularity condition c34 != 0)")
    if c0 * cg < 0.0:
        raise PlanError("q_goal", "cos(q4) has the opposite sign of the start's; c34 would "
                        "have to cross 0 (regularity condition c34 != 0)")
    flat = XYRRFlatness(model)
    b0 = _boundary(flat, q0, xs)
    bT = _boundary(flat, qd, xg)

    # Coefficients in normalized time s = t/T: the first six come from the start
    # directly, the last six from a 6x6 solve at s = 1.
    coef = np.zeros((2, 12))
    A = np.array([[math.perm(k, j) for k in range(6, 12)] for j in range(6)], dtype=float)
    for i in range(2):
        for j in range(6):
            coef[i, j] = b0[2 * j + i] * T ** j / math.factorial(j)
        rhs = np.array([bT[2 * j + i] * T ** j
                        - sum(coef[i, k] * math.perm(k, j) for k in range(j, 6))
                        for j in range(6)])
        coef[i, 6:] = np.linalg.solve(A, rhs)

    plan = RestToRestPlan(model=model, q_start=q0, q_goal=qd, duration=T, xi_start=xs,
                          xi_goal=xg, coefficients=coef, xi1_sign=math.copysign(1.0, xs[0]),
                          c34_sign=math.copysign(1.0, c0))

    n = int(samples) if samples else max(4001, int(400 * T) + 1)
    t = np.linspace(0.0, T, n)
    # Regularity (17), first xi1: |z''| on the grid, refined around its minimum (|z''|^2
    # is a polynomial, so a local search cannot miss a dip narrower than the grid step).
    Z = plan.flat(t)
    r = np.hypot(Z[:, 2, 0], Z[:, 2, 1])
    k = int(np.argmin(r))
    tt = np.linspace(t[max(k - 1, 0)], t[min(k + 1, n - 1)], 201)
    Zr = plan.flat(tt)
    rr = np.hypot(Zr[:, 2, 0], Zr[:, 2, 1])
    kk = int(np.argmin(rr))
    min_xi1, t_min_xi1 = float(rr[kk]), float(tt[kk])
    xi_floor = xi1_min * min(abs(xs[0]), abs(xg[0]))
    if min_xi1 < xi_floor:
        raise PlanError("regularity.xi1",
                        f"|xi1| = |z''| falls to {min_xi1:.3g} m/s^2 (< {xi_floor:.3g}): the "
                        f"compensator is (nearly) singular; choose other xi_start/xi_goal or T",
                        t_min_xi1)
    S = plan.sample(t)
    # xi1 must keep the sign of the start (it can only flip through z'' = 0, but check).
    bad = np.flatnonzero(plan.xi1_sign * S["xi"][:, 0] <= 0.0)
    if bad.size:
        raise PlanError("regularity.xi1", "xi1 changes sign", float(t[bad[0]]))
    c34 = plan.c34_sign * S["c34"]
    kc = int(np.argmin(c34))
    if not np.all(np.isfinite(S["q"])) or c34[kc] < c34_min:
        raise PlanError("regularity.c34",
                        f"|cos q4| falls to {c34[kc]:.3g} (< {c34_min:g}): link 4 (nearly) "
                        "orthogonal to link 3", float(t[kc]))
    # The inverse map at T must land on the goal (the branches are consistent).
    q_end = S["q"][-1]
    d_end = q_end - qd
    d_end[2:] = (d_end[2:] + math.pi) % _TWO_PI - math.pi
    end_err_goal = float(np.max(np.abs(d_end)))
    end_err_start = float(np.max(np.abs(S["q"][0] - q0)))
    if end_err_goal > 1e-6:
        raise PlanError("q_goal", f"the flat-output plan ends at {q_end.tolist()} instead of "
                        "the goal (branch of the inverse map not consistent)", T)
    plan._grid_t = t.tolist()
    plan._grid_th4 = (S["q"][:, 2] + S["q"][:, 3]).tolist()

    tau = S["tau"]
    limit = model.effort_limit if effort_limit is None else effort_limit
    if limit is not False:
        limit = np.asarray(limit, dtype=float)
        for j in range(2):
            if limit[j] > 0:
                kj = int(np.argmax(np.abs(tau[:, j])))
                if abs(tau[kj, j]) > limit[j]:
                    raise PlanError("effort_limit", f"joint {j} needs {tau[kj, j]:.4g} N, "
                                    f"limit {limit[j]:g} N", float(t[kj]))
    for bound, name, cmp in ((position_min, "position_min", np.less),
                             (position_max, "position_max", np.greater)):
        if bound is not None:
            bound = np.asarray(bound, dtype=float)
            for j in range(2):
                viol = np.flatnonzero(cmp(S["q"][:, j], bound[j]))
                if viol.size:
                    raise PlanError("position_limit", f"joint {j} leaves its range "
                                    f"({name} = {bound[j]:g} m)", float(t[viol[0]]))
    anorm = np.hypot(S["a"][:, 0], S["a"][:, 1])
    plan.report = dict(
        min_xi1=min_xi1, t_min_xi1=t_min_xi1,
        min_c34=float(c34[kc]), t_min_c34=float(t[kc]),
        rotation_link3_deg=math.degrees(S["q"][-1, 2] - S["q"][0, 2]),
        rotation_link4_deg=math.degrees(S["q"][-1, 2] + S["q"][-1, 3]
                                        - S["q"][0, 2] - S["q"][0, 3]),
        peak_acceleration=float(anorm.max()),
        t_peak_acceleration=float(t[int(np.argmax(anorm))]),
        peak_acceleration_xy=(float(np.abs(S["a"][:, 0]).max()),
                              float(np.abs(S["a"][:, 1]).max())),
        peak_effort=(float(np.abs(tau[:, 0]).max()), float(np.abs(tau[:, 1]).max())),
        x_range=(float(S["q"][:, 0].min()), float(S["q"][:, 0].max())),
        y_range=(float(S["q"][:, 1].min()), float(S["q"][:, 1].max())),
        end_error_start=end_err_start, end_error_goal=end_err_goal,
        samples=n,
    )
    return plan


#: Candidate values of |xi1| at each end for :func:`search_rest_to_rest` (m/s^2).
DEFAULT_XI1_SEARCH = (0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2)


def search_rest_to_rest(model, q_start, q_goal, duration, xi1_values=DEFAULT_XI1_SEARCH,
                        *, sign: float = 1.0, **kwargs) -> RestToRestPlan:
    """Re-plan over the compensator end values: the regular plan of least peak acceleration.

    Tries every pair ``(xi1(0), xi1(T))`` from ``xi1_values`` (higher derivatives 0, both of
    the given sign) with :func:`plan_rest_to_rest` and keeps the plan, among those it
    accepts, whose ``peak_acceleration`` is smallest. The choice changes the whole motion
    (ERRATA 8); with the default candidates every one of 90 random rest-to-rest tasks
    tried (base moves up to 2 m per axis, q3 changes up to 1 rad, q4 up to 0.5 rad with
    |q4| <= 1.2 rad, T = 5, 10, 20 s) had a regular plan.

    Parameters
    ----------
    model, q_start, q_goal, duration
        As for :func:`plan_rest_to_rest`.
    xi1_values : sequence of float
        Candidate magnitudes (m/s^2), > 0.
    sign : float
        +1 or -1, the sign of xi1 (ERRATA 8: negative choices were seen to cross c34 = 0).
    **kwargs
        Passed to :func:`plan_rest_to_rest` (limits, thresholds).

    Returns
    -------
    RestToRestPlan
        Its ``report["search"]`` lists ``(xi1_start, xi1_goal, peak_acceleration)`` of
        every accepted candidate.

    Raises
    ------
    PlanError
        ``parameter="xi_search"`` if no candidate gives an acceptable plan (the message
        counts the reasons); argument errors as :func:`plan_rest_to_rest`.
    """
    vals = [float(v) for v in xi1_values]
    if not vals or any(not math.isfinite(v) or v <= 0.0 for v in vals):
        raise PlanError("xi1_values", f"must be positive numbers, got {xi1_values!r}")
    sgn = math.copysign(1.0, sign)
    coarse = dict(kwargs)
    coarse.setdefault("samples", 1001)
    accepted, reasons = [], {}
    for a in vals:
        for b in vals:
            try:
                p = plan_rest_to_rest(model, q_start, q_goal, duration, (sgn * a, 0, 0, 0),
                                      (sgn * b, 0, 0, 0), **coarse)
            except PlanError as exc:
                if exc.parameter in ("q_start", "q_goal", "duration"):
                    raise
                reasons[exc.parameter] = reasons.get(exc.parameter, 0) + 1
                continue
            accepted.append((p.report["peak_acceleration"], sgn * a, sgn * b))
    if not accepted:
        raise PlanError("xi_search", f"no candidate xi1 pair gives a regular plan within the "
                        f"limits (refusals: {reasons})")
    accepted.sort()
    _, a, b = accepted[0]
    plan = plan_rest_to_rest(model, q_start, q_goal, duration, (a, 0, 0, 0), (b, 0, 0, 0),
                             **kwargs)
    plan.report["search"] = [(x0, xT, pk) for pk, x0, xT in accepted]
    return plan
