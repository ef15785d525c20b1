"""Computed torque for fully actuated robots (no rclpy).

``tau = M(q) (qdd_ref + Kd (qd_ref - qdot) + Kp (q_ref - q)) + h(q, qdot)``, clipped to
the effort limits. It is eq. (4) with no passive joint; the fault scenarios run it on the
fully actuated variants (``pr_full``, ``xyrr_full``) until an actuator fails.

The tick's numbers run as :func:`uam_control.kernels.computed_torque_kernels.
computed_torque` (with the closed-form ``M``, ``h`` of the PR and XYRR models inside it, and
the rest-to-rest quintic too); ``compiled=False`` runs the Python reference below.
"""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

import numpy as np

from uam_control.kernels import computed_torque_kernels as ctk
from uam_control.kernels.control_kernels import use_compiled
from uam_control.kernels.jit import as_carray
from uam_control.laws.computed_torque.rest_to_rest_quintic import QuinticReference
from uam_control.laws.control_law import ControlOutput
from uam_control.models.pr_model import PRModel
from uam_control.models.xyrr_model import XYRRModel

__all__ = ["ComputedTorque"]


def _vector(name, value, n, positive=False):
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    arr = arr.reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have {n} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if positive and np.any(arr <= 0.0):
        raise ValueError(f"{name} must be > 0, got {arr.tolist()}")
    return arr.copy()


