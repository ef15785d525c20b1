"""The momentum observer and the fault detector of one robot, fed by samples (no rclpy).

:class:`FaultMonitor` clips the commands to the actuator bounds, runs
:class:`~uam_control.estimation.momentum_observer.MomentumObserver` on them and hands
the residuals with their effort scale to
:class:`~uam_control.faults.fault_detection.FaultDetector`.
"""

from __future__ import annotations

import numpy as np

from uam_control.estimation.momentum_observer import MomentumObserver
from uam_control.faults.fault_detection import FaultDetector, FaultReport
from uam_control.faults.fault_settings import FaultDetectionSettings
from uam_control.models.closed_form import closed_form_model

__all__ = ["FaultMonitor"]


class FaultMonitor:
    """Momentum observer and fault detector of one robot, fed by samples.

    Parameters
    ----------
    model
        Controller-side dynamic model (e.g. ``closed_form_model(spec)``).
    joint_names, actuated : sequences
        The robot's joints and which of them have an actuator.
    effort_limit : array_like, shape (n,), optional
        Actuator bounds: commands are clipped to them (as the simulator
        does) before they reach the observer, so that saturation is not
        mistaken for a partial fault. Passive joints' commands are set to 0.
    settings : FaultDetectionSettings, optional
        The detector's; its per-joint ``gain`` is the observer's too.
    friction : array_like, optional
        Viscous friction the observer assumes (default none).
    """

    def __init__(self, model, joint_names, actuated, effort_limit=None,
                 settings: FaultDetectionSettings | None = None, friction=None):
        self.detector = FaultDetector(joint_names, actuated, settings)
        n = self.detector.n
        self.observer = MomentumObserver(model, gain=self.detector.gain.copy(), friction=friction)
        self.actuated = self.detector.actuated
        if effort_limit is None:
            self.effort_limit = np.where(self.actuated, np.inf, 0.0)
        else:
            lim = np.asarray(effort_limit, dtype=float)
            if lim.shape != (n,) or np.any(lim < 0.0):
                raise ValueError(f"effort_limit: expected {n} numbers >= 0")
            self.effort_limit = np.where(self.actuated, lim, 0.0)

    @classmethod
    def from_spec(cls, spec, model=None, settings: FaultDetectionSettings | None = None,
                  friction=None) -> "FaultMonitor":
        """Monitor of a RobotSpec; the model defaults to its structure's closed form."""
        if model is None:
            model = closed_form_model(spec)
        return cls(model, spec.joint_names, spec.actuated, spec.effort_limit, settings,
                   friction)

    def reset(self, t: float | None = None, q=None, qdot=None) -> None:
        """Start afresh: observer at ``(t, q, qdot)``, detector without history or
        reports; with ``t`` a zero residual sample is taken there."""
        self.observer.reset(t, q, qdot)
        self.detector.reset()
        if t is not None:
            self.detector.update(t, np.zeros(self.detector.n), np.zeros(self.detector.n))

    def restart(self, t: float, q, qdot, since: float | None = None) -> None:
        """The state was set (a reset): the observer starts again at ``(t, q, qdot)``,
        the detector's history restarts, the reports made stay
        (:meth:`FaultDetector.restart`)."""
        self.observer.reset(t, q, qdot)
        self.detector.restart(since)

    def update(self, t: float, q, qdot, tau_cmd, extra_scale=None) -> list[FaultReport]:
        """One sample: ``tau_cmd`` is the command held over ``[t_prev, t]``.

        ``extra_scale`` (shape (n,), N or N m) is added to the effort scale of the
        relative threshold, e.g. for commands whose timing is known only to a step.
        """
        u = np.minimum(np.maximum(np.asarray(tau_cmd, dtype=float), -self.effort_limit),
                       self.effort_limit)
        r = self.observer.update(t, q, qdot, u)
        scale = self.observer.effort_scale(u)
        if extra_scale is not None:
            scale = scale + extra_scale
        return self.detector.update(t, r, u, scale)

    @property
    def residual(self) -> np.ndarray:
        return self.observer.residual.copy()

    @property
    def thresholds(self) -> np.ndarray:
        return self.detector.thresholds.copy()

    @property
    def reports(self) -> list[FaultReport]:
        return list(self.detector.reports)
