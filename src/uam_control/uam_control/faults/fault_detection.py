"""Actuator fault detection, isolation and identification from momentum residuals (no rclpy).

Inputs are only what the supervisor sees: measured ``q``, ``qdot`` and the
*commanded* efforts. The residual ``r`` of
:class:`uam_control.estimation.momentum_observer.MomentumObserver` follows
``r' = K (tau_delivered - tau_cmd - r)`` joint by joint, so:

Detection
    ``|r_i| > th_i`` for ``persistence`` consecutive samples, with
    ``th_i = threshold_floor + noise_sigmas * n_i + bound_margin * F[b_i]``:
    ``n_i`` the residual's noise std and ``b_i`` the bound of the model's effort
    error at this sample (:class:`~uam_control.faults.residual_bounds.ResidualBounds`:
    both from the configured model uncertainty and sensor noise), ``F`` the residual's
    own first-order filter (a model error reaches the residual through it).
Detectability
    A fault shows in the residual only as the effort it fails to deliver: a joint
    asked for less than its threshold (``F[|tau_cmd,i|] <= th_i``) cannot be checked
    (:attr:`FaultDetector.unchecked`). A fault that strikes then is isolated once the
    joint's effort is next demanded; its report gives the time since which the joint
    could be checked (``demanded_time``) and, when the residual left its band no later
    than ``DEMAND_SLACK`` after it, says that the fault may have struck earlier.
Isolation
    The joint whose residual crossed (structural: an actuator fault on joint
    ``j`` leaves the other residuals at zero with an exact model).
Onset
    The time of the last sample before detection at which
    ``|r_i| <= onset_band * th_i`` (the residual was in its noise band); the
    fault acts from that sample on.
Kind
    Over the samples from the onset estimate to the report, the residual is
    compared with what each kind predicts through the same filter
    (``a = exp(-K dt)``, started at the onset)::

        gain model   delivered = f tau_cmd :  r = a^m r_0 + f F[tau_cmd] - F[told]
        stuck model  delivered = s         :  r = a^m r_0 + s F[1] - F[told]

    (``told``: the effort the observer was told the joint received, the command
    until a report, what the report said afterwards), so ``f`` and ``s`` are absolute
    also when a reported joint is checked again.

    ``f`` and ``s`` by least squares. The stuck model wins when its squared
    error is below ``stuck_ratio`` times the gain model's and ``|s|`` exceeds
    the noise part of the threshold (stuck near zero is a torque loss); otherwise
    ``f < loss_fraction`` -> ``torque_loss``, ``f < 1 - partial_margin`` ->
    ``partial``, else ``unknown`` (e.g. an external push). Telling stuck from
    partial needs the command to vary after the onset; with a constant command
    the two are the same physics and the gain model is reported.
    ``classification_window`` (s, after detection) trades the report's delay
    for the quality of this estimate.
Passive joints
    Cannot fail. Their residual is a model-consistency check: the same
    threshold test on a passive joint sets :attr:`FaultDetector.model_mismatch`
    (latched, with the joints and the time) and every later report carries
    ``model_consistent=False``; it is never reported as an actuator fault.
    With ``inhibit_on_mismatch`` the detector stops reporting instead
    (default off: an unknown friction or a payload must not mask a real
    actuator failure; the supervisor sees the flag and decides).

A reported joint is not checked again until :meth:`FaultDetector.rearm` (the
monitor re-arms it once it feeds what the report said the actuator delivers: a wrong
estimate, or an actuator that gets worse, is then reported again). After a reset of the robot's state, :meth:`FaultDetector.restart` starts the
sample history again and keeps the reports made. The settings are
:class:`~uam_control.faults.fault_settings.FaultDetectionSettings`; the observer
and the detector together are :class:`~uam_control.faults.fault_monitor.FaultMonitor`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from uam_control.faults.fault_settings import FaultDetectionSettings
from uam_control.kernels.detector_kernels import detector_step
from uam_control.kernels.jit import as_carray

__all__ = ["FaultReport", "FaultDetector", "KINDS", "HISTORY"]

#: Kinds a report can carry (as in uam_msgs/msg/ActuatorFault KIND_*).
KINDS = ("unknown", "torque_loss", "partial", "stuck")

#: s: a residual that leaves its band this soon after the joint could be checked again
#: may come from a fault that struck while it could not.
DEMAND_SLACK = 0.01

#: Samples of history kept for the onset and kind estimates (2 s at 1 kHz: the onset
#: search and the classification window need a few tens).
HISTORY = 2000


def _per_joint(value, n: int) -> np.ndarray:
    """``value`` (one number, or one per joint) as a C float64 array of shape (n,)."""
    arr = as_carray(value)
    return arr if arr.shape == (n,) else as_carray(np.broadcast_to(arr, (n,)))


@dataclass(frozen=True)
class FaultReport:
    """One detected and isolated actuator fault.

    Attributes
    ----------
    joint : int
        Joint index in the robot's order.
    joint_name : str
    kind : str
        One of :data:`KINDS`.
    onset_time : float
        s, estimate: last sample at which the residual was in its noise band.
    detection_time : float
        s, first sample of the persistent threshold crossing.
    isolation_time : float
        s, sample at which the report was made (detection, persistence and the
        classification window elapsed).
    residual : float
        N or N m, residual at ``detection_time``.
    threshold : float
        N or N m, its threshold then.
    delivered_fraction : float
        Estimated delivered / commanded effort (gain model); NaN for ``stuck``.
    stuck_effort : float
        N or N m, estimated constant delivered effort for ``stuck``, else NaN.
    fit_error : float
        RMS of the chosen model's fit of the residual (N or N m).
    model_consistent : bool
        False if a passive joint's residual had flagged a model mismatch.
    demanded_time : float
        s, since when the joint had been asked for more effort than its threshold
        (checkable) at detection; NaN if it never was (e.g. stuck while commanded 0).
    """

    joint: int
    joint_name: str
    kind: str
    onset_time: float
    detection_time: float
    isolation_time: float
    residual: float
    threshold: float
    delivered_fraction: float
    stuck_effort: float = math.nan
    fit_error: float = math.nan
    model_consistent: bool = True
    demanded_time: float = math.nan
    refines: bool = False          # a joint reported before, checked again against that

    @property
    def waited_for_demand(self) -> bool:
        """Whether the fault showed only once the joint's effort was demanded again (it
        may have struck earlier, while the joint could not be checked)."""
        return (math.isfinite(self.demanded_time)
                and self.onset_time <= self.demanded_time + DEMAND_SLACK)

    def message(self) -> str:
        """A human-readable one-liner."""
        what = {"torque_loss": "lost its torque",
                "partial": f"delivers {self.delivered_fraction:.2f} of the command",
                "stuck": f"is stuck at {self.stuck_effort:.3g}",
                "unknown": "misbehaves (unknown kind)"}[self.kind]
        waited = (f" (it carried too little effort to be checked until "
                  f"{self.demanded_time:.3f} s: the fault may have struck earlier; isolated "
                  f"once its effort was demanded)" if self.waited_for_demand else "")
        return (f"actuator of '{self.joint_name}' {what}: onset ~{self.onset_time:.3f} s, "
                f"residual {self.residual:.3g} > {self.threshold:.3g} at "
                f"{self.detection_time:.3f} s, isolated at {self.isolation_time:.3f} s"
                + waited + ("" if self.model_consistent else " (model mismatch flagged)")
                + (" (refines its earlier report)" if self.refines else ""))


@dataclass
class _Joint:
    count: int = 0              # consecutive samples above threshold
    crossing: int = -1          # sample index of the first of them
    detected: int = -1          # sample index of the crossing of a confirmed detection
    detected_time: float = math.nan
    detected_residual: float = math.nan
    detected_threshold: float = math.nan
    onset: int = -1             # sample index of the onset estimate
    demanded_time: float = math.nan
    reported: bool = False
    alarm: bool = False         # passive joints: current mismatch alarm
    checkable: bool = False     # asked for more effort than the threshold
    since: int = -1             # sample index from which its history may be used
    checkable_since: float = math.nan


class FaultDetector:
    """Threshold, persistence, isolation and identification on residual samples.

    Parameters
    ----------
    joint_names : sequence of str
    actuated : sequence of bool
        Which joints have an actuator that can fail; the others are passive
        (model-consistency check only).
    settings : FaultDetectionSettings, optional
        Checked for these joints (ValueError naming a bad field).
    compiled : bool
        Do the per-sample arithmetic (filters, thresholds, the per-joint tests) in the
        numba kernel :func:`~uam_control.kernels.detector_kernels.detector_step`
        (default); False: in its Python reference function (for tests).

    Attributes
    ----------
    gain : ndarray, shape (n,)
        Per joint, robot order: residual gain K (1/s).
    thresholds : ndarray, shape (n,)
        N or N m, at the last sample.

    Notes
    -----
    Feed it with :meth:`update` once per residual sample (see
    :class:`FaultMonitor` for the observer and the detector together).
    """

    def __init__(self, joint_names: Sequence[str], actuated: Sequence[bool],
                 settings: FaultDetectionSettings | None = None, compiled: bool = True):
        self.joint_names = tuple(joint_names)
        n = len(self.joint_names)
        self.n = n
        self.actuated = np.array(actuated, dtype=bool)
        if self.actuated.shape != (n,):
            raise ValueError(f"actuated: expected {n} booleans, got {actuated!r}")
        self.settings = (settings or FaultDetectionSettings()).checked(self.joint_names)
        gains = self.settings.per_joint("gain", self.joint_names)
        self.gain = np.array([gains[name] for name in self.joint_names], dtype=float)
        self.compiled = bool(compiled)
        self._step = detector_step if compiled else detector_step.py_func
        self._zeros = np.zeros(n)       # stands for a bound or noise not given
        self._t, self._r, self._u, self._c, self._th = (deque(maxlen=HISTORY)
                                                        for _ in range(5))
        self.reset()

    def reset(self) -> None:
        """Forget all history, detections and reports."""
        self._joints = [_Joint() for _ in range(self.n)]
        self.reports: list[FaultReport] = []
        self.model_mismatch = False
        self.model_mismatch_time = math.nan
        self.mismatch_joints: list[str] = []
        self.restart()

    def restart(self, since: float | None = None) -> None:
        """Start the sample history again (the state was set: a reset), keeping the
        reports already made (those actuators stay failed until :meth:`reset`).

        Pending detections and the passive joints' alarms are forgotten; a model
        mismatch flagged at or after sim time ``since`` (the reset, when it is learnt
        of late) is forgotten too, an earlier one stays latched.
        """
        n = self.n
        for st in self._joints:
            if not st.reported:
                st.count, st.crossing, st.detected, st.onset = 0, -1, -1, -1
                st.detected_time = st.detected_residual = st.detected_threshold = math.nan
            st.alarm = False
            st.checkable, st.checkable_since = False, math.nan
            st.since = -1
        self._k = -1
        for history in (self._t, self._r, self._u, self._c, self._th):
            history.clear()
        self.bound = np.zeros(n)      # F[model-error bound]
        self.demand = np.zeros(n)     # F[|tau_cmd|]
        self.noise_floor = np.full(n, self.settings.threshold_floor)
        self.thresholds = self.noise_floor.copy()
        self.residual = np.zeros(n)
        self.time = math.nan
        if self.model_mismatch and since is not None and self.model_mismatch_time >= since:
            self.model_mismatch = False
            self.model_mismatch_time = math.nan
            self.mismatch_joints = []

    # ------------------------------------------------------------- queries
    @property
    def isolated(self) -> list[str]:
        """Names of the joints reported as failed, in the order of their first report."""
        return list(dict.fromkeys(r.joint_name for r in self.reports))

    @property
    def pending(self) -> list[str]:
        """Joints detected but not yet reported (classification window running)."""
        return [self.joint_names[i] for i, j in enumerate(self._joints)
                if j.detected >= 0 and not j.reported]

    @property
    def unchecked(self) -> list[str]:
        """Actuated, not yet reported joints asked for too little effort to be checked now."""
        reported = {r.joint for r in self.reports}
        return [self.joint_names[i] for i in range(self.n)
                if self.actuated[i] and i not in reported
                and not self.demand[i] > self.thresholds[i]]

    def rearm(self, joint: int) -> None:
        """Check joint ``joint`` again from the next sample on (its report stays): the
        caller now feeds what the report said the actuator delivers, so a residual that
        leaves its band again means the estimate was wrong or the actuator got worse."""
        st = self._joints[joint]
        st.reported = False
        st.count, st.crossing, st.detected, st.onset = 0, -1, -1, -1
        st.detected_time = st.detected_residual = st.detected_threshold = math.nan
        st.since = self._k + 1

    def _index(self, k: int) -> int:
        """Position in the history deques of absolute sample index k (or -1)."""
        pos = len(self._t) - 1 - (self._k - k)
        return pos if pos >= 0 else -1

    # -------------------------------------------------------------- update
    def update(self, t: float, residual, tau_cmd, bound=None, noise=None,
               told=None, unjudged=None, interval=None) -> list[FaultReport]:
        """Take one residual sample; return the reports made at this sample.

        Parameters
        ----------
        t : float
            Sample time, s (increasing).
        residual : array_like, shape (n,)
            Momentum residual at ``t`` (N or N m).
        tau_cmd : array_like, shape (n,)
            The command held over the interval ending at ``t`` (the one the
            observer was given).
        bound : array_like, shape (n,), optional
            N or N m, bound of the model's effort error over the interval
            (:meth:`ResidualBounds.model_error`, plus any pairing margin); default 0.
        noise : array_like, shape (n,), optional
            N or N m, std of the residual's noise (:meth:`ResidualBounds.noise_std`);
            default 0.
        told : array_like, shape (n,), optional
            The effort the observer was told each joint received, when it differs from
            ``tau_cmd`` (after a report: what the report said the actuator delivers);
            default ``tau_cmd``. Kinds and fractions are fitted against ``tau_cmd``.
        unjudged : array_like of bool, shape (n,), optional
            Joints whose residual holds an effort no actuator made (a joint at its end
            stop, and until that has left the residual): not judged at this sample.
        interval : float, optional
            s, the interval the residual sample covers, for the first sample after a
            (re)start: its bound is then filtered over it like the residual (without
            it the first sample is judged against the floor alone).
        """
        n, c = self.n, self.settings
        r = as_carray(residual)
        cmd = as_carray(tau_cmd)
        u = cmd if told is None else as_carray(told)
        if r.shape != (n,) or u.shape != (n,) or cmd.shape != (n,):
            raise ValueError(f"residual, tau_cmd, told: expected shape ({n},)")
        b = self._zeros if bound is None else _per_joint(bound, n)
        filtering = self._k >= 0 or (interval is not None and interval > 0.0)
        dt = 0.0
        if filtering:
            dt = float(t) - self._t[-1] if self._k >= 0 else float(interval)
            if not dt > 0.0:
                raise ValueError(f"t: must increase, got {t} after {self._t[-1]}")
        self._k += 1
        out = np.empty((4, n))                  # fresh arrays: a caller may hold the last
        tests = np.empty((2, n), dtype=bool)
        self._step(dt, filtering, self.gain, b, u, r,
                   self._zeros if noise is None else _per_joint(noise, n), noise is not None,
                   float(c.threshold_floor), float(c.noise_sigmas), float(c.bound_margin),
                   self.bound, self.demand, out, tests)
        self.bound, self.demand, self.noise_floor, th = out
        checkable_now, above_now = tests.tolist()   # Python bools: cheap in the loop
        self.thresholds = th
        self.residual = r.copy()
        self.time = float(t)
        self._t.append(float(t))
        self._r.append(r.copy())
        self._u.append(u.copy())
        self._c.append(cmd.copy())
        self._th.append(th.copy())
        k = self._k
        reports = []
        for i, st in enumerate(self._joints):
            if st.reported:
                continue
            if unjudged is not None and unjudged[i]:
                st.count, st.checkable = 0, False
                continue
            checkable = checkable_now[i]
            if checkable and not st.checkable:
                st.checkable_since = float(t)
            st.checkable = checkable
            if above_now[i]:
                if st.count == 0:
                    st.crossing = k
                st.count += 1
            else:
                st.count = 0
            if not self.actuated[i]:
                alarm = st.count >= c.persistence
                if alarm and not st.alarm:
                    name = self.joint_names[i]
                    if not self.model_mismatch:
                        self.model_mismatch_time = self._t[max(self._index(st.crossing), 0)]
                    self.model_mismatch = True
                    if name not in self.mismatch_joints:
                        self.mismatch_joints.append(name)
                st.alarm = alarm
                continue
            if st.detected < 0 and st.count >= c.persistence:
                st.demanded_time = st.checkable_since if st.checkable else math.nan
                st.detected = st.crossing
                p = max(self._index(st.crossing), 0)
                st.detected_time = self._t[p]
                st.detected_residual = float(self._r[p][i])
                st.detected_threshold = float(self._th[p][i])
                st.onset = self._onset(i, st.crossing)
            if st.detected >= 0:
                if self._t[-1] - st.detected_time >= c.classification_window - 1e-9:
                    if c.inhibit_on_mismatch and self.model_mismatch:
                        continue
                    report = self._report(i, st)
                    st.reported = True
                    self.reports.append(report)
                    reports.append(report)
        return reports

    # ----------------------------------------------------------- estimates
    def _onset(self, i: int, crossing: int) -> int:
        band = self.settings.onset_band
        pos = max(self._index(crossing), 0)
        first = max(self._index(self._joints[i].since), 0)
        while pos > first:
            pos -= 1
            if abs(self._r[pos][i]) <= band * self._th[pos][i]:
                break
        return self._k - (len(self._t) - 1 - pos)

    def _report(self, i: int, st: _Joint) -> FaultReport:
        c = self.settings
        kb = max(self._index(st.onset), 0)  # last in-band sample (coarse onset)
        p_start = max(kb - c.onset_search, self._index(st.since), 0)
        t = np.array([self._t[p] for p in range(p_start, len(self._t))])
        r = np.array([self._r[p][i] for p in range(p_start, len(self._t))])
        # the effort the observer was told the joint received, and the command
        b = np.array([self._u[p][i] for p in range(p_start, len(self._t))])
        u = np.array([self._c[p][i] for p in range(p_start, len(self._t))])
        # Filters started at p_start; index j = sample p_start + j (j = 0 is the start).
        la = np.concatenate(([0.0], np.cumsum(-self.gain[i] * np.diff(t))))  # log of a-products
        cmd_all, told_all, psi_all = np.zeros(len(t)), np.zeros(len(t)), np.zeros(len(t))
        for j in range(1, len(t)):
            a = math.exp(la[j] - la[j - 1])
            cmd_all[j] = a * cmd_all[j - 1] + (1.0 - a) * u[j]
            told_all[j] = a * told_all[j - 1] + (1.0 - a) * b[j]
            psi_all[j] = a * psi_all[j - 1] + (1.0 - a)
        best = None
        for j0 in range(0, kb - p_start + 1):
            # Fault from sample j0 on: filters restarted at j0 by superposition. The
            # residual is F[delivered - told]: y + F[told] is F[delivered], fitted as
            # f F[command] (gain) or s F[1] (stuck), both absolute.
            dec = np.exp(la[j0 + 1:] - la[j0])
            phi = cmd_all[j0 + 1:] - dec * cmd_all[j0]
            psi = psi_all[j0 + 1:] - dec * psi_all[j0]
            delivered = (r[j0 + 1:] - dec * r[j0]) + (told_all[j0 + 1:] - dec * told_all[j0])
            # Before j0: no fault, the residual decays from its value at the start.
            pre = r[1:j0 + 1] - np.exp(la[1:j0 + 1]) * r[0]
            sse_pre = float(pre @ pre)
            pp = float(phi @ phi)
            frac = float(phi @ delivered) / pp if pp > 0.0 else 0.0
            sse_gain = float(np.sum((delivered - frac * phi) ** 2))
            qq = float(psi @ psi)
            stuck = float(psi @ delivered) / qq if qq > 0.0 else 0.0
            sse_stuck = float(np.sum((delivered - stuck * psi) ** 2))
            total = sse_pre + min(sse_gain, sse_stuck)
            if best is None or total < best[0]:
                best = (total, j0, frac, sse_gain, stuck, sse_stuck, len(phi))
        _, j0, frac, sse_gain, stuck, sse_stuck, m = best
        if sse_stuck < c.stuck_ratio * sse_gain and abs(stuck) > self.noise_floor[i]:
            kind, frac_out, stuck_out, sse = "stuck", math.nan, stuck, sse_stuck
        else:
            stuck_out, sse = math.nan, sse_gain
            if frac < c.loss_fraction:
                kind = "torque_loss"
            elif frac < 1.0 - c.partial_margin:
                kind = "partial"
            else:
                kind = "unknown"
            frac_out = frac
        return FaultReport(
            joint=i, joint_name=self.joint_names[i], kind=kind,
            onset_time=float(t[j0]), detection_time=float(st.detected_time),
            isolation_time=float(self._t[-1]), residual=st.detected_residual,
            threshold=st.detected_threshold, delivered_fraction=float(frac_out),
            stuck_effort=float(stuck_out), fit_error=math.sqrt(sse / max(m, 1)),
            model_consistent=not self.model_mismatch,
            demanded_time=st.demanded_time)
