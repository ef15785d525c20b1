"""DFL tracking of a chain plan at the control period, effort held over it (no rclpy).

:class:`ChainDFLTracking` implements the ``ControlLaw`` protocol for the (XY)_a (nR)_u
CP-hinged chains (:mod:`.chain_flatness`, :mod:`.chain_plan`). Through the compensator the
robot is ``z^(N) = v`` per axis (``N = 2n + 2``) and

    v = z_d^(N) + sum_{j<N} f_j (z_d^(j) - z^(j)),

with ``s^N + f_{N-1} s^(N-1) + ... + f_0 = prod (s - p_i)`` for the given real poles
``p_i < 0``, makes the error ``E = (e, ..., e^(N-1))``, ``e = z_d - z``, obey ``E' = A E``.

The compensator is integrated as :class:`.flat_tracking.FlatTracking` does for n = 2: in
continuous time the closed loop is exactly that linear flow, so at a tick at ``t`` the law

1. forms ``E(t)`` from the measurement and its compensator state ``xi(t)``
   (:meth:`.ChainFlatness.jet_from_state`);
2. predicts the flat state at ``t + h/2`` and ``t + h`` as ``z_d^(j) - [expm(A s) E(t)]_j``;
3. holds the period average of the continuous effort, by Simpson's rule on the predictions
   at ``t``, ``t + h/2``, ``t + h`` (the effort at a predicted state is the jet -> state map
   at ``(z, ..., z^(N-1), v)``; it equals :meth:`.ChainFlatness.compensator` there). The
   average is then exact to O(h^4); the midpoint value alone (``hold_rule="midpoint"``, the
   n = 2 law's choice) is O(h^2) and leaves ~4x larger tracking errors at 1 kHz;
4. keeps ``xi(t + h)`` of the end-of-period prediction for the next tick (a tick at another
   time re-propagates from the last ``E``).

Phases
------
``"waiting"`` (before ``start_time``): PFL hold of the carriage at the plan's start.
``"tracking"`` (``0 <= t < T``). After ``T``, ``"hold"`` (``done``): with gravity the same
feedback with the final plan point as a constant reference (a hanging or inverted rest is a
regular point, so the errors keep converging); without gravity a rest is singular for the
DFL (``z'' = 0``), so the carriage is held by PFL (``a = kp (x_goal - x) - kd x'``; a robot
at rest stays at rest, residual link errors are not corrected; note says so).
``"singular_hold"``: a regularity loss (some ``s_i`` changes sign or the map is not finite);
the carriage is braked (``a = -kd x'``) for good. Efforts are clipped to ``effort_limit``
(note says so); non-finite measurements give zero effort and a note.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from uam_control.laws.control_law import ControlOutput

from .chain_flatness import ChainFlatness
from .chain_plan import ChainRestPlan

__all__ = ["ChainDFLTracking", "gains_from_poles"]


def gains_from_poles(poles, order: int) -> np.ndarray:
    """``(f_0, ..., f_{N-1})`` of ``prod (s - p_i)`` for ``N = order`` real poles < 0.

    Parameters
    ----------
    poles : float or array_like
        A positive float ``p`` puts all poles at ``-p``; else ``order`` real negative poles
        (1/s).

    Raises
    ------
    ValueError
        Naming ``poles`` when not ``order`` finite real values < 0 (not Hurwitz).
    """
    if np.isscalar(poles):
        p = float(poles)
        if not (math.isfinite(p) and p > 0.0):
            raise ValueError(f"poles: a single value p puts all poles at -p and must be > 0, "
                             f"got {poles!r}")
        pts = np.full(order, -p)
    else:
        pts = np.asarray(poles, dtype=float).reshape(-1)
        if pts.shape != (order,):
            raise ValueError(f"poles: need {order} real poles (2n + 2), got {pts.size}")
        if not np.all(np.isfinite(pts)) or np.any(pts >= 0.0):
            raise ValueError(f"poles: must be real and < 0 (Hurwitz), got {pts.tolist()}")
    return np.poly(pts)[1:][::-1].copy()


class ChainDFLTracking:
    """Tracking of a :class:`.ChainRestPlan` through the dynamic compensator.

    Parameters
    ----------
    flatness : ChainFlatness
        The controller's maps (its ``model`` is used by the PFL holds).
    plan : ChainRestPlan
        Plan time 0 is ``start_time``; the compensator starts at ``plan.xi_start``.
    poles : float or array_like of 2n + 2
        Error poles (1/s), see :func:`gains_from_poles`.
    effort_limit : array_like, shape (2,)
        Slide force bounds (N).
    control_period : float
        ``h`` (s) over which the effort is held.
    start_time : float, optional
        ``time`` of plan time 0 (default: the first ``update``).
    hold_gains : (float, float)
        ``(kp, kd)`` (1/s^2, 1/s) of the PFL holds.
    hold_rule : {"simpson", "midpoint"}
        The held effort: the Simpson average of the continuous effort over the period
        (from the predictions at t, t + h/2, t + h; O(h^4)) or its midpoint value (O(h^2),
        as :class:`.flat_tracking.FlatTracking`).

    Notes
    -----
    ``update`` returns ``effort`` (n + 2,) (zero on the hinges), ``acceleration`` (2,) the
    mid-period slide accelerations, ``reference_position`` / ``reference_velocity`` the
    plan's joint values (the goal after T), ``extras``: ``xi``, ``z_error`` ((N, 2), rows
    ``e^(j)``), ``v``, ``magnitudes`` (s_i, mid-period).
    """

    name = "dfl_tracking"

    def __init__(self, flatness: ChainFlatness, plan: ChainRestPlan, poles, effort_limit,
                 control_period, start_time=None, *, hold_gains=(4.0, 4.0),
                 hold_rule="simpson"):
        h = float(control_period)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"control_period: must be > 0 s, got {control_period!r}")
        lim = np.asarray(effort_limit, dtype=float).reshape(-1)
        if lim.shape != (2,) or not np.all(lim > 0.0):
            raise ValueError(f"effort_limit: expected 2 values > 0 (N), got {lim.tolist()}")
        self.flatness, self.plan, self.period, self.limit = flatness, plan, h, lim
        self.n = flatness.n
        self.N = 2 * self.n + 2
        self.f = gains_from_poles(poles, self.N)
        A = np.zeros((self.N, self.N))
        A[:-1, 1:] = np.eye(self.N - 1)
        A[-1] = -self.f
        self.A = A
        self._phis = np.stack([np.eye(self.N), expm(A * 0.5 * h), expm(A * h)])
        if hold_rule not in ("simpson", "midpoint"):
            raise ValueError(f"hold_rule: 'simpson' or 'midpoint', got {hold_rule!r}")
        self.hold_rule = hold_rule
        self.start_time = None if start_time is None else float(start_time)
        self.kp, self.kd = (float(g) for g in hold_gains)
        self.gravity = bool(np.any(flatness.g != 0.0))
        goal_jet = np.zeros((self.N + 1, 2))
        goal_jet[0] = plan.jet(plan.duration)[0]
        self._rest_jet = goal_jet          # the final plan point, held after T
        self.reset()

    def reset(self) -> None:
        """Forget the run (the next ``update`` starts the plan again)."""
        self._t0 = self.start_time
        self._xi = None
        self._t_pred = self._xi_pred = None
        self._t_last = self._E_last = None
        self._phase = "tracking"
        self._stop_note = ""
        self.stats = {"clipped": 0, "repropagations": 0}

    # ------------------------------------------------------------------ helpers
    def _reference(self, s):
        """Reference jets ``(..., N + 1, 2)`` at plan times ``s``: the plan, or after T (with
        gravity) the final point held."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        out = self.plan.jet(s)
        if self.gravity:
            out[s >= self.plan.duration] = self._rest_jet
        return out

    def _pfl(self, q, qd, acc):
        """Slide forces giving slide accelerations ``acc`` on the model (PFL, eq. 4)."""
        model = self.flatness.model
        M, bias = model.inertia(q), model.bias(q, qd)
        u = slice(2, None)
        qdd_u = np.linalg.solve(M[u, u], -bias[u] - M[u, :2] @ acc)
        return M[:2, :2] @ acc + M[:2, u] @ qdd_u + bias[:2]

    def _output(self, force, acc, s, phase, done=False, note="", extras=None, ref=None):
        force = np.asarray(force, dtype=float)
        if not np.all(np.isfinite(force)):
            force = np.zeros(2)
            note = (note + "; " if note else "") + "non-finite effort replaced by 0"
        clipped = np.clip(force, -self.limit, self.limit)
        if np.any(clipped != force):
            self.stats["clipped"] += 1
            note = (note + "; " if note else "") + "effort clipped to limits"
        q_ref, qd_ref = self.plan.reference(s) if ref is None else ref
        return ControlOutput(effort=np.r_[clipped, np.zeros(self.n)],
                             acceleration=np.asarray(acc, dtype=float),
                             reference_position=np.asarray(q_ref, dtype=float),
                             reference_velocity=np.asarray(qd_ref, dtype=float), phase=phase,
                             done=done, note=note, extras=extras or {})

    def _hold_carriage(self, q, qd, target, kp, s, phase, done, note):
        acc = kp * (target - q[:2]) - self.kd * qd[:2]
        return self._output(self._pfl(q, qd, acc), acc, s, phase, done, note)

    def _stop(self, q, qd, s, note):
        self._phase, self._stop_note = "singular_hold", note
        return self._hold_carriage(q, qd, q[:2], 0.0, s, "singular_hold", False, note)

    # ------------------------------------------------------------------ the tick
    def update(self, time: float, q, qdot) -> ControlOutput:
        """One control tick.

        Parameters
        ----------
        time : float
            Current time (s).
        q, qdot : array_like, shape (n + 2,)
            Measured joints (x, y, relative hinge angles) and rates.
        """
        try:
            time = float(time)
            q = np.asarray(q, dtype=float).reshape(-1)
            qd = np.asarray(qdot, dtype=float).reshape(-1)
            ok = (q.shape == qd.shape == (self.n + 2,) and math.isfinite(time)
                  and np.all(np.isfinite(q)) and np.all(np.isfinite(qd)))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            nan = np.full(self.n + 2, np.nan)
            return ControlOutput(effort=np.zeros(self.n + 2), acceleration=np.zeros(2),
                                 reference_position=nan, reference_velocity=nan,
                                 phase=self._phase, note="invalid measurement (NaN/inf or "
                                                         "wrong length): zero effort")
        if self._t0 is None:
            self._t0 = time
        s = time - self._t0
        T = self.plan.duration
        if self._phase == "singular_hold":
            return self._hold_carriage(q, qd, q[:2], 0.0, s, "singular_hold", False,
                                       f"{self._stop_note} (earlier); braking")
        if s < 0.0:
            return self._hold_carriage(q, qd, self.plan.q_start[:2], self.kp, s, "waiting",
                                       False, "")
        if s >= T - 1e-9 and not self.gravity:
            note = "" if self._phase == "hold" else ("DFL singular at a rest without gravity "
                                                     "(z'' = 0): carriage held by PFL")
            self._phase = "hold"
            return self._hold_carriage(q, qd, self.plan.q_goal[:2], self.kp, s, "hold", True,
                                       note)
        phase = "tracking" if s < T - 1e-9 else "hold"
        self._phase = phase
        try:
            return self._track(time, s, q, qd, phase)
        except (ValueError, ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError) as exc:
            return self._stop(q, qd, s, f"DFL computation failed ({exc}); singular hold")

    def _compensator_state(self, time, s):
        """xi at this tick: the last prediction, a re-propagation, or the plan's start."""
        if self._xi is None:
            return np.asarray(self.plan.xi_start, dtype=float), ""
        if abs(time - self._t_pred) <= 1e-9:
            return self._xi_pred, ""
        dt = time - self._t_last
        if dt <= 0.0:
            return self._xi, "" if dt == 0.0 else "time went backwards: xi kept"
        self.stats["repropagations"] += 1
        E = expm(self.A * dt) @ self._E_last
        Z = self._reference(s)[0, :self.N] - E
        return (self.flatness.xi_from_jet(Z, self.plan.branches[-1]),
                f"compensator re-propagated over {dt:.6g} s (period {self.period:g} s)")

    def _track(self, time, s, q, qd, phase):
        f, N, h = self.flatness, self.N, self.period
        xi, note = self._compensator_state(time, s)
        D = self._reference([s, s + 0.5 * h, s + h])
        E = D[0, :N] - f.jet_from_state(q, qd, xi)
        # Predicted errors at t, t + h/2, t + h of the continuous closed loop, and the flat
        # states there with their v (z^(N) = v): the jet -> state map gives the efforts.
        Es = np.einsum("kij,jc->kic", self._phis, E)
        v = D[:, N] + np.einsum("j,kjc->kc", self.f, Es)
        rows = 3 if self.hold_rule == "simpson" else 1
        pick = slice(0, 3) if rows == 3 else slice(1, 2)
        jets = np.concatenate([D[pick, :N] - Es[pick], v[pick, None]], axis=1)
        st = f.state_from_jet(jets, self.plan.branches)
        xi_next = f.xi_from_jet(D[2, :N] - Es[2], self.plan.branches[-1])
        mid = rows // 2
        mags = st.magnitudes[mid]
        regular = (np.all(np.isfinite(st.magnitudes)) and np.all(np.isfinite(xi_next))
                   and np.all(np.sign(st.magnitudes) == self.plan.branches))
        if not regular:
            return self._stop(q, qd, s, f"regularity lost at plan time {s:.3f} s (s_i = "
                                        f"{np.round(mags, 4).tolist()}, branches "
                                        f"{self.plan.branches}); braking the carriage")
        # Held effort: the period average of the continuous effort (Simpson, O(h^4)) or its
        # midpoint value (O(h^2)).
        force = (st.force[0] + 4.0 * st.force[1] + st.force[2]) / 6.0 if rows == 3 \
            else st.force[0]
        self._xi, self._t_last, self._E_last = xi, time, E
        self._xi_pred, self._t_pred = xi_next, time + h
        extras = {"xi": xi, "z_error": E, "v": v[1], "magnitudes": mags}
        ref = (self.plan.q_goal, np.zeros(self.n + 2)) if phase == "hold" else None
        return self._output(force, st.qddot[mid, :2], s, phase, phase == "hold", note, extras,
                            ref)
