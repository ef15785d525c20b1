"""The model's mass and inertia scales, identified from the generalized momentum (no rclpy).

The controller's closed-form models are the robot file's numbers, possibly off (a study's
``model.mass_scale``, or a real robot that is not its drawing). Every closed form here is
homogeneous of degree one in the link masses and inertias (``M(q)``, ``C^T qdot``, ``g``
are sums of ``m_i d_i^2``, ``m_i d_i``, ``I_i`` ... at fixed lengths), so the plant's
momentum equation along any motion reads, per joint ``i`` and time window ``[t_a, t_b]``::

    a (Dp_m - int beta_m)_i + b (Dp_I - int beta_I)_i = int tau_i dt - f_i (q_i(t_b) - q_i(t_a))

with ``p = M qdot``, ``beta = C^T qdot - g`` split into their mass part ``_m`` and inertia
part ``_I`` (evaluated with the masses, then the inertias, doubled: ``f(2, 1) - f(1, 1)``),
``f_i`` the model's viscous friction and ``(a, b)`` the factors by which the believed
masses and inertias must be multiplied to be the plant's. A friction the model lacks,
``df_i``, adds ``- df_i Dq_i`` to the left side; it is estimated beside ``(a, b)`` (and not
used) so that unmodelled friction is not taken for a mass error. It is the fault observer's
equation (:mod:`uam_control.estimation.momentum_observer`) read the other way round: no
acceleration is measured, and ``int f qdot dt = f Dq`` exactly.

:class:`ModelCalibration` forms one such row per window and joint whose delivered effort is
known (actuated and healthy, or passive by construction: zero), and solves the least
squares for ``(a, b)``; when the data cannot tell masses from inertias (after a fault only
the base rows may be left), it solves for one common factor ``a = b``.

Rows are held back for ``lag`` seconds before they count: an actuator that fails delivers
less than it is sent, and the supervisor isolates it within ~0.05-0.1 s. When the
controller is told of a fault (a request with other failed or derated joints) that
joint's rows not yet counted are dropped (:meth:`ModelCalibration.discard_recent`), so
that no row of a failing actuator enters the estimate; from then on its rows are not
formed. The other joints' rows stand: each is its own joint's equation, exact whatever
the failed actuator delivered.

The estimate is used when a law is built, and a DFL law is rebuilt from the moving state
when the estimate has moved (see :class:`uam_control.controller.controller_core.ControllerCore`).
"""

from __future__ import annotations

import copy
import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.integrate import simpson

from uam_common.robot_spec import RobotSpec
from uam_common.settings import setting
from uam_control.kernels.calibration_kernels import normal_solve
from uam_control.kernels.jit import as_carray
from uam_control.models.closed_form import closed_form_model

__all__ = ["CalibrationSettings", "ModelCalibration", "ScaleEstimate", "calibration_summary"]


@dataclass(frozen=True)
class CalibrationSettings:
    """``calibration.*``: identification of the model's mass and inertia scales."""

    enabled: bool = setting("bool", True, "",
                            "identify the model's mass and inertia scales from the generalized "
                            "momentum and build every law with them (see model_calibration.py)")
    window: float = setting("float", 0.05, "s", "length of one momentum row", min=0.005,
                            max=10.0)
    sample_period: float = setting("float", 0.005, "s",
                                   "spacing of the model evaluations within a window "
                                   "(Simpson's rule on C^T qdot)", min=0.0005, max=1.0)
    lag: float = setting("float", 0.25, "s",
                         "rows count only this long after they end (longer than a fault's "
                         "isolation: rows of a failing actuator are dropped)", min=0.0,
                         max=60.0)
    max_std: float = setting("float", 2e-3, "",
                             "a scale is used only when its standard error is below this",
                             min=0.0, exclusive_min=True, max=1.0)
    deadband: float = setting("float", 2e-4, "",
                              "scales within this of 1 are not applied (the model is kept)",
                              min=0.0, max=0.5)
    plausible: float = setting("float", 0.5, "",
                               "estimates farther than this from 1 are refused (something "
                               "other than the masses is off)", min=0.01, max=0.99)


