"""Rest-to-rest DFL plans of the (XY)_a (nR)_u CP-hinged chains (no rclpy).

A plan is the flat output ``z(t)``, one polynomial of degree ``4n + 3`` per axis, that meets
at ``t = 0`` and ``t = T`` the jets ``(z, ..., z^(2n+1))`` of a rest state ``(q, 0)`` with a
chosen compensator state ``xi`` (:meth:`.ChainFlatness.jet_from_state`): ``2n + 2``
conditions at each end. Under the linearizing compensator the robot follows it exactly.

The ends' compensator values
----------------------------
* With gravity a rest state has a natural compensator state, the one of the robot that
  stays at rest: ``xi = (-g . e_last, 0, ..., 0)`` (``s = sigma |g|`` when the last link is
  vertical); its jet is ``(z, 0, ..., 0)`` and every ``s_i`` is about ``|g|`` (regular).
* Without gravity ``z'' = s e_last`` at rest, so ``s = 0`` (the robot at rest with zero
  input) is singular and the plan must start and end with ``s != 0``: the robot is at rest
  but its CP accelerates. ``s`` keeps one sign along a regular plan; the default is a small
  search over ``s`` at both ends (same sign, other derivatives 0) for the regular plan
  farthest from ``s = 0`` among those leaving half the force range to the feedback
  (ERRATA 8: this choice changes the whole motion, including the links' net turns).

Rest goals
----------
Without gravity every configuration is a rest configuration. With gravity a passive link is
at rest only hanging or inverted (along ``+-g``, checked to ``rest_tolerance``, then set
exactly); both are regular, but a plan keeps every ``s_i``'s sign, so the goal must hang /
stand where the start does (same branches). Other goals raise :class:`ChainPlanError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .chain_flatness import ChainFlatness, ChainState

__all__ = ["ChainPlanError", "ChainPlanReport", "ChainRestPlan", "plan_rest_to_rest",
           "plan_from_state",
           "DEFAULT_S_CANDIDATES"]

_FACT = np.array([math.factorial(k) for k in range(40)], dtype=float)
_PARITY = (-1.0) ** np.arange(40)

#: ``|s|`` values (m/s^2) tried at each end when a horizontal plan's xi is not given.
DEFAULT_S_CANDIDATES = (0.1, 0.2, 0.4, 0.8, 1.6, 3.2)


class ChainPlanError(ValueError):
    """A plan request that cannot be met; ``field`` names the argument to change."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


@dataclass(frozen=True)
class ChainPlanReport:
    """What a plan needs along its samples.

    Attributes
    ----------
    peak_force : ndarray, shape (2,)
        ``max |tau_x|, max |tau_y|`` (N).
    peak_force_time : ndarray, shape (2,)
        When they occur (s).
    min_magnitudes : ndarray, shape (n,)
        ``min |s_i|`` per link (regularity; the floors are a fraction of the ends' values).
    min_cosine : float
        ``min |cos q[3 + i]|`` over links and samples (1 for n = 1).
    rotations : ndarray, shape (n,)
        Net turn of each link's absolute angle over the plan (rad).
    carriage_range : ndarray, shape (2, 2)
        ``[[x_min, x_max], [y_min, y_max]]`` of the slides along the plan (m).
    samples : int
    """

    peak_force: np.ndarray
    peak_force_time: np.ndarray
    min_magnitudes: np.ndarray
    min_cosine: float
    rotations: np.ndarray
    carriage_range: np.ndarray
    samples: int

    def summary(self) -> str:
        (x0, x1), (y0, y1) = self.carriage_range
        return (f"peak force ({self.peak_force[0]:.1f}, {self.peak_force[1]:.1f}) N, "
                f"x in [{x0:.2f}, {x1:.2f}] m, y in [{y0:.2f}, {y1:.2f}] m, "
                f"min |s_i| {np.round(self.min_magnitudes, 3).tolist()}, min |cos| "
                f"{self.min_cosine:.3f}, link turns {np.round(np.degrees(self.rotations)).tolist()}"
                f" deg")


