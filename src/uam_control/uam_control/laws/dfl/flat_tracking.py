"""DFL tracking of a plan at 1 kHz with the effort held over each period (no rclpy).

:class:`FlatTracking` implements the ``ControlLaw`` protocol. Per tick it computes the
flat outputs ``z^(j)`` from the measured ``(q, qdot)`` and its compensator state ``xi``,
the new input ``v`` of eq. (18), the base acceleration ``a`` of the compensator (eqs.
13-15 in jet coordinates, ERRATA 6 corrected) and the effort of eq. (4) with its own
model (zero on q3, q4), clipped to the limits.

Discrete compensator
--------------------
In continuous time the closed loop (11)+(13)-(15)+(18) is, in flat coordinates,
exactly the linear error flow ``E(t + s) = expm(A s) E(t)`` (``E = (e, ..., e^(5))``,
``e = z_d - z``, one 6x6 companion matrix per output). So the law does not integrate the
compensator numerically: at the tick at ``t`` it

1. forms ``E(t)`` from the measurement and ``xi(t)``;
2. predicts ``z^(j)`` at ``t + h/2`` and ``t + h`` as ``z_d^(j) - [expm(A s) E(t)]_j``
   (matrices precomputed for the nominal period ``h``);
3. maps the mid-period prediction back to ``(q, qdot, xi)`` (inverse flatness map) and
   evaluates the ideal continuous effort there: the held effort is the midpoint value,
   which equals the period average of the continuous effort to O(h^2), so the plant
   under the zero-order hold follows the continuous closed loop with an O(h^3) local
   error instead of the O(h^2) of holding the value at ``t``;
4. keeps ``xi(t + h)`` from the end-of-period prediction (only ``z'', ..., z^(5)`` are
   needed, no angle branch) for the next tick.

This is the exact flow of the continuous compensator along the controller's model, at the
cost of two inverse maps per tick. Steps 1-4 (and the plan's joint reference) run as one
compiled kernel, :func:`uam_control.kernels.dfl_kernels.dfl_track`; ``compiled=False``
runs the Python reference, which the kernel also hands a singular tick to.

If the next tick does not come at ``t + h`` the flow is recomputed for the actual interval
``dt``: for jitter (``|dt - h| <= h/2``) as ``expm(A (dt - h)) expm(A h) E`` with a short
Taylor polynomial (~10 us), for longer gaps
(up to 100 h) with ``scipy.linalg.expm`` (note says so); after a longer gap, or if time
goes backwards, ``xi`` is re-initialized from the plan (note says so). The held effort is
computed for the nominal period, so jitter costs accuracy (random +-10 % periods: goal
error 7e-5 instead of 2e-5 on the paper's example).

Starting from a moving state
----------------------------
The compensator starts at the plan's ``xi_start``, the value a plan from
:func:`.plan_from_state` computed its start conditions with, ``flat_outputs(model, q,
qdot, xi_start)``; so at the first tick the flat-output error is zero (to round-off) and
the law tracks at once, e.g. after a switch to DFL when the q3, q4 actuators fail.

After T
-------
A rest state is a singular point of the compensator (z'' = xi1 e4 must vanish there),
so the DFL cannot hold the goal. At ``t >= T`` the law switches to phase ``"hold"``:
PFL with ``a = kp (x_goal - x) - kd xdot`` on the base (same for y), which keeps a robot
that arrived at rest at rest (a = 0 there) and does not correct residual link errors.
``done`` is True in that phase.

Run-time regularity (17)
------------------------
* ``xi1`` below ``xi1_floor`` (or of the wrong sign) after a disturbance: ``xi1`` is
  reset to the plan's value at that time, as the paper suggests (note ``"xi1 reset"``);
  the feedback then absorbs the jump.
* ``|cos q4| < c34_min`` (link 4 nearly orthogonal to link 3): the DFL is singular;
  the law enters phase ``"singular_hold"`` for good (until :meth:`FlatTracking.reset`),
  braking the base with PFL ``a = -kd xdot`` (note says why).
* A flat output farther than ``tracking_error_limit`` (m) from the plan, beyond the error
  it started with (a model off by a few %: the flat outputs computed with it are not the
  plant's, and no gain recovers the plan): phase ``"tracking_lost"`` for good, braking
  the base like the singular hold, note with the error. The supervisor then gives the
  goal up with that note.
* Non-finite measurements: zero effort, phase unchanged, note ``"invalid measurement"``.
No NaN leaves :meth:`FlatTracking.update`.
"""

