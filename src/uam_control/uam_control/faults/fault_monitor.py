"""The momentum observer and the fault detector of one robot, fed by samples (no rclpy).

:class:`FaultMonitor` clips the commands to the actuator bounds, turns them into the
efforts it believes the actuators deliver, runs
:class:`~uam_control.estimation.momentum_observer.MomentumObserver` on those, bounds
what a healthy robot's residual can be
(:class:`~uam_control.faults.residual_bounds.ResidualBounds`) and hands both to
:class:`~uam_control.faults.fault_detection.FaultDetector`.

After a report its belief about that actuator is the report's (a lost one delivers 0,
a partial one its fraction of the command, a stuck one its constant effort) and the
joint is checked again against it: a kind or fraction misjudged from a short window
(a small residual just over its threshold), or an actuator that gets worse, is reported
again with the new estimate. A torque loss that turns out to be stuck at a small effort
is reported as stuck once the residual of the now passive joint shows that effort.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from uam_common.robot_spec import RobotSpec
from uam_control.estimation.momentum_observer import MomentumObserver
from uam_control.faults.fault_detection import FaultDetector, FaultReport
from uam_control.faults.fault_settings import FaultDetectionSettings
from uam_control.faults.residual_bounds import ResidualBounds
from uam_control.kernels.jit import as_carray
from uam_control.kernels.monitor_kernels import end_stops, expected_effort, measured_acceleration
from uam_control.models.closed_form import closed_form_model

__all__ = ["FaultMonitor", "END_STOP_MARGIN", "END_STOP_SETTLE"]

#: m or rad: a joint this close to the end of its range is at its end stop.
END_STOP_MARGIN = 1e-3
#: Residual time constants (1/K) a joint's residual is not judged after its end stop.
END_STOP_SETTLE = 5.0


class FaultMonitor:
    """Momentum observer, residual bounds and fault detector of one robot.

    Parameters
    ----------
    spec : RobotSpec
        The robot as the supervisor's model has it (believed masses and inertias:
        ``ModelSettings.believed``); its ``viscous_friction`` is the friction the
        observer assumes, its ``effort_limit`` clips the commands (as the simulator
        does) so that saturation is not mistaken for a partial fault, and its
        passive joints' commands are set to 0.
    settings : FaultDetectionSettings, optional
        The detector's; its per-joint ``gain`` is the observer's too, its
        ``*_uncertainty`` and ``*_noise`` size the thresholds.
    model_of : callable, optional
        ``model_of(spec)`` -> dynamic model with ``momentum_terms``; default the
        structure's closed form.
    compiled : bool
        Run the per-sample arithmetic of the monitor, the observer, the bounds and the
        detector in their numba kernels (:mod:`uam_control.kernels`, default); False: in
        the kernels' Python reference functions (same results to rounding; for tests).
    """

    def __init__(self, spec: RobotSpec, settings: FaultDetectionSettings | None = None,
                 model_of=closed_form_model, compiled: bool = True):
        self.compiled = bool(compiled)
        self.detector = FaultDetector(spec.joint_names, spec.actuated, settings,
                                      compiled=compiled)
        settings = self.detector.settings
        friction = settings.per_joint("friction_uncertainty", spec.joint_names)
        self.bounds = ResidualBounds(
            spec, model_of, self.detector.gain, settings.mass_uncertainty,
            settings.inertia_uncertainty, [friction[name] for name in spec.joint_names],
            settings.position_noise, settings.velocity_noise, compiled=compiled)
        self.observer = MomentumObserver(self.bounds.model, gain=self.detector.gain.copy(),
                                         friction=spec.viscous_friction, compiled=compiled)
        pick = (lambda f: f) if compiled else (lambda f: f.py_func)
        self._expected, self._acceleration, self._end_stops = (
            pick(expected_effort), pick(measured_acceleration), pick(end_stops))
        self.actuated = self.detector.actuated
        self.effort_limit = as_carray(np.where(self.actuated,
                                               np.asarray(spec.effort_limit, float), 0.0))
        self.position_min = as_carray(np.asarray(spec.position_min, dtype=float))
        self.position_max = as_carray(np.asarray(spec.position_max, dtype=float))
        self._stop_until = np.full(spec.n, -np.inf)   # s: end-stop force still in residual
        # s a joint's residual is not judged after its end stop (the gains are fixed)
        self._settle = END_STOP_SETTLE / self.detector.gain
        self.forget_beliefs()

    def forget_beliefs(self) -> None:
        """Every actuator delivers what it is sent again (they were repaired)."""
        n = self.detector.n
        self.delivered_gain = np.ones(n)          # delivered / commanded, believed
        self.stuck_effort = np.full(n, np.nan)    # N or N m, believed constant effort

    def forget_faults(self) -> None:
        """The actuators were repaired: no reports, no beliefs about them."""
        self.detector.reset()
        self.forget_beliefs()

    def expected_effort(self, tau_cmd) -> np.ndarray:
        """What the actuators are believed to deliver for the command ``tau_cmd``
        (clipped to their bounds), shape (n,), N or N m."""
        return self._clipped(tau_cmd)[1]

    def _clipped(self, tau_cmd):
        """``(command clipped to the bounds, what the actuators are believed to deliver
        for it)``, N or N m."""
        tau = as_carray(tau_cmd)
        limit = self.effort_limit
        if tau.shape != limit.shape:   # a number for every joint, or numpy's error for it
            cmd = np.minimum(np.maximum(tau, -limit), limit)
            return cmd, np.where(np.isnan(self.stuck_effort), self.delivered_gain * cmd,
                                 self.stuck_effort)
        cmd, told = np.empty(limit.shape), np.empty(limit.shape)
        self._expected(tau, limit, self.delivered_gain, self.stuck_effort, cmd, told)
        return cmd, told

    def _believe(self, report: FaultReport) -> FaultReport:
        """Take ``report`` (its fraction and stuck effort are absolute: fitted against the
        command) as the new belief about its actuator; returns the report to hand on."""
        j = report.joint
        checked_again = self.delivered_gain[j] < 1.0 or not np.isnan(self.stuck_effort[j])
        if checked_again:
            report = dataclasses.replace(report, refines=True)
        if report.kind == "unknown" and checked_again:
            # A joint believed failed delivers nearly all of its command: it was misjudged.
            report = dataclasses.replace(report, kind="partial", delivered_fraction=min(
                report.delivered_fraction, 1.0))
        if report.kind == "stuck":
            self.stuck_effort[j], self.delivered_gain[j] = report.stuck_effort, 0.0
        else:
            self.stuck_effort[j] = np.nan
            self.delivered_gain[j] = report.delivered_fraction if report.kind == "partial" \
                else 0.0
        # The residual answered the old belief: it starts again from the new one.
        self.observer.residual[j] = 0.0
        self.detector.rearm(j)
        return report

    def reset(self, t: float | None = None, q=None, qdot=None) -> None:
        """Start afresh: observer at ``(t, q, qdot)``, detector without history or
        reports; with ``t`` a zero residual sample is taken there."""
        self.observer.reset(t, q, qdot)
        self.forget_faults()
        if t is not None:
            self.detector.update(t, np.zeros(self.detector.n), np.zeros(self.detector.n))

    def restart(self, t: float, q, qdot, since: float | None = None) -> None:
        """The state was set (a reset): the observer starts again at ``(t, q, qdot)``,
        the detector's history restarts, the reports made stay
        (:meth:`FaultDetector.restart`)."""
        self.observer.reset(t, q, qdot)
        self.detector.restart(since)

    def update(self, t: float, q, qdot, tau_cmd, extra_scale=None) -> list[FaultReport]:
        """One sample: ``tau_cmd`` is the command held over ``[t_prev, t]``; returns the
        reports made (``delivered_fraction`` relative to the command).

        ``extra_scale`` (shape (n,), N or N m) is added to the model-error bound, e.g.
        for commands whose timing is known only to a step.
        """
        cmd, u = self._clipped(tau_cmd)
        t_prev = self.observer.time
        qdot = as_carray(qdot)
        qdot_prev, self._qdot_prev = getattr(self, "_qdot_prev", None), qdot
        r = self.observer.update(t, q, qdot, u)     # checks t, q, qdot and the shapes
        if t_prev is None:
            self.bounds.reset()            # the state may have jumped: evaluate afresh
            return self.detector.update(t, r, cmd, told=u)
        t = float(t)
        interval = t - t_prev
        q = as_carray(q)
        n = q.shape[0]
        qdd = None
        if qdot_prev is not None:
            if qdot_prev.shape == qdot.shape:
                qdd = np.empty(n)
                self._acceleration(qdot, qdot_prev, interval, qdd)
            else:                          # (the last sample was refused for its shape)
                qdd = (qdot - qdot_prev) / interval
        # A joint at its end stop takes a force no actuator made; it leaves the residual
        # after a few of its time constants.
        unjudged = np.empty(n, dtype=bool)
        self._end_stops(t, q, self.position_min, self.position_max, END_STOP_MARGIN,
                        self._settle, self._stop_until, unjudged)
        bound = self.bounds.model_error(q, qdot, u, self.observer.inertia,
                                        self.observer.coriolis, qdd)
        if extra_scale is not None:
            bound = bound + extra_scale
        noise = self.bounds.noise_std(q, qdot, interval)
        return [self._believe(report)
                for report in self.detector.update(t, r, cmd, bound, noise, told=u,
                                                   unjudged=unjudged, interval=interval)]

    @property
    def residual(self) -> np.ndarray:
        return self.observer.residual.copy()

    @property
    def thresholds(self) -> np.ndarray:
        return self.detector.thresholds.copy()

    @property
    def reports(self) -> list[FaultReport]:
        return list(self.detector.reports)
