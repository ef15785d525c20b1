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
    """

    def __init__(self, spec: RobotSpec, settings: FaultDetectionSettings | None = None,
                 model_of=closed_form_model):
        self.detector = FaultDetector(spec.joint_names, spec.actuated, settings)
        settings = self.detector.settings
        friction = settings.per_joint("friction_uncertainty", spec.joint_names)
        self.bounds = ResidualBounds(
            spec, model_of, self.detector.gain, settings.mass_uncertainty,
            settings.inertia_uncertainty, [friction[name] for name in spec.joint_names],
            settings.position_noise, settings.velocity_noise)
        self.observer = MomentumObserver(self.bounds.model, gain=self.detector.gain.copy(),
                                         friction=spec.viscous_friction)
        self.actuated = self.detector.actuated
        self.effort_limit = np.where(self.actuated, np.asarray(spec.effort_limit, float), 0.0)
        self.position_min = np.asarray(spec.position_min, dtype=float)
        self.position_max = np.asarray(spec.position_max, dtype=float)
        self._stop_until = np.full(spec.n, -np.inf)   # s: end-stop force still in residual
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
        u = np.minimum(np.maximum(np.asarray(tau_cmd, dtype=float), -self.effort_limit),
                       self.effort_limit)
        return np.where(np.isnan(self.stuck_effort), self.delivered_gain * u,
                        self.stuck_effort)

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
        cmd = np.minimum(np.maximum(np.asarray(tau_cmd, dtype=float), -self.effort_limit),
                         self.effort_limit)
        u = self.expected_effort(cmd)
        t_prev = self.observer.time
        qdot = np.asarray(qdot, dtype=float)
        qdot_prev, self._qdot_prev = getattr(self, "_qdot_prev", None), qdot
        r = self.observer.update(t, q, qdot, u)
        if t_prev is None:
            self.bounds.reset()            # the state may have jumped: evaluate afresh
            return self.detector.update(t, r, cmd, told=u)
        qdd = None if qdot_prev is None else (qdot - qdot_prev) / (t - t_prev)
        # A joint at its end stop takes a force no actuator made; it leaves the residual
        # after a few of its time constants.
        q_arr = np.asarray(q, dtype=float)
        at_stop = (q_arr <= self.position_min + END_STOP_MARGIN) | \
            (q_arr >= self.position_max - END_STOP_MARGIN)
        self._stop_until = np.where(at_stop, t + END_STOP_SETTLE / self.detector.gain,
                                    self._stop_until)
        bound = self.bounds.model_error(q, qdot, u, self.observer.inertia,
                                        self.observer.coriolis, qdd)
        if extra_scale is not None:
            bound = bound + extra_scale
        noise = self.bounds.noise_std(q, qdot, t - t_prev)
        return [self._believe(report)
                for report in self.detector.update(t, r, cmd, bound, noise, told=u,
                                                   unjudged=t <= self._stop_until,
                                                   interval=t - t_prev)]

    @property
    def residual(self) -> np.ndarray:
        return self.observer.residual.copy()

    @property
    def thresholds(self) -> np.ndarray:
        return self.detector.thresholds.copy()

    @property
    def reports(self) -> list[FaultReport]:
        return list(self.detector.reports)