from __future__ import annotations

import math
import time as _time

import numpy as np

from uam_control.kernels.control_kernels import use_compiled
from uam_control.kernels.dfl_kernels import OUT_SIZE, dfl_parameters, dfl_track, dfl_workspace
from uam_control.laws.control_law import ControlOutput
from uam_control.models.xyrr_model import XYRRModel

from .flat_outputs import XYRRFlatness
from .modes import Phase
from .plan import RestToRestPlan
from .plan_checks import C34_MIN
from .settings import DEFAULT_POLE, DEFAULT_TRACKING_ERROR_LIMIT
from .tracking import TrackingGains

__all__ = ["FlatTracking"]

# The tick reads the phases from module globals and publishes ``_value_``: on Python 3.11
# an Enum class attribute costs ~0.4 us and ``.value`` ~0.7 us, a few % of a tick.
_WAITING, _TRACKING = Phase.WAITING, Phase.TRACKING
_HOLD, _SINGULAR_HOLD, _LOST = Phase.HOLD, Phase.SINGULAR_HOLD, Phase.TRACKING_LOST


class FlatTracking:
    """Tracking of a DFL plan by eq. (18) through the dynamic compensator (Sect. VI).

    Parameters
    ----------
    model : XYRRModel
        The controller's model (PFL, flatness constants, effort limits).
    plan : RestToRestPlan
        Plan time 0 is ``start_time``. The compensator starts at ``plan.xi_start``.
    gains : TrackingGains, optional
        Eq. (18) gains (default: all poles at ``-dfl.pole``).
    period : float
        Control period h (s) over which the effort is held.
    start_time : float, optional
        Time (s, the ``time`` argument of ``update``) of plan time 0; default: the time
        of the first ``update``.
    hold_gains : (float, float)
        ``(kp, kd)`` (1/s^2, 1/s) of the base PD used after T and in singular hold.
    xi1_floor : float, optional
        Reset threshold of ``|xi1|`` (m/s^2); default 0.25 x the plan's minimum |xi1|.
    c34_min : float
        Singular-hold threshold of ``|cos q4|``.
    tracking_error_limit : float
        Flat-output error (m), beyond the one at the first tick, at which the law gives up
        (``"tracking_lost"``); 0: never.
    effort_limit : array_like, shape (4,), optional
        Clip bounds (N); default ``model.effort_limit``.
    name : str
    compiled : bool, optional
        Run the tracking tick's numeric part as :func:`uam_control.kernels.dfl_kernels.
        dfl_track` (True; needs an :class:`XYRRModel`) or as the Python reference (False);
        None: :data:`uam_control.kernels.control_kernels.COMPILED`.

    Notes
    -----
    ``update`` returns ``ControlOutput`` with ``acceleration`` = the mid-period base
    acceleration the held effort realises (m/s^2), ``reference_position`` /
    ``reference_velocity`` = the plan's joint trajectory at ``time`` (goal after T), and
    ``extras`` with ``xi`` (compensator state), ``z_error`` (ndarray (6, 2), rows
    ``e^(j)``), ``v`` (m/s^6, mid-period), ``c34``, ``psi``.
    """

    def __init__(self, model, plan: RestToRestPlan, gains: TrackingGains | None = None, *,
                 period: float = 1e-3, start_time: float | None = None,
                 hold_gains=(1.0, 2.0), xi1_floor: float | None = None,
                 c34_min: float = C34_MIN, effort_limit=None, name: str = "dfl_tracking",
                 tracking_error_limit: float = DEFAULT_TRACKING_ERROR_LIMIT,
                 compiled: bool | None = None):
        period = float(period)
        if not math.isfinite(period) or period <= 0.0:
            raise ValueError(f"{type(self).__name__}.period must be > 0, got {period!r}")
        self.model = model
        self.plan = plan
        self.gains = gains if gains is not None else TrackingGains.from_poles(DEFAULT_POLE)
        self.period = period
        self.name = name
        self.start_time = None if start_time is None else float(start_time)
        self.kp, self.kd = (float(g) for g in hold_gains)
        self.c34_min = float(c34_min)
        self.tracking_error_limit = float(tracking_error_limit)
        if not (math.isfinite(self.tracking_error_limit) and self.tracking_error_limit >= 0.0):
            raise ValueError(f"tracking_error_limit must be finite and >= 0, got "
                             f"{tracking_error_limit!r}")
        if xi1_floor is None:
            min_xi1 = (plan.report.min_xi1 if plan.report is not None
                       else min(abs(plan.xi_start[0]), abs(plan.xi_goal[0])))
            xi1_floor = 0.25 * float(min_xi1)
        self.xi1_floor = float(xi1_floor)
        lim = model.effort_limit if effort_limit is None else effort_limit
        self._lim = tuple(float(v) for v in lim)
        self._flat = XYRRFlatness(model)
        # One 26x12 matrix gives, from the error E (interleaved: E[2j+i] = e_i^(j)), the
        # predicted errors at t + h/2 (rows 0-11), at t + h (rows 12-23) and the feedback
        # part of v at t + h/2 (rows 24-25).
        ph = _interleave(self.gains.transition(0.5 * period))
        pf = _interleave(self.gains.transition(period))
        F = np.zeros((2, 12))
        for i in range(2):
            F[i, i::2] = self.gains.f[i]
        self._M = np.vstack([ph, pf, F @ ph])
        self._A = _interleave([self.gains.closed_loop_matrix(i) for i in range(2)])
        self._A_norm = float(np.abs(self._A).sum(axis=1).max())
        self._phi_cache = {}
        self._sigma = plan.xi1_sign
        self._csign = plan.c34_sign
        self._goal = [float(v) for v in plan.q_goal]
        # The kernel's constants (None: the reference runs), packed once: model and plan
        # are fixed for the law's life.
        self._kernel_params = (
            dfl_parameters(self._flat, model, period, self._sigma, self._csign,
                           plan.duration, self._lim)
            if use_compiled(compiled) and isinstance(model, XYRRModel)
            and type(model).pfl_effort_xy is XYRRModel.pfl_effort_xy else None)
        self._work = dfl_workspace(plan._P) if self._kernel_params is not None else None
        self._grid_source, self._grid = None, None
        self.reset()

    def reset(self) -> None:
        """Forget the run: next ``update`` starts the plan again (compensator re-initialized)."""
        self._t0 = self.start_time
        self._xi = None           # compensator state used at the last tick
        self._t_last = None
        self._E_last = None       # error E at the last tick, for re-propagation
        self._EE_end = None       # expm(A h) E_last
        self._t_pred = None       # time and xi of the end-of-period prediction
        self._xi_pred = None
        self._phase = _TRACKING
        self._hold_target = None
        self._stop_note = ""      # why the law stopped tracking (singular hold, lost)
        self._first_error = None  # flat-output error at the first tracking tick, m
        self.stats = dict(xi1_resets=0, clipped=0, repropagations=0)

    # ------------------------------------------------------------------ helpers
    def _clip(self, tx: float, ty: float):
        lx, ly = self._lim[0], self._lim[1]
        clipped = False
        if lx > 0.0 and abs(tx) > lx:
            tx, clipped = math.copysign(lx, tx), True
        if ly > 0.0 and abs(ty) > ly:
            ty, clipped = math.copysign(ly, ty), True
        return tx, ty, clipped

    def _output(self, tx, ty, a, q_ref, qd_ref, phase: Phase, done=False, note="",
                extras=None):
        tx, ty, clipped = self._clip(tx, ty)
        if clipped:
            self.stats["clipped"] += 1
            note = (note + "; " if note else "") + "effort clipped to limits"
        return ControlOutput(effort=np.array([tx, ty, 0.0, 0.0]), acceleration=np.array(a),
                             reference_position=np.array(q_ref),
                             reference_velocity=np.array(qd_ref), phase=phase._value_,
                             done=done, note=note, extras=extras if extras is not None else {})

    def _pfl(self, q, qd, ax, ay):
        return self.model.pfl_effort_xy(q[2], q[3], qd[0], qd[1], qd[2], qd[3], ax, ay)

    def _hold(self, q, qd, phase: Phase, done, note=""):
        """PD on the base: at the goal (``HOLD``) or braking where it is (singular)."""
        at_goal = phase is _HOLD
        if self._hold_target is None:
            self._hold_target = (self._goal[0], self._goal[1]) if at_goal else (q[0], q[1])
        gx, gy = self._hold_target
        kp = self.kp if at_goal else 0.0
        ax = kp * (gx - q[0]) - self.kd * qd[0]
        ay = kp * (gy - q[1]) - self.kd * qd[1]
        tx, ty = self._pfl(q, qd, ax, ay)
        if not (math.isfinite(tx) and math.isfinite(ty)):
            tx = ty = 0.0
            note = (note + "; " if note else "") + "non-finite hold effort replaced by 0"
        ref = self._goal if at_goal else [gx, gy, q[2], q[3]]
        return self._output(tx, ty, (ax, ay), ref, [0.0] * 4, phase, done, note)

    def _stop(self, q, qd, note, phase: Phase = _SINGULAR_HOLD):
        """Stop tracking for good (singular hold, or lost the plan): brake the base."""
        self._phase = phase
        self._stop_note = note
        return self._hold(q, qd, phase, False, note)

    # ------------------------------------------------------------------ the tick
    def update(self, time: float, q, qdot) -> ControlOutput:
        """One control tick (see the module docstring for the algorithm).

        Parameters
        ----------
        time : float
            Current time (s) (sim time in experiments).
        q, qdot : array_like, shape (4,)
            Measured joint positions/velocities (x, y, q3, q4 relative).
        """
        try:
            time = float(time)
            qv = [float(v) for v in q]
            qdv = [float(v) for v in qdot]
            ok = len(qv) == 4 and len(qdv) == 4 and math.isfinite(time) and all(
                math.isfinite(v) for v in qv + qdv)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            nan4 = [math.nan] * 4
            return ControlOutput(effort=np.zeros(4), acceleration=np.zeros(2),
                                 reference_position=np.array(nan4),
                                 reference_velocity=np.array(nan4), phase=self._phase._value_,
                                 note="invalid measurement (NaN/inf or wrong length): "
                                      "zero effort")
        if self._t0 is None:
            self._t0 = time
        s = time - self._t0
        if self._phase is _SINGULAR_HOLD or self._phase is _LOST:
            return self._hold(qv, qdv, self._phase, False,
                              f"{self._stop_note} (earlier); holding")
        if s < 0.0:
            tx, ty = self._pfl(qv, qdv, 0.0, 0.0)
            return self._output(tx, ty, (0.0, 0.0), list(self.plan.q_start),
                                list(self.plan.qdot_start), _WAITING)
        if s >= self.plan.duration - 1e-9:
            return self._after_motion(qv, qdv)
        return self._in_motion(time, s, qv, qdv)

    def _after_motion(self, q, qd) -> ControlOutput:
        """The tick at plan times >= T."""
        self._phase = _HOLD
        return self._hold(q, qd, _HOLD, True)

    def _in_motion(self, time, s, q, qd) -> ControlOutput:
        """The tick at plan times in [0, T)."""
        try:
            return self._track(time, s, q, qd)
        except (ZeroDivisionError, OverflowError, ValueError) as exc:
            return self._stop(q, qd, f"DFL computation failed ({exc}); singular hold")

    def _compensator_state(self, time, s):
        """xi at this tick: the stored prediction, a re-propagation, or the plan's start."""
        note = ""
        if self._xi is None:
            return [float(v) for v in self.plan.xi_start], note
        if self._t_pred is not None and abs(time - self._t_pred) <= 1e-9:
            return self._xi_pred, note
        dt = time - self._t_last
        if dt == 0.0:
            return self._xi, note
        if 0.0 < dt <= 100.0 * self.period:
            self.stats["repropagations"] += 1
            delta = dt - self.period
            if abs(delta) <= 0.5 * self.period:
                # Tick-time jitter (every tick in realtime mode): expm(A dt) E =
                # expm(A delta) [expm(A h) E], the bracket kept from the last tick, the
                # first factor by a Horner-form Taylor polynomial of fixed degree chosen
                # from |A delta| (~10 us). No note: jitter is not unusual.
                Ad = self._A * delta
                flow = self._EE_end
                for k in range(self._taylor_degree(abs(delta)), 0, -1):
                    flow = self._EE_end + (Ad @ flow) / k
            else:
                key = round(dt, 9)
                phi = self._phi_cache.get(key)
                if phi is None:
                    if len(self._phi_cache) > 64:
                        self._phi_cache.clear()
                    phi = _interleave(self.gains.transition(dt))
                    self._phi_cache[key] = phi
                flow = phi @ self._E_last
                note = f"compensator re-propagated over {dt:.6g} s (period {self.period:g} s)"
            Zd = self.plan.flat_rows([s])[0, :12]
            Z = (Zd - flow).tolist()
            return list(self._flat.xi_from_flat_abs(Z, self._sigma)), note
        _, _, xi, _ = self.plan.state_scalar(s)
        return list(xi), f"tick gap {dt:.6g} s: compensator re-initialized from the plan"

    def _track(self, time, s, q, qd):
        sig = self._sigma
        xi, note = self._compensator_state(time, s)
        c34 = math.cos(q[3])
        if self._csign * c34 < self.c34_min:
            return self._stop(q, qd, f"|c34| = |cos q4| = {abs(c34):.3g} < "
                                              f"{self.c34_min:g}: DFL singular (eq. 17); "
                                              "braking the base")
        if not (sig * xi[0] >= self.xi1_floor):
            _, _, xi_plan, _ = self.plan.state_scalar(s)
            note = (note + "; " if note else "") + \
                f"xi1 reset from {xi[0]:.3g} to the plan's {xi_plan[0]:.3g} m/s^2 (eq. 17)"
            xi = [xi_plan[0], xi[1], xi[2], xi[3]]
            self.stats["xi1_resets"] += 1
        if self._kernel_params is not None:
            # (The plan's polynomial matrix and anchor grid are read as they are: the
            # kernel evaluates the plan exactly as RestToRestPlan.flat_rows does.)
            out = np.empty(OUT_SIZE)    # fresh: the output's arrays are views of it
            grid = self._anchor_grid()
            err, status, clipped = dfl_track(
                out, self._kernel_params, self.plan._P, self._M, q[0], q[1], q[2], q[3],
                qd[0], qd[1], qd[2], qd[3], xi[0], xi[1], xi[2], xi[3], s, grid[0], grid[1],
                self._work)
            if not status:      # else a singular state: the reference decides
                return self._tracked(time, s, q, qd, xi, note, c34, out, err, clipped)
        return self._track_reference(time, s, q, qd, xi, note, c34)

    def _anchor_grid(self):
        """The plan's angle anchor grid as arrays for the kernel (converted once)."""
        plan = self.plan
        if self._grid_source is not plan._grid_t:
            self._grid_source = plan._grid_t
            self._grid = (np.array(plan._grid_t, dtype=np.float64),
                          np.array(plan._grid_th4, dtype=np.float64))
        return self._grid

    def _tracked(self, time, s, q, qd, xi, note, c34, out, err, clipped):
        """The rest of the tick from :func:`dfl_track`'s results (as the reference)."""
        lim = self.tracking_error_limit
        if self._first_error is None:
            self._first_error = err
        if lim > 0.0 and err > self._first_error + lim:
            return self._stop(q, qd, self._lost_note(s, err), _LOST)
        self._xi_pred = out[24:28].tolist()
        self._t_pred = time + self.period
        self._xi, self._t_last, self._E_last = xi, time, out[0:12]
        self._EE_end = out[12:24]
        if clipped:
            self.stats["clipped"] += 1
            note = (note + "; " if note else "") + "effort clipped to limits"
        v1, v2, psi = out[42:45].tolist()
        extras = {"xi": xi, "z_error": out[0:12].reshape(6, 2), "v": (v1, v2), "c34": c34,
                  "psi": psi}
        return ControlOutput(effort=out[28:32], acceleration=out[32:34],
                             reference_position=out[34:38], reference_velocity=out[38:42],
                             phase=_TRACKING._value_, done=False, note=note, extras=extras)

    def _lost_note(self, s, err):
        return (f"tracking lost at plan time {s:.3f} s: flat output {err:.3g} m from the plan "
                f"({self._first_error:.3g} m at the start; limit "
                f"{self.tracking_error_limit:g} m more, dfl.tracking_error_limit; the model "
                f"is likely off); braking the base")

    def _track_reference(self, time, s, q, qd, xi, note, c34):
        """The Python reference of the tick's numeric part (from the compensator state
        ``xi`` on)."""
        f = self._flat
        sig = self._sigma
        th3, th4 = q[2], q[2] + q[3]
        w3, w4 = qd[2], qd[2] + qd[3]
        h = self.period
        # Plan at t, t + h/2, t + h in one product (extrapolated past T for the last period).
        D = self.plan.flat_rows((s, s + 0.5 * h, s + h))
        Z = np.array(f.forward_abs(q[0], q[1], th3, th4, qd[0], qd[1], w3, w4, *xi))
        E = D[0, :12] - Z
        lim = self.tracking_error_limit
        err = max(abs(E[0]), abs(E[1]))
        if self._first_error is None:
            # A start off the plan is the feedback's to remove: the limit counts from it.
            self._first_error = err
        if lim > 0.0 and err > self._first_error + lim:
            return self._stop(q, qd, self._lost_note(s, err), _LOST)
        EE = self._M @ E
        # Mid-period state of the continuous closed loop -> held effort.
        Zm = (D[1, :12] - EE[:12]).tolist()
        v1 = float(D[1, 12] + EE[24])
        v2 = float(D[1, 13] + EE[25])
        xm, ym, t3m, t4m, xdm, ydm, w3m, w4m, m0, m1, m2, m3 = f.inverse_abs(
            Zm, sig, self._csign)
        ax, ay, _, _, psi, cDm = f.input_abs(t3m, t4m, w3m, w4m, m0, m1, m2, m3, v1, v2)
        tx, ty = self.model.pfl_effort_xy(t3m, t4m - t3m, xdm, ydm, w3m, w4m - w3m, ax, ay)
        # End-of-period compensator state for the next tick.
        Ze = (D[2, :12] - EE[12:24]).tolist()
        self._xi_pred = list(f.xi_from_flat_abs(Ze, sig))
        self._t_pred = time + h
        self._xi, self._t_last, self._E_last = xi, time, E
        self._EE_end = EE[12:24]
        if not all(math.isfinite(v) for v in (tx, ty, *self._xi_pred)):
            return self._stop(q, qd, "non-finite DFL effort (near-singular state); "
                                              "singular hold")
        q_ref, qd_ref = self.plan.reference_scalar(s, D[0, :12].tolist())
        extras = {"xi": xi, "z_error": E.reshape(6, 2), "v": (v1, v2), "c34": c34, "psi": psi}
        return self._output(tx, ty, (ax, ay), q_ref, qd_ref, _TRACKING, False, note,
                            extras)

    def _taylor_degree(self, delta: float) -> int:
        """Degree n with (|A| delta)^(n+1)/(n+1)! < 1e-16 (|A| the infinity norm)."""
        x = self._A_norm * delta
        n, term = 1, x
        while term > 1e-16 and n < 40:
            n += 1
            term *= x / n
        return n

    # ------------------------------------------------------------------ diagnostics
    def timing(self, q, qdot, n: int = 2000):
        """Median and 99th percentile of the tick time (s) at a fixed state.

        Runs ``n`` ticks on a copy of the state from plan time 0 onwards (the law is reset
        before and after).
        """
        self.reset()
        dts = []
        for k in range(n):
            t0 = _time.perf_counter()
            self.update(k * self.period, q, qdot)
            dts.append(_time.perf_counter() - t0)
        self.reset()
        dts.sort()
        return dts[len(dts) // 2], dts[min(len(dts) - 1, int(0.99 * len(dts)))]


def _interleave(phis):
    """Two 6x6 error flows -> one 12x12 on the interleaved vector ``E[2 j + i]``."""
    M = np.zeros((12, 12))
    for i in range(2):
        M[i::2, i::2] = phis[i]
    return M
