"""Rest-to-rest trajectory planning on the flat outputs (Sect. VI-A, ERRATA 8), no rclpy.

Each output ``z_i(t)``, ``t in [0, T]``, is a degree-11 polynomial meeting twelve
boundary conditions: ``z, z', ..., z^(5)`` at both ends, computed from the rest states
and the chosen compensator end values ``xi = (xi1, xi1', xi1'', xi1''')`` (ERRATA 8):

    z = z(q),  z' = 0,  z'' = xi1 e4,  z''' = xi1' e4,
    z'''' = xi1'' e4 - xi1^2 t34/(k4 - lambda34) n4,
    z''''' = xi1''' e4 - 4 xi1 xi1' t34/(k4 - lambda34) n4.

The plan is then checked on a dense grid for the regularity conditions (17): ``xi1`` keeps
its sign and stays away from 0 (``xi1^2 = |z''|^2``), ``psi = mu xi1/c34^2`` keeps its
sign (``mu = xi1/(k4 - lambda34) + th4'^2``; implied by the xi1 check when xi1 > 0) and
``c34 = cos(q4)`` stays away from 0 (q4 relative); failures raise :class:`PlanError`
naming the condition and the time. The joint trajectory, compensator state, input ``a``
and effort of the plan follow from the inverse flatness map (ERRATA 7) and the
linearizing input with ``v = z_d^(6)``.

Plans from a moving state
-------------------------
:func:`plan_from_state` starts from a measured ``(q, qdot)`` instead of rest (e.g. when
the supervisor switches to DFL mid-motion after the q3, q4 actuators fail). Nothing in
the construction needs rest at t = 0: the flatness map of ERRATA 7 gives
``z, ..., z^(5)`` from *any* ``(q, qdot, xi)`` (``z, z'`` fixed by the state, ``z'', ...,
z^(5)`` by the free compensator start ``xi``), and the degree-11 polynomial meets those
twelve start conditions and ERRATA 8's rest conditions at T. So the plan's ``q(0),
qdot(0)`` are the measured ones to round-off. ``xi_start`` is either given or chosen by a
small search (see :func:`plan_from_state`).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from .flat_outputs import XYRRFlatness

__all__ = ["PlanError", "RestToRestPlan", "plan_rest_to_rest", "search_rest_to_rest",
           "plan_from_state", "DEFAULT_XI_START", "DEFAULT_XI_GOAL", "DEFAULT_XI1_SEARCH"]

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
        ``"qdot_start"``, ``"regularity.xi1"``, ``"regularity.psi"``,
        ``"regularity.c34"``, ``"effort_limit"``, ``"position_limit"``,
        ``"xi_search"``, ...).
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
    """A planned motion to rest; build it with :func:`plan_rest_to_rest` (from rest) or
    :func:`plan_from_state` (from a moving state).

    Attributes
    ----------
    q_start, q_goal : ndarray, shape (4,)
        Joint start and rest goal configurations (m, m, rad, rad; q4 relative).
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
    qdot_start : ndarray, shape (4,)
        Joint velocities at t = 0 (zero for a rest-to-rest plan; ``None`` means zero).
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
    qdot_start: np.ndarray | None = None

    def __post_init__(self):
        self.qdot_start = (np.zeros(4) if self.qdot_start is None
                           else np.asarray(self.qdot_start, dtype=float).reshape(4))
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


def _boundary(flat, q, xi, qdot=(0.0, 0.0, 0.0, 0.0)):
    """``z, ..., z^(5)`` at a state with compensator value ``xi``, as 12 floats.

    ERRATA 7's forward map; at rest (``qdot = 0``) it reduces to ERRATA 8's boundary
    conditions.
    """
    th3, th4 = float(q[2]), float(q[2] + q[3])
    w3, w4 = float(qdot[2]), float(qdot[2] + qdot[3])
    return flat.forward_abs(float(q[0]), float(q[1]), th3, th4, float(qdot[0]),
                            float(qdot[1]), w3, w4, *[float(v) for v in xi])