@dataclass(frozen=True)
class ChainRestPlan:
    """A rest-to-rest flat-output plan and its sampled joint trajectory.

    Attributes
    ----------
    flatness : ChainFlatness
    duration : float
        ``T`` (s).
    start_jet, goal_jet : ndarray, shape (2n + 2, 2)
        ``(z, ..., z^(2n+1))`` at 0 and T (rest jets of the ends). The polynomial is
        ``z(t) = sum_j T^j (z^(j)(0) phi_j(t/T) + z^(j)(T) psi_j(t/T))`` in the two-point
        Hermite basis (``phi_j^(i)(0) = delta_ij``, ``phi_j^(i)(1) = 0``, ``psi_j(u) =
        (-1)^j phi_j(1 - u)``), evaluated in factored form: the monomial form cancels badly
        (coefficients of 1e8 for n = 3 over 20 s).
    branches : tuple of n floats
        ``sigma_i`` along the whole plan.
    q_start, q_goal : ndarray, shape (n + 2,)
        Rest configurations at 0 and T (``q_goal`` with the angles the plan arrives at,
        equal to the request modulo 2 pi).
    xi_start, xi_goal : ndarray, shape (2n,)
        Compensator states at the ends.
    report : ChainPlanReport
    sample_time : ndarray, shape (S,)
    sample_q, sample_qdot : ndarray, shape (S, n + 2)
        Joint trajectory with continuous angles (for references and plots).
    """

    flatness: ChainFlatness
    duration: float
    start_jet: np.ndarray
    goal_jet: np.ndarray
    branches: tuple
    q_start: np.ndarray
    q_goal: np.ndarray
    xi_start: np.ndarray
    xi_goal: np.ndarray
    report: ChainPlanReport
    sample_time: np.ndarray
    sample_q: np.ndarray
    sample_qdot: np.ndarray

    def __post_init__(self):
        m = self.order
        scale = float(self.duration) ** np.arange(m)[:, None]
        object.__setattr__(self, "_a", np.asarray(self.start_jet, dtype=float) * scale)
        object.__setattr__(self, "_b", np.asarray(self.goal_jet, dtype=float) * scale)

    @property
    def order(self) -> int:
        """``2n + 2``: the order of the integrator chains (``z^(2n+2) = v``)."""
        return 2 * self.flatness.n + 2

    def jet(self, t) -> np.ndarray:
        """``(z, z', ..., z^(2n+2))`` of the polynomial at ``t`` (s; not clamped).

        Returns
        -------
        ndarray, shape (..., 2n + 3, 2)
        """
        tau = np.asarray(t, dtype=float) / self.duration
        m, rows = self.order, self.order + 1
        P = _hermite_jets(tau, m, rows)                         # (..., m, rows)
        Q = _hermite_jets(1.0 - tau, m, rows) * _PARITY[:m, None] * _PARITY[:rows]
        taylor = np.einsum("...jk,jc->...kc", P, self._a) + np.einsum("...jk,jc->...kc", Q,
                                                                        self._b)
        return taylor * (_FACT[:rows] / self.duration ** np.arange(rows))[:, None]

    def state(self, t) -> ChainState:
        """The exact plan state at ``t`` (clamped to [0, T]) from the flat map."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        q_ref = self._interp(t)[0]
        return self.flatness.state_from_jet(self.jet(t), self.branches, q_ref=q_ref)

    def reference(self, t):
        """Joint reference ``(q, qdot)`` at ``t`` (clamped to [0, T]), shape (n + 2,) each.

        Cubic Hermite interpolation of the samples (error ~ dt^4 q''''/384, well below
        1e-9 at the default density); :meth:`state` gives the exact value.
        """
        return self._interp(np.clip(float(t), 0.0, self.duration))

    def _interp(self, t):
        ts, qs, vs = self.sample_time, self.sample_q, self.sample_qdot
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ts.size - 2)
        h = ts[i + 1] - ts[i]
        u = ((t - ts[i]) / h)[..., None]
        h = h[..., None]
        h00, h10 = 2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u
        h01, h11 = -2 * u ** 3 + 3 * u ** 2, u ** 3 - u ** 2
        q = h00 * qs[i] + h10 * h * vs[i] + h01 * qs[i + 1] + h11 * h * vs[i + 1]
        d00, d10 = (6 * u ** 2 - 6 * u) / h, 3 * u ** 2 - 4 * u + 1
        d01, d11 = (-6 * u ** 2 + 6 * u) / h, 3 * u ** 2 - 2 * u
        qd = d00 * qs[i] + d10 * vs[i] + d01 * qs[i + 1] + d11 * vs[i + 1]
        return q, qd


# ------------------------------------------------------------------------- construction
def _vector(name, value, size):
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ChainPlanError(name, f"expected {size} numbers, got {value!r}") from None
    if arr.shape != (size,):
        raise ChainPlanError(name, f"expected {size} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ChainPlanError(name, f"must be finite, got {arr.tolist()}")
    return arr


def _gravity_rest(flat: ChainFlatness, name: str, q, tol: float):
    """A configuration at rest under gravity: every link along +-g, snapped exactly."""
    g_angle = math.atan2(flat.g[1], flat.g[0])
    th = np.cumsum(q[2:])
    off = th - g_angle
    hanging = np.cos(off) > 0.0
    miss = np.abs(np.sin(off))
    if np.any(miss > tol):
        i = int(np.argmax(miss))
        raise ChainPlanError(name, f"not a rest configuration under gravity: passive link "
                                   f"{i} (joint q{3 + i}) is at {math.degrees(th[i]):.3f} deg "
                                   f"absolute, {math.degrees(math.asin(min(1.0, miss[i]))):.3g}"
                                   f" deg from the vertical; each link must hang "
                                   f"({math.degrees(g_angle):.1f} deg) or be inverted")
    exact = np.where(hanging, g_angle, g_angle + math.pi)
    exact = exact + 2 * math.pi * np.round((th - exact) / (2 * math.pi))
    return np.r_[q[:2], exact[0], np.diff(exact)]


@lru_cache(maxsize=None)
def _hermite_tables(m: int, rows: int):
    """Constant tables of :func:`_hermite_jets` for order m and ``rows`` coefficients."""
    k = np.arange(rows)
    binom = np.array([[math.comb(p, kk) if kk <= p else 0 for kk in k] for p in range(2 * m)],
                     dtype=float)
    expo = np.maximum(np.arange(2 * m)[:, None] - k, 0)              # exponents p - k
    # S_j(u) = sum_{i <= m-1-j} C(m-1+i, i) u^i; its Taylor table D[j, i, k] = S_ji C(i, k).
    S = np.array([[math.comb(m - 1 + i, i) if i <= m - 1 - j else 0 for i in range(m)]
                  for j in range(m)], dtype=float)
    D = S[:, :, None] * binom[None, :m, :]
    sel = np.zeros((rows * rows, rows))
    for a in range(rows):
        for b in range(rows - a):
            sel[a * rows + b, a + b] = 1.0
    return binom, expo, D, sel


def _hermite_jets(tau, m, rows):
    """Taylor jets at ``tau`` of the two-point Hermite basis of order m, (..., m, rows).

    ``phi_j(u) = u^j / j! (1 - u)^m S_j(u)``, ``S_j(u) = sum_{i <= m-1-j} C(m-1+i, i) u^i``
    (the truncated series of ``(1 - u)^-m``), so ``phi_j`` has the derivatives
    ``delta_ij`` at 0 and a zero of order m at 1; each factor is evaluated stably (positive
    coefficients, or powers of ``1 - u``) and the jets multiplied.
    """
    binom, expo, D, sel = _hermite_tables(m, rows)
    tau = np.asarray(tau, dtype=float)
    pw = tau[..., None] ** np.arange(2 * m)                               # u^p
    U = binom[:m] * pw[..., expo[:m]]                                    # jets of u^j
    S = np.einsum("jik,...ik->...jk", D, pw[..., expo[:m]])              # jets of S_j
    W = binom[m] * (1.0 - tau[..., None]) ** expo[m] * _PARITY[:rows]    # jet of (1-u)^m

    def mul(a, b):
        outer = a[..., :, None] * b[..., None, :]
        return outer.reshape(outer.shape[:-2] + (rows * rows,)) @ sel

    return mul(mul(U, W[..., None, :]), S) / _FACT[:m, None]


def _unwrap(flat: ChainFlatness, q, q_start):
    """Continuous angles along samples, anchored at ``q_start``; returns (q, turns)."""
    th = np.unwrap(np.cumsum(q[:, 2:], axis=1), axis=0)
    th0 = np.cumsum(q_start[2:])
    th = th + 2 * np.pi * np.round((th0 - th[0]) / (2 * np.pi))
    out = q.copy()
    out[:, 2] = th[:, 0]
    out[:, 3:] = np.diff(th, axis=1)
    return out, th[-1] - th[0]


def _build(flat, q_start, q_goal, T, xi_start, xi_goal, limit, samples, floor, cos_min,
           box=None, xi_goal_given=True, qdot_start=None):
    """One plan with given end values, or ChainPlanError naming what to change
    (``qdot_start``: the start's joint rates, zero for a rest start)."""
    n = flat.n
    rest = np.zeros(n + 2)
    moving = rest if qdot_start is None else qdot_start
    ends = []
    for name, q, qd, xi in (("q_start", q_start, moving, xi_start),
                            ("q_goal", q_goal, rest, xi_goal)):
        mags = flat.magnitudes(q, qd, xi)
        if np.any(np.abs(mags) < 1e-9):
            raise ChainPlanError("xi_" + name[2:], f"singular at the {name[2:]}: s_i = "
                                                   f"{mags.tolist()} (s must be nonzero)")
        if n > 1 and np.min(np.abs(np.cos(q[3:]))) < cos_min:
            raise ChainPlanError(name, f"a link is within acos({cos_min}) of orthogonal to "
                                       f"the previous one (cos = {np.cos(q[3:]).tolist()})")
        ends.append((flat.jet_from_state(q, qd, xi), np.sign(mags), np.abs(mags)))
    (j0, b0, m0), (j1, b1, m1) = ends
    if b0[-1] != b1[-1] and xi_goal_given:
        raise ChainPlanError("xi_goal", f"s has the sign {b1[-1]:+.0f} at the goal but "
                                        f"{b0[-1]:+.0f} at the start; a regular plan keeps it")
    if np.any(b0 != b1):
        bad = [f"q{3 + i}" for i in range(n) if b0[i] != b1[i]]
        raise ChainPlanError("q_goal", f"links {bad} are on the other branch than at the start "
                                       f"(s_i = {(b1 * m1).round(4).tolist()} vs "
                                       f"{(b0 * m0).round(4).tolist()}); s_i would cross 0 "
                                       f"(hanging <-> inverted, or cos q changes sign)")
    t = np.linspace(0.0, T, samples)
    plan = ChainRestPlan(flat, T, j0, j1, tuple(float(b) for b in b0), q_start, q_goal,
                         xi_start, xi_goal, None, t, np.zeros((samples, n + 2)),
                         np.zeros((samples, n + 2)))
    st = flat.state_from_jet(plan.jet(t), plan.branches)
    mags = st.magnitudes
    bad = ~np.isfinite(mags).all(axis=1) | np.any(np.sign(mags) != b0, axis=1) | \
        np.any(np.abs(mags) < floor * np.minimum(m0, m1), axis=1)
    if n > 1:
        bad |= np.min(np.abs(st.cosines), axis=1) < cos_min
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ChainPlanError("xi_goal", f"the plan is singular at t = {t[k]:.3f} s (s_i = "
                                        f"{np.round(mags[k], 4).tolist()}, cos = "
                                        f"{np.round(st.cosines[k], 4).tolist()}); choose other "
                                        f"xi_start / xi_goal or duration")
    force = np.abs(st.force)
    peak, when = force.max(axis=0), t[force.argmax(axis=0)]
    if np.any(peak > limit):
        a = int(np.argmax(peak / limit))
        raise ChainPlanError("effort_limit", f"the plan needs |tau_{'xy'[a]}| = {peak[a]:.1f} N "
                                             f"at t = {when[a]:.3f} s, above {limit[a]:g} N "
                                             f"(lengthen duration or change xi)")
    span = np.stack([st.q[:, :2].min(axis=0), st.q[:, :2].max(axis=0)], axis=1)   # (2, 2)
    if box is not None and np.any((span[:, 0] < box[:, 0]) | (span[:, 1] > box[:, 1])):
        raise ChainPlanError("carriage_limits", f"the plan moves the slides over x "
                                                f"{span[0].round(2).tolist()}, y "
                                                f"{span[1].round(2).tolist()} m, outside "
                                                f"{box.tolist()} (change xi or duration)")
    q_s, turns = _unwrap(flat, st.q, q_start)
    report = ChainPlanReport(peak, when, np.abs(mags).min(axis=0),
                             float(np.abs(st.cosines).min()) if n > 1 else 1.0, turns, span,
                             samples)
    return ChainRestPlan(flat, T, j0, j1, plan.branches, q_start, q_s[-1].copy(), xi_start,
                         xi_goal, report, t, q_s, st.qdot)


def plan_rest_to_rest(flatness: ChainFlatness, q_start, q_goal, duration, *, xi_start=None,
                      xi_goal=None, effort_limit=(400.0, 400.0), samples=None,
                      magnitude_floor=0.05, cosine_min=0.05, rest_tolerance=1e-6,
                      s_candidates=DEFAULT_S_CANDIDATES, force_margin=0.5,
                      carriage_limits=None) -> ChainRestPlan:
    """A regular rest-to-rest plan from ``q_start`` to ``q_goal`` in ``duration`` s.

    Parameters
    ----------
    flatness : ChainFlatness
    q_start, q_goal : array_like, shape (n + 2,)
        Rest configurations (m, rad; relative angles). Under gravity each passive link must
        hang or be inverted (to ``rest_tolerance`` rad), the same way at both ends.
    duration : float
        ``T`` (s), > 0.
    xi_start, xi_goal : array_like, shape (2n,), optional
        Compensator states at the ends. Default: with gravity the static value
        ``(-g . e_last, 0, ...)``; without gravity a search over ``s_candidates`` (both
        signs, the same at both ends): among the regular plans needing at most
        ``force_margin`` of ``effort_limit`` the one whose ``min |s|`` is largest (farthest
        from the singularity), else the one of least peak force.
    effort_limit : (float, float)
        Slide force bounds (N) the plan must respect.
    carriage_limits : array_like, shape (2, 2), optional
        ``[[x_min, x_max], [y_min, y_max]]`` (m) the slides must stay in (e.g. the robot's
        ``position_min`` / ``position_max``); not checked when omitted.
    samples : int, optional
        Regularity / limit check points (default ``max(1001, 200 T + 1)``).
    magnitude_floor : float
        A sample is singular when some ``|s_i|`` drops below this fraction of its smaller
        end value.
    cosine_min : float
        ... or when links come within ``acos(cosine_min)`` of orthogonal.

    Returns
    -------
    ChainRestPlan

    Raises
    ------
    ChainPlanError (a ValueError)
        Naming the field: ``q_start`` / ``q_goal`` (shape, NaN, not at rest under gravity,
        other branch), ``duration``, ``xi_start`` / ``xi_goal`` (shape, singular, sign,
        singular plan), ``effort_limit`` (bad value or exceeded), ``carriage_limits``.
    """
    n = flatness.n
    q0 = _vector("q_start", q_start, n + 2)
    q1 = _vector("q_goal", q_goal, n + 2)
    try:
        T = float(duration)
    except (TypeError, ValueError):
        raise ChainPlanError("duration", f"expected seconds, got {duration!r}") from None
    if not (math.isfinite(T) and T > 0.0):
        raise ChainPlanError("duration", f"must be finite and > 0, got {duration!r}")
    limit = _vector("effort_limit", effort_limit, 2)
    if np.any(limit <= 0.0):
        raise ChainPlanError("effort_limit", f"must be > 0, got {limit.tolist()}")
    samples = int(samples) if samples is not None else max(1001, int(200 * T) + 1)
    box = None
    if carriage_limits is not None:
        box = _vector("carriage_limits", carriage_limits, 4).reshape(2, 2)
        if np.any(box[:, 0] >= box[:, 1]):
            raise ChainPlanError("carriage_limits", f"need min < max, got {box.tolist()}")
    gravity = bool(np.any(flatness.g != 0.0))
    if gravity:
        q0 = _gravity_rest(flatness, "q_start", q0, rest_tolerance)
        q1 = _gravity_rest(flatness, "q_goal", q1, rest_tolerance)

    def static(q):
        th_last = np.sum(q[2:])
        return np.r_[-(flatness.g @ [math.cos(th_last), math.sin(th_last)]),
                     np.zeros(2 * n - 1)]

    args = (T, limit, samples, magnitude_floor, cosine_min, box)
    given = [None if x is None else _vector(f, x, 2 * n)
             for f, x in (("xi_start", xi_start), ("xi_goal", xi_goal))]
    if gravity or (given[0] is not None and given[1] is not None):
        xs = given[0] if given[0] is not None else static(q0)
        xg = given[1] if given[1] is not None else static(q1)
        return _build(flatness, q0, q1, T, xs, xg, limit, samples, magnitude_floor, cosine_min,
                      box, xi_goal_given=given[1] is not None)
    return _search(flatness, q0, q1, given, s_candidates, args, force_margin)


def plan_from_state(flatness: ChainFlatness, q_start, qdot_start, q_goal, duration, *,
                    effort_limit=(400.0, 400.0), samples=None, magnitude_floor=0.05,
                    cosine_min=0.05, rest_tolerance=1e-6, s_candidates=DEFAULT_S_CANDIDATES,
                    force_margin=0.5, carriage_limits=None) -> ChainRestPlan:
    """A regular plan from a moving state ``(q_start, qdot_start)`` to a rest at ``q_goal``.

    The compensator state at a moving start is free (it is the part of the flat output's
    jet the measured state leaves open): ``s`` is searched over ``s_candidates`` (and, under
    gravity, around the static value ``-g . e_last``) at the start, the goal's end as in
    :func:`plan_rest_to_rest`. Arguments and errors as there; ``qdot_start`` (n + 2,) in
    m/s and rad/s.
    """
    n = flatness.n
    q0 = _vector("q_start", q_start, n + 2)
    v0 = _vector("qdot_start", qdot_start, n + 2)
    q1 = _vector("q_goal", q_goal, n + 2)
    T = float(duration)
    if not (math.isfinite(T) and T > 0.0):
        raise ChainPlanError("duration", f"must be finite and > 0, got {duration!r}")
    limit = _vector("effort_limit", effort_limit, 2)
    samples = int(samples) if samples is not None else max(1001, int(200 * T) + 1)
    box = None if carriage_limits is None else \
        _vector("carriage_limits", carriage_limits, 4).reshape(2, 2)
    gravity = bool(np.any(flatness.g != 0.0))
    candidates = list(s_candidates)
    goals = None
    if gravity:
        q1 = _gravity_rest(flatness, "q_goal", q1, rest_tolerance)
        th0, th1 = np.sum(q0[2:]), np.sum(q1[2:])
        g0 = -(flatness.g @ [math.cos(th0), math.sin(th0)])
        g1 = -(flatness.g @ [math.cos(th1), math.sin(th1)])
        candidates = [g0 * f for f in (1.0, 0.75, 1.5, 0.5, 2.0)] + candidates
        goals = [np.r_[g1, np.zeros(2 * n - 1)]]
    args = (T, limit, samples, magnitude_floor, cosine_min, box)
    return _search(flatness, q0, q1, [None, goals[0] if goals else None], candidates, args,
                   force_margin, qdot_start=v0)


def _search(flat, q0, q1, given, candidates, args, force_margin, qdot_start=None):
    """Regular plan over ``s`` at the free end(s) (horizontal chains), preferring the one
    farthest from the ``s = 0`` singularity among those within ``force_margin`` of the
    force limit (room for the feedback), else the one of least peak force."""
    T, limit, samples, floor, cos_min, box = args
    n = flat.n

    def xi_of(s):
        return np.r_[s, np.zeros(2 * n - 1)]

    options = []
    for sign in (1.0, -1.0):
        starts = [given[0]] if given[0] is not None else \
            [xi_of(sign * abs(s)) for s in candidates]
        goals = [given[1]] if given[1] is not None else [xi_of(sign * abs(s)) for s in candidates]
        options += [(a, b) for a in starts for b in goals]
    scored, last_error = [], None
    coarse = max(201, samples // 5)          # search coarsely, confirm at full density
    for xs, xg in options:
        try:
            plan = _build(flat, q0, q1, T, xs, xg, np.full(2, np.inf), coarse, floor, cos_min,
                          box, qdot_start=qdot_start)
        except ChainPlanError as exc:
            last_error = exc
            continue
        load = float(np.max(plan.report.peak_force / limit))
        if load <= 1.0:
            roomy = load <= force_margin
            # Sort key: roomy plans first, by largest min |s|; then the rest by least load.
            key = (0, -plan.report.min_magnitudes[-1]) if roomy else (1, load)
            scored.append((key, xs, xg))
    for _, xs, xg in sorted(scored, key=lambda c: c[0]):
        try:
            return _build(flat, q0, q1, T, xs, xg, limit, samples, floor, cos_min, box,
                          qdot_start=qdot_start)
        except ChainPlanError as exc:
            last_error = exc
    raise ChainPlanError("q_goal", f"no regular plan within the limits for any compensator "
                                   f"end value |s| in {list(candidates)} (last: {last_error}); "
                                   f"give xi_start / xi_goal or a longer duration")