@dataclass(frozen=True)
class ScaleEstimate:
    """Factors that turn the believed masses and inertias into the plant's.

    Attributes
    ----------
    mass, inertia : float
        Multiply the believed link masses, inertias by these (1: as believed).
    mass_std, inertia_std : float
        Standard errors of the two factors.
    rows : int
        Momentum rows (windows x joints) behind the estimate.
    common : bool
        One factor for both (the rows could not tell them apart).
    applied : bool
        Farther from 1 than the deadband and the errors: the laws use it.
    """

    mass: float
    inertia: float
    mass_std: float
    inertia_std: float
    rows: int
    common: bool
    applied: bool

    def describe(self) -> str:
        kind = "one factor for masses and inertias" if self.common else "masses, inertias"
        return (f"model calibration ({kind}, {self.rows} momentum rows): masses x "
                f"{self.mass:.5f} +- {self.mass_std:.1e}, inertias x {self.inertia:.5f} +- "
                f"{self.inertia_std:.1e}{'' if self.applied else ' (not applied)'}")


class ModelCalibration:
    """Least squares of the momentum rows for the scales of a believed robot.

    Parameters
    ----------
    believed : RobotSpec
        The robot as the controller's laws believe it (``model.*`` applied).
    settings : CalibrationSettings
    """

    def __init__(self, believed: RobotSpec, settings: CalibrationSettings | None = None):
        self.settings = settings or CalibrationSettings()
        self.believed = believed
        self._models = (closed_form_model(believed),
                        closed_form_model(believed.with_changes(link_mass=believed.link_mass * 2)),
                        closed_form_model(believed.with_changes(
                            link_inertia=believed.link_inertia * 2)))
        self._friction = np.asarray(believed.viscous_friction, dtype=float)
        # Rows are scaled by 1/(limit x window): every joint's row in units of its limit.
        limits = np.asarray(believed.effort_limit, dtype=float)
        self._scale = 1.0 / np.where(limits > 0, limits, max(float(limits.max()), 1.0))
        n = believed.n
        # Unknowns: (a, b, df_1 .. df_n), df_i viscous friction of joint i that the model
        # lacks (a nuisance: estimated so that unmodelled friction is not taken for mass).
        self._normal = np.zeros((2 + n, 2 + n))
        self._rhs = np.zeros(2 + n)
        self._yy = 0.0
        self._rows = 0
        self._recent: deque = deque()  # (end time, joint indices, A rows, y): not yet counted
        self._window = None

    # -------------------------------------------------------------- data
    def _terms(self, q, qdot):
        """(p_m, p_I, beta_m, beta_I) at one sample, each shape (n,)."""
        out = []
        for model in self._models:
            inertia, _c, gravity, ct_qdot = model.momentum_terms(q, qdot)
            # (a product and a sum per row, not BLAS: BLAS builds round M qdot differently,
            # e.g. with FMA, and the offline compiled loop forms the same sums)
            out.append(((inertia * qdot).sum(axis=1), ct_qdot - gravity))
        (p1, b1), (pm, bm), (pi, bi) = out
        return pm - p1, pi - p1, bm - b1, bi - b1

    def update(self, t: float, q, qdot, effort, known) -> None:
        """One measured state.

        Parameters
        ----------
        t : float
            Sim time of the state, s.
        q, qdot : array_like, shape (n,)
            Measured state, robot order, SI.
        effort : array_like, shape (n,)
            Effort delivered since the previous state (held), N or N m.
        known : array_like of bool, shape (n,)
            Joints whose delivered effort is known (healthy actuated, or passive: zero).
        """
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        w = self._window
        if w is not None and not (w["t_last"] < t <= w["t_last"] + 10.0 * self.settings.window):
            w = self._window = None  # time went backwards or stalled: start over
        if w is None:
            self._window = self._open(t, q, qdot, np.ones(q.shape, dtype=bool))
            return
        w["int_tau"] += np.asarray(effort, dtype=float) * (t - w["t_last"])
        w["known"] &= np.asarray(known, dtype=bool)
        w["t_last"] = t
        if t - w["times"][-1] < self.settings.sample_period - 1e-9:
            return
        self._sampled(w, t, q, qdot, self._terms(q, qdot))

    def _sampled(self, w, t, q, qdot, terms) -> None:
        """The model evaluated at a sample of window ``w``: ``terms`` is :meth:`_terms`
        there; at the window's end its row is formed and the next window starts."""
        pm, pi, bm, bi = terms
        w["times"].append(t)
        w["beta"].append(np.concatenate([bm, bi]))
        if t - w["t_a"] < self.settings.window - 1e-9:
            return
        self._close(w, t, q, pm, pi)
        self._window = self._open(t, q, qdot, np.ones(q.shape, dtype=bool), (pm, pi, bm, bi))
        self._commit(t)

    def checkpoint(self):
        """A copy of what the calibration has gathered (the open window, the rows not yet
        counted, the sums), for :meth:`restore`."""
        return copy.deepcopy((self._window, self._normal, self._rhs, self._yy, self._rows,
                              self._recent))

    def restore(self, checkpoint) -> None:
        """Back to a :meth:`checkpoint` (the same object: its settings and models stay)."""
        (self._window, self._normal, self._rhs, self._yy, self._rows,
         self._recent) = copy.deepcopy(checkpoint)

    def window_clock(self):
        """``(t_a, t_last, last sample time)`` of the open window (s), or None if none is
        open: what a compiled loop needs to tell the samples and the window ends apart as
        :meth:`update` does (:meth:`take_samples`)."""
        w = self._window
        if w is None:
            return None
        return w["t_a"], w["t_last"], w["times"][-1]

    def take_samples(self, t, q, qdot, terms, int_tau, t_last, int_tau_last, known,
                     after_window=None) -> bool:
        """What :meth:`update` would have done over a stretch of states whose samples a
        compiled loop took (the same joints' efforts known at each, no stall, the window
        open).

        Parameters
        ----------
        t : ndarray, shape (m,)
            Sim times of the states that evaluated the model, s.
        q, qdot : ndarray, shape (m, n)
            Those states.
        terms : ndarray, shape (m, 4, n)
            :meth:`_terms` at each: rows ``p_m``, ``p_I``, ``beta_m``, ``beta_I``.
        int_tau : ndarray, shape (m, n)
            The window's effort integral at each (N s or N m s).
        t_last, int_tau_last : float, ndarray (n,)
            The last state's time and the integral then.
        known : ndarray of bool, shape (n,)
            Joints whose delivered effort was known at every state of the stretch.
        after_window : callable, optional
            Called after each window's end (the rows can only change then); returning
            False stops there.

        Returns
        -------
        bool
            False if ``after_window`` stopped it.
        """
        known = np.asarray(known, dtype=bool)
        t_entry = self._window["t_last"]     # (the last update before the stretch)
        times = t.tolist()
        m = len(times)
        # Each sample's (beta_m, beta_I) as _sampled concatenates them.
        betas = terms[:, 2:4].reshape(m, 2 * terms.shape[2])
        window = self.settings.window
        first = 0       # the first sample not yet given to a window
        for j in range(m):
            w = self._window
            if times[j] - w["t_a"] < window - 1e-9:
                continue
            # Sample j ends the window: it takes samples first..j as _sampled would have,
            # one at a time (the known joints and the integral as each update left them).
            w["times"].extend(times[first:j + 1])
            w["beta"].extend(betas[first:j + 1])
            w["known"] &= known
            w["int_tau"] = int_tau[j].copy()
            pm, pi, bm, bi = terms[j]
            self._close(w, times[j], q[j], pm, pi)
            self._window = self._open(times[j], q[j], qdot[j], np.ones(q[j].shape, dtype=bool),
                                      (pm, pi, bm, bi))
            self._commit(times[j])
            first = j + 1
            if after_window is not None and not after_window():
                return False
        w = self._window
        if first < m:
            w["times"].extend(times[first:])
            w["beta"].extend(betas[first:])
            w["known"] &= known
        w["int_tau"] = np.array(int_tau_last, dtype=float)
        if t_last != (times[-1] if m else t_entry):
            w["known"] &= known       # (updates after the last sample, if any)
        w["t_last"] = float(t_last)
        return True

    def _open(self, t, q, qdot, known, terms=None) -> dict:
        pm, pi, bm, bi = self._terms(q, qdot) if terms is None else terms
        return {"t_a": t, "q_a": q, "pm_a": pm, "pi_a": pi, "t_last": t, "times": [t],
                "beta": [np.concatenate([bm, bi])], "int_tau": np.zeros_like(q),
                "known": known}

    def _close(self, w, t, q, pm, pi) -> None:
        rows = np.flatnonzero(w["known"])
        if rows.size == 0:
            return
        scale = self._scale[rows] / (t - w["t_a"])
        # C^T qdot is smooth along the motion: Simpson's rule over the samples.
        integral = simpson(np.array(w["beta"]), x=np.array(w["times"]), axis=0)
        n = q.size
        dq = q - w["q_a"]
        A = np.zeros((rows.size, 2 + n))
        A[:, 0] = (pm - w["pm_a"] - integral[:n])[rows]
        A[:, 1] = (pi - w["pi_a"] - integral[n:])[rows]
        A[np.arange(rows.size), 2 + rows] = -dq[rows]      # int df qdot dt = df Dq
        A *= scale[:, None]
        y = (w["int_tau"] - self._friction * dq)[rows] * scale
        if not (np.isfinite(A).all() and np.isfinite(y).all()):
            return
        self._recent.append((t, rows, A, y))

    def _commit(self, now: float) -> None:
        while self._recent and self._recent[0][0] <= now - self.settings.lag + 1e-12:
            _, rows, A, y = self._recent.popleft()
            self._normal += A.T @ A
            self._rhs += A.T @ y
            self._yy += float(y @ y)
            self._rows += rows.size

    def discard_recent(self, joints) -> None:
        """Drop the rows of ``joints`` (indices) not yet counted: their actuators were found
        failed, and their delivered effort was not what was sent for a while before. The
        other joints' rows stand (each row is one joint's own momentum equation)."""
        drop = np.asarray(list(joints), dtype=int)
        kept = deque()
        for end, rows, A, y in self._recent:
            keep = ~np.isin(rows, drop)
            if keep.any():
                kept.append((end, rows[keep], A[keep], y[keep]))
        self._recent = kept
        if self._window is not None:
            self._window["known"][drop] = False

    # -------------------------------------------------------------- estimate
    def estimate(self) -> ScaleEstimate | None:
        """The scales of the counted rows, or None while the data cannot tell them."""
        s = self.settings
        n = self._rows
        if n < 8:
            return None
        N, r = self._normal, self._rhs
        # Friction of joints that never moved cannot be told: left out.
        scale = max(N[0, 0], N[1, 1], 1e-300)
        moved = [2 + i for i in range(N.shape[0] - 2) if N[2 + i, 2 + i] > 1e-10 * scale]
        full = self._solve(N, r, n, [0, 1] + moved)
        if full is not None and max(full[1][:2]) <= s.max_std and \
                abs(full[0][0] - full[0][1]) > max(s.deadband, 3.0 * math.hypot(*full[1][:2])):
            # The data tell masses from inertias, and they are scaled differently.
            (a, b), (sa, sb) = full[0][:2], full[1][:2]
            common = False
        else:
            # One factor for both (the sum of the two columns): the simpler model, unless
            # the data say otherwise; it also keeps ratios the laws rely on (XYRR: link 4
            # hinged at link 3's centre of percussion).
            T = np.zeros((N.shape[0], N.shape[0] - 1))
            T[0, 0] = T[1, 0] = 1.0
            T[2:, 1:] = np.eye(N.shape[0] - 2)
            one = self._solve(T.T @ N @ T, T.T @ r, n, [0] + [k - 1 for k in moved])
            if one is None or one[1][0] > s.max_std:
                return None
            a = b = float(one[0][0])
            sa = sb = float(one[1][0])
            common = True
        if not (abs(a - 1.0) <= s.plausible and abs(b - 1.0) <= s.plausible):
            return None
        applied = max(abs(a - 1.0), abs(b - 1.0)) > max(s.deadband, 3.0 * max(sa, sb))
        return ScaleEstimate(float(a), float(b), float(sa), float(sb), n, common, applied)

    def _solve(self, N, r, n, columns):
        """Least squares of the normal equations ``N theta = r`` over ``columns`` (the
        others held at 0): (theta, standard errors) of those columns, or None
        (:func:`~uam_control.kernels.calibration_kernels.normal_solve`)."""
        idx = np.asarray(columns, dtype=np.int64)
        theta, std = np.empty(idx.size), np.empty(idx.size)
        if not normal_solve(as_carray(N), as_carray(r), float(self._yy), int(n), idx, theta,
                            std):
            return None
        return theta, std

    def calibrated(self, robot: RobotSpec) -> RobotSpec:
        """``robot`` with its masses and inertias multiplied by the applied estimate."""
        est = self.estimate()
        if est is None or not est.applied:
            return robot
        return robot.with_changes(link_mass=robot.link_mass * est.mass,
                                  link_inertia=robot.link_inertia * est.inertia)

    @property
    def rows(self) -> int:
        """Momentum rows counted so far."""
        return self._rows

    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        est = self.estimate()
        return f"ModelCalibration({est.describe() if est else 'no estimate'})"


def calibration_summary(calibration: ModelCalibration | None) -> str:
    """One line for ``/diagnostics``: off, waiting for data, or the estimate."""
    if calibration is None:
        return "off"
    estimate = calibration.estimate()
    if estimate is None:
        return f"no estimate yet ({calibration.rows} momentum rows)"
    return estimate.describe()