def _duration(duration) -> float:
    try:
        T = float(duration)
    except (TypeError, ValueError):
        raise PlanError("duration", f"must be a number, got {duration!r}") from None
    if not math.isfinite(T) or T <= 0.0:
        raise PlanError("duration", f"must be finite and > 0, got {duration!r}")
    return T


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
        Refuse if a joint leaves these ranges (angles measured along the continuous
        plan, so a hinge range limits how far the links may turn).

    Returns
    -------
    RestToRestPlan
        With ``report``: ``min_xi1`` (and ``t_min_xi1``), ``min_c34`` (and
        ``t_min_c34``), ``min_psi_factor`` (and ``t_min_psi_factor``: the minimum of
        ``sign(xi1) (k4 - lambda34) mu``, m/s^2), ``rotation_link3_deg``,
        ``rotation_link4_deg``, ``peak_acceleration`` (max |a|, m/s^2),
        ``peak_acceleration_xy`` (max |a_x|, max |a_y|), ``peak_effort`` (N),
        ``x_range``, ``y_range`` (m), ``end_error_start``, ``end_error_goal`` (max
        |q - q_plan| at the ends), ``start_velocity_error`` (max |qdot_start -
        qdot_plan(0)|), ``samples``.

    Raises
    ------
    PlanError
        Naming the argument (``q_start``, ``q_goal``, ``duration``, ``xi_start``,
        ``xi_goal``) or the violated condition (``regularity.xi1``, ``regularity.psi``,
        ``regularity.c34``, ``effort_limit``, ``position_limit``), with the time where
        it fails.
    """
    q0 = _vector("q_start", q_start, 4)
    qd = _vector("q_goal", q_goal, 4)
    xs = _vector("xi_start", xi_start, 4)
    xg = _vector("xi_goal", xi_goal, 4)
    T = _duration(duration)
    return _plan(model, q0, np.zeros(4), qd, T, xs, xg, samples=samples, xi1_min=xi1_min,
                 c34_min=c34_min, effort_limit=effort_limit, position_min=position_min,
                 position_max=position_max)


def _plan(model, q0, v0, qd, T, xs, xg, *, samples=None, xi1_min=0.02, c34_min=0.05,
          effort_limit=None, position_min=None, position_max=None) -> RestToRestPlan:
    """Plan from the validated state ``(q0, v0)`` to rest at ``qd`` (see the callers)."""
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
    sig = math.copysign(1.0, xs[0])
    xi_floor = xi1_min * min(abs(xs[0]), abs(xg[0]))
    # psi = mu xi1/c34^2 must not vanish (eq. 17). At the rest goal mu = xi1/kappa has the
    # sign of xi1, so mu must keep that sign all the way; with xi1 > 0 this is implied by
    # the xi1 check (mu >= xi1/kappa), but from a moving start with xi1 < 0 a fast link 4
    # (kappa th4'^2 > |xi1|) violates it already at t = 0.
    w40 = float(v0[2] + v0[3])
    kmu0 = sig * (xs[0] + flat.kap * w40 * w40)
    if kmu0 < xi_floor:
        raise PlanError("xi_start", f"xi1 = {xs[0]:g} m/s^2 with th4' = {w40:.3g} rad/s gives "
                        f"(k4 - lambda34) mu = {sig * kmu0:.3g} m/s^2, of the wrong sign or "
                        "~0: psi = mu xi1/c34^2 would vanish (eq. 17)", 0.0)
    b0 = _boundary(flat, q0, xs, v0)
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
                          xi_goal=xg, coefficients=coef, xi1_sign=sig,
                          c34_sign=math.copysign(1.0, c0), qdot_start=v0)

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
    w4 = S["qdot"][:, 2] + S["qdot"][:, 3]
    kmu = sig * (S["xi"][:, 0] + flat.kap * w4 * w4)
    km = int(np.argmin(kmu))
    if kmu[km] < xi_floor:
        raise PlanError("regularity.psi",
                        f"(k4 - lambda34) mu = xi1 + (k4 - lambda34) th4'^2 falls to "
                        f"{sig * kmu[km]:.3g} m/s^2: psi = mu xi1/c34^2 (nearly) vanishes",
                        float(t[km]))
    # The inverse map at 0 and T must land on the start state and on the goal (the
    # branches are consistent).
    q_end = S["q"][-1]
    d_end = q_end - qd
    d_end[2:] = (d_end[2:] + math.pi) % _TWO_PI - math.pi
    end_err_goal = float(np.max(np.abs(d_end)))
    end_err_start = float(np.max(np.abs(S["q"][0] - q0)))
    vel_err_start = float(np.max(np.abs(S["qdot"][0] - v0)))
    if end_err_goal > 1e-6:
        raise PlanError("q_goal", f"the flat-output plan ends at {q_end.tolist()} instead of "
                        "the goal (branch of the inverse map not consistent)", T)
    if end_err_start > 1e-6 or vel_err_start > 1e-6:
        raise PlanError("q_start", f"the flat-output plan starts at {S['q'][0].tolist()}, "
                        f"{S['qdot'][0].tolist()} instead of the measured state (branch of "
                        "the inverse map not consistent)", 0.0)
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
            bound = np.asarray(bound, dtype=float).reshape(-1)
            for j in range(min(4, bound.size)):
                viol = np.flatnonzero(cmp(S["q"][:, j], bound[j]))
                if viol.size:
                    raise PlanError("position_limit", f"joint {j} leaves its range "
                                    f"({name} = {bound[j]:g})", float(t[viol[0]]))
    anorm = np.hypot(S["a"][:, 0], S["a"][:, 1])
    plan.report = dict(
        min_xi1=min_xi1, t_min_xi1=t_min_xi1,
        min_c34=float(c34[kc]), t_min_c34=float(t[kc]),
        min_psi_factor=float(kmu[km]), t_min_psi_factor=float(t[km]),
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
        end_error_start=end_err_start, start_velocity_error=vel_err_start,
        end_error_goal=end_err_goal, samples=n,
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


def _moving(qdot) -> bool:
    return bool(np.any(np.asarray(qdot, dtype=float) != 0.0))


def plan_from_state(model, q_start, qdot_start, q_goal, duration, xi_start=None,
                    xi_goal=None, *, xi1_values=DEFAULT_XI1_SEARCH, signs=(1.0, -1.0),
                    max_duration: float | None = None, duration_growth: float = 1.5,
                    **kwargs) -> RestToRestPlan:
    """Plan from a measured, possibly moving, state to rest at a goal.

    The start conditions are ``flat_outputs(model, q_start, qdot_start, xi_start)``
    (ERRATA 7's map: ``z``, ``z'`` are fixed by the state, ``z'', ..., z^(5)`` by the
    compensator start), the goal conditions are ERRATA 8's rest conditions with
    ``xi_goal``; one degree-11 polynomial per output meets both, so the plan's ``q(0),
    qdot(0)`` are the measured ones (to ~1e-15) and it ends at rest at ``q_goal`` at T.
    The regularity checks of :func:`plan_rest_to_rest` (plus ``psi``'s sign, which a
    moving start can violate) hold along the whole plan or it is refused. With
    ``qdot_start = 0`` and given ``xi_start``, ``xi_goal`` the plan is exactly
    :func:`plan_rest_to_rest`'s.

    Choice of the compensator values (``xi_start=None`` and/or ``xi_goal=None``)
    ------------------------------------------------------------------------------
    ERRATA 8: the compensator values at the ends shape the whole motion and decide
    regularity and the peak effort. The search tries ``xi_start = (s a, 0, 0, 0)`` and
    ``xi_goal = (s b, 0, 0, 0)`` for the magnitudes ``a`` (if ``xi_start`` is None) and
    ``b`` (if ``xi_goal`` is None) in ``xi1_values``, a given value staying fixed. The
    signs ``s`` are tried in the order of ``signs``, the next one only if no candidate
    of the previous one is accepted: ERRATA 8 recommends xi1 > 0 (negative choices
    were seen to cross c34 = 0, and from a moving state they can make psi vanish). A
    given value fixes the sign. Candidates are checked on a coarse grid (1001 samples
    unless ``samples`` is given); among the accepted ones the plan with the smallest
    peak base effort ``max(|tau_x|, |tau_y|)`` wins (ties: smaller peak acceleration).
    It is re-planned and re-checked on the full grid (if that refuses it, the next best
    candidate is taken).

    Parameters
    ----------
    model : XYRRModel
        The controller's model (k3 = l3 is required).
    q_start, qdot_start : array_like, shape (4,)
        Measured joint positions and velocities (m, m, rad, rad; q4 relative, and their
        rates).
    q_goal : array_like, shape (4,)
        Rest goal.
    duration : float
        T > 0 (s).
    xi_start : array_like, shape (4,), optional
        Compensator start ``(xi1, xi1', xi1'', xi1''')`` (m/s^2 ... m/s^5); None: search.
    xi_goal : array_like, shape (4,), optional
        Compensator value at T (``xi1 != 0``); None: search.
    xi1_values : sequence of float
        Candidate magnitudes of the search (m/s^2), > 0.
    signs : sequence of {+1, -1}
        Signs of the search, in order of preference (ignored if a value is given).
    max_duration : float, optional
        If given (> T) and no acceptable plan exists for T, re-plan with
        ``T * duration_growth^k`` (k = 1, 2, ...) up to ``max_duration``. The plan's
        ``duration`` is then the longer one and ``report["duration_requested"]`` the
        asked T. Default None: never extend (refuse instead).
    duration_growth : float
        > 1, the factor between successive durations.
    **kwargs
        ``samples``, ``xi1_min``, ``c34_min``, ``effort_limit``, ``position_min``,
        ``position_max`` as for :func:`plan_rest_to_rest`.

    Returns
    -------
    RestToRestPlan
        With ``qdot_start`` set and ``report`` as for :func:`plan_rest_to_rest` plus
        ``xi_start_choice``, ``xi_goal_choice`` (``"given"`` or ``"search"``),
        ``duration_requested``, ``plan_time_s`` (wall time of the call) and, after a
        search, ``search``: ``(xi1_start, xi1_goal, peak_effort, peak_acceleration)`` of
        every accepted candidate, best first.

    Raises
    ------
    PlanError
        Argument errors by name (``q_start``, ``qdot_start``, ``q_goal``, ``duration``,
        ``xi_start``, ``xi_goal``, ``xi1_values``, ``signs``, ``max_duration``,
        ``duration_growth``); with given values the violated condition as
        :func:`plan_rest_to_rest` does (with its time); after a search that accepts
        nothing ``parameter="xi_search"``, the message counting the refusals by
        condition with the first of each (also in the attribute ``reasons``: condition
        -> (count, first message)). When durations were extended the message lists them.
    """
    import time as _time
    t_wall = _time.perf_counter()
    q0 = _vector("q_start", q_start, 4)
    v0 = _vector("qdot_start", qdot_start, 4)
    qd = _vector("q_goal", q_goal, 4)
    T0 = _duration(duration)
    xs = None if xi_start is None else _vector("xi_start", xi_start, 4)
    xg = None if xi_goal is None else _vector("xi_goal", xi_goal, 4)
    vals = [float(v) for v in xi1_values]
    if not vals or any(not math.isfinite(v) or v <= 0.0 for v in vals):
        raise PlanError("xi1_values", f"must be positive numbers, got {xi1_values!r}")
    sgns = [float(v) for v in signs]
    if not sgns or any(v not in (1.0, -1.0) for v in sgns):
        raise PlanError("signs", f"must be +1 and/or -1, got {signs!r}")
    durations = [T0]
    if max_duration is not None:
        try:
            Tmax = float(max_duration)
        except (TypeError, ValueError):
            Tmax = math.nan
        if not (math.isfinite(Tmax) and Tmax >= T0):
            raise PlanError("max_duration", f"must be a number >= duration = {T0:g} s, "
                            f"got {max_duration!r}")
        g = float(duration_growth)
        if not (math.isfinite(g) and g > 1.0):
            raise PlanError("duration_growth", f"must be > 1, got {duration_growth!r}")
        while durations[-1] * g <= Tmax * (1.0 + 1e-12):
            durations.append(durations[-1] * g)
    last = None
    for T in durations:
        try:
            if xs is not None and xg is not None:
                plan = _plan(model, q0, v0, qd, T, xs, xg, **kwargs)
            else:
                plan = _search_from_state(model, q0, v0, qd, T, xs, xg, vals, sgns, kwargs)
        except PlanError as exc:
            if exc.parameter in ("q_start", "q_goal", "xi_start", "xi_goal") and \
                    exc.time is None:
                raise              # the state or a given value itself: no T can help
            last = exc
            continue
        plan.report["xi_start_choice"] = "search" if xs is None else "given"
        plan.report["xi_goal_choice"] = "search" if xg is None else "given"
        plan.report["duration_requested"] = T0
        plan.report["plan_time_s"] = _time.perf_counter() - t_wall
        return plan
    if len(durations) > 1:
        last.args = (f"{last} (durations tried: "
                     f"{', '.join(f'{d:.4g}' for d in durations)} s)",)
    raise last


def _search_from_state(model, q0, v0, qd, T, xs, xg, vals, sgns, kwargs):
    """The compensator search of :func:`plan_from_state` for one duration."""
    coarse = dict(kwargs)
    coarse.setdefault("samples", 1001)
    reasons = {}

    def refused(exc):
        n, first = reasons.get(exc.parameter, (0, str(exc)))
        reasons[exc.parameter] = (n + 1, first)

    fixed = xs if xs is not None else xg
    if fixed is not None and fixed[0] != 0.0:
        sgns = [math.copysign(1.0, fixed[0])]           # a given value fixes the sign
    for sgn in sgns:
        starts = [xs] if xs is not None else [np.array([sgn * a, 0.0, 0.0, 0.0]) for a in vals]
        goals = [xg] if xg is not None else [np.array([sgn * b, 0.0, 0.0, 0.0]) for b in vals]
        accepted = []
        for k0, s0 in enumerate(starts):
            for kg, g0 in enumerate(goals):
                try:
                    p = _plan(model, q0, v0, qd, T, s0, g0, **coarse)
                except PlanError as exc:
                    if exc.parameter in ("q_start", "q_goal") and exc.time is None:
                        raise                           # the state itself is singular
                    refused(exc)
                    continue
                r = p.report
                accepted.append((max(r["peak_effort"]), r["peak_acceleration"], k0, kg))
        accepted.sort()
        for _, _, k0, kg in accepted:
            try:
                plan = _plan(model, q0, v0, qd, T, starts[k0], goals[kg], **kwargs)
            except PlanError as exc:    # the coarse grid missed a violation: next best
                refused(exc)
                continue
            plan.report["search"] = [(float(starts[i][0]), float(goals[j][0]), pe, pa)
                                     for pe, pa, i, j in accepted]
            return plan
    detail = "; ".join(f"{k}: {n}x, first '{m}'" for k, (n, m) in reasons.items())
    what = " and ".join(n for n, v in (("xi_start", xs), ("xi_goal", xg)) if v is None)
    err = PlanError("xi_search", f"no {what} of magnitude in {vals} m/s^2 (signs "
                    f"{sgns}) gives a regular plan within the limits for T = {T:g} s "
                    f"({detail})")
    err.reasons = reasons
    raise err