class ComputedTorque:
    """Set-point (or trajectory) regulation of a fully actuated robot.

    Parameters
    ----------
    model : RobotModel
        ``inertia(q)``, ``bias(q, qdot)``, ``n``.
    goal : array_like, shape (n,)
        Set point ``q_ref`` (m or rad); the reference velocity and acceleration are 0.
    kp, kd : float or array_like (n,)
        Gains (1/s^2, 1/s), > 0. Critically damped: ``kd = 2 sqrt(kp)``.
    effort_limit : float or array_like (n,)
        ``|tau_i| <= effort_limit_i`` (N or N m); > 0.
    angular : sequence of bool, optional
        Joints whose position error is wrapped to (-pi, pi] (hinges regulated modulo
        2 pi). Default: none.
    tolerance, velocity_tolerance : float
        ``done`` when every ``|q - q_ref| < tolerance`` and ``|qdot| < velocity_tolerance``.
    reference : callable, optional
        ``reference(time) -> (q_ref, qd_ref, qdd_ref)`` to track a trajectory instead.
    compiled : bool, optional
        Run the tick's numbers as the kernel (True) or as the Python reference (False);
        None: :data:`uam_control.kernels.control_kernels.COMPILED`.
    """

    name = "computed_torque"

    def __init__(self, model, goal, kp, kd, effort_limit, angular: Optional[Sequence[bool]] = None,
                 tolerance: float = 1e-3, velocity_tolerance: float = 1e-3,
                 reference: Optional[Callable] = None, compiled: Optional[bool] = None):
        n = int(model.n)
        self.model = model
        self.n = n
        self.goal = _vector("goal", goal, n)
        self.kp = _vector("kp", kp, n, positive=True)
        self.kd = _vector("kd", kd, n, positive=True)
        self.effort_limit = _vector("effort_limit", effort_limit, n, positive=True)
        self.angular = np.zeros(n, bool) if angular is None else np.asarray(angular, bool)
        if self.angular.shape != (n,):
            raise ValueError(f"angular must have {n} entries")
        for nm, v in (("tolerance", tolerance), ("velocity_tolerance", velocity_tolerance)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{nm} must be finite and > 0, got {v}")
        self.tolerance = float(tolerance)
        self.velocity_tolerance = float(velocity_tolerance)
        self.reference = reference
        self._zero = np.zeros(n)
        self.compiled = use_compiled(compiled)
        self._kernel_setup(model)

    def _kernel_setup(self, model):
        """The kernel's fixed arguments: gains, reference rows, model closed form, scratch."""
        n = self.n
        self._gains = np.vstack([self.kp, self.kd, self.effort_limit,
                                 self.angular.astype(float)])
        self._quintic = (isinstance(self.reference, QuinticReference)
                         and self.reference.q0.shape == self.reference.dq.shape == (n,))
        if self._quintic:
            self._ref = np.vstack([self.reference.q0, self.reference.dq, np.zeros(n)])
        else:
            self._ref = np.vstack([self.goal, self._zero, self._zero])
        self._kind, self._params = ctk.GENERIC, np.zeros(0)
        # The closed forms inside the kernel stand in for the model's own methods only
        # where those are the ones they copy.
        if (isinstance(model, PRModel) and n == 2 and type(model).inertia is PRModel.inertia
                and type(model).bias is PRModel.bias):
            self._kind, self._params = ctk.PR, ctk.pr_parameters(model)
        elif (isinstance(model, XYRRModel) and n == 4
              and type(model).inertia is XYRRModel.inertia
              and type(model).bias is XYRRModel.bias):
            self._kind, self._params = ctk.XYRR, ctk.xyrr_parameters(model)
        self._M, self._h = np.zeros((n, n)), np.zeros(n)

    def update(self, time: float, q, qdot) -> ControlOutput:
        """Effort for the state at ``time``; never raises on a bad state (zero effort)."""
        if self.compiled:
            return self._update_compiled(time, q, qdot)
        q = np.asarray(q, dtype=float).reshape(-1)
        qdot = np.asarray(qdot, dtype=float).reshape(-1)
        if q.shape != (self.n,) or qdot.shape != (self.n,) or not (
                np.all(np.isfinite(q)) and np.all(np.isfinite(qdot))):
            return self._invalid()
        return self._update_reference(q, qdot, None if self.reference is None
                                      else self.reference(time))

    def _invalid(self) -> ControlOutput:
        return ControlOutput(np.zeros(self.n), np.zeros(self.n), self.goal.copy(),
                             np.zeros(self.n), phase="regulation",
                             note="invalid state (wrong length or non-finite): zero effort")

    def _update_reference(self, q, qdot, references) -> ControlOutput:
        """The Python reference of the tick past the state checks (``references``: what
        ``reference(time)`` returned, None for the set point)."""
        if references is None:
            q_ref, qd_ref, qdd_ref = self.goal, self._zero, self._zero
        else:
            q_ref, qd_ref, qdd_ref = (np.asarray(x, dtype=float) for x in references)
        e = q_ref - q
        if self.angular.any():
            e = np.where(self.angular, (e + math.pi) % (2.0 * math.pi) - math.pi, e)
        qdd = qdd_ref + self.kd * (qd_ref - qdot) + self.kp * e
        tau = self.model.inertia(q) @ qdd + self.model.bias(q, qdot)
        note = ""
        if np.any(np.abs(tau) > self.effort_limit):
            tau = np.clip(tau, -self.effort_limit, self.effort_limit)
            note = "effort saturated"
        done = bool(np.all(np.abs(e) < self.tolerance)
                    and np.all(np.abs(qdot) < self.velocity_tolerance))
        return ControlOutput(effort=tau, acceleration=qdd, reference_position=np.array(q_ref),
                             reference_velocity=np.array(qd_ref), phase="hold" if done else
                             "regulation", iteration=0, done=done, note=note)

    def _update_compiled(self, time, q, qdot) -> ControlOutput:
        """:meth:`update` on the kernel."""
        # The kernel takes writable C-contiguous float64 arrays only (it reads q, qdot).
        q = as_carray(q).reshape(-1)
        qdot = as_carray(qdot).reshape(-1)
        if q.shape != (self.n,) or qdot.shape != (self.n,):
            return self._invalid()
        if self._kind == ctk.GENERIC or not (self.reference is None or self._quintic):
            # The model's methods or the reference run before the kernel: check first, as
            # the reference does (else the kernel checks, cheaper than numpy on 2 values).
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qdot))):
                return self._invalid()
        ref, quintic, t = self._ref, self._quintic, 0.0
        start, duration = 0.0, 1.0
        if quintic:
            t, start, duration = float(time), float(self.reference.start_time), self.reference.T
        elif self.reference is not None:
            references = self.reference(time)
            try:
                ref = np.array(references, dtype=np.float64)
            except ValueError:  # ragged
                ref = None
            if ref is None or ref.shape != (3, self.n):    # broadcast by the reference
                return self._update_reference(q, qdot, references)
        M, h = self._M, self._h
        if self._kind == ctk.GENERIC:
            M = as_carray(self.model.inertia(q))
            h = as_carray(self.model.bias(q, qdot))
        out = np.empty((4, self.n))    # fresh: the output's arrays are its rows
        valid, saturated, done = ctk.computed_torque(
            out, q, qdot, ref, t, start, duration, quintic, self._gains, self.tolerance,
            self.velocity_tolerance, self._kind, self._params, M, h)
        if not valid:
            return self._invalid()
        return ControlOutput(effort=out[0], acceleration=out[1], reference_position=out[2],
                             reference_velocity=out[3], phase="hold" if done else
                             "regulation", iteration=0, done=done,
                             note="effort saturated" if saturated else "")
