"""How large the momentum residual may be with no fault: model error and sensor noise (no rclpy).

With healthy actuators the residual ``r' = K (tau_applied - tau_model - r)`` of
:class:`~uam_control.estimation.momentum_observer.MomentumObserver` is the filtered
error of the model plus the noise of the measured state. Both are bounded from
what the supervisor is told, never from a fault scenario:

Model error
    Rigid-body dynamics are linear in each link's mass (with its centre of mass and
    centroidal inertia held) and in its centroidal inertia, so the effort a mass
    ``m_l`` accounts for is ``tau_m,l = tau(2 m_l) - tau(m_l)`` (the model with that
    one mass doubled, minus the model), and the same for ``I_l``. With every mass
    known to a relative ``mass_uncertainty`` and every inertia to
    ``inertia_uncertainty``, the inverse-dynamics error at the acceleration
    ``qddot`` is at most::

        sum_l mass_uncertainty |tau_m,l(q, qdot, qddot)|
              + inertia_uncertainty |tau_I,l(q, qdot, qddot)|
              + friction_uncertainty |qdot|                  (per joint)

    evaluated at the acceleration the model predicts for the command (the true one
    differs by about the same relative error: the detector's ``bound_margin``). A bound
    per parameter, not per term of ``M qddot``: where the terms of a joint's effort
    cancel (a joint that carries little torque during a fast motion) it stays small.
Noise
    The residual is ``K`` times the momentum minus its smoothed self, so white noise
    of std ``s_p`` on ``p = M(q) qdot`` leaves a residual of std
    ``(1 - a) / dt sqrt(2 / (1 + a)) s_p`` (``a = exp(-K dt)``; ``~K s_p``). Velocity
    noise ``s_v`` gives ``s_p,i = s_v |M_i,:|``; position noise ``s_q`` gives
    ``s_p,i = s_q |(dM/dq_j qdot)_i|_j`` (the other terms are integrated over
    ``dt`` and add ~1e-3 of that).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from uam_common.robot_spec import RobotSpec
from uam_control.kernels.bound_kernels import (model_error_bound, moved, noise_row,
                                               noise_std, part_difference)
from uam_control.kernels.jit import as_carray

__all__ = ["ResidualBounds"]

#: Step of the finite differences of M(q), m or rad.
_DQ = 1e-6

#: The state-dependent parts are evaluated again once q moved by this (m or rad) or
#: qdot by this share of its size since they were.
REFRESH_MOVE = (0.005, 0.02)


def _per_joint(value, n: int) -> np.ndarray:
    """``value`` (one number, or one per joint) as a C float64 array of shape (n,): the
    caller's own array when it is one (the monitor shares the detector's gains)."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        arr = np.broadcast_to(arr, (n,))
    return as_carray(arr)


class ResidualBounds:
    """The residual a healthy robot can show, per joint, from model error and noise.

    Parameters
    ----------
    spec : RobotSpec
        The robot as the supervisor's model has it (the believed masses and inertias).
    model_of : callable
        ``model_of(spec)`` -> model with ``momentum_terms(q, qdot) -> (M, C qdot, g,
        C^T qdot)`` (e.g. :func:`uam_control.models.closed_form.closed_form_model`).
    gain : array_like, shape (n,)
        The residual gains K, 1/s.
    mass_uncertainty, inertia_uncertainty : float
        Relative error each link mass and centroidal inertia may have (0.1: +-10 %).
    friction_uncertainty : array_like, shape (n,)
        Viscous friction the model may miss, N s/m or N m s/rad per joint.
    position_noise, velocity_noise : float
        Std of the measured positions (m or rad) and velocities (m/s or rad/s).
    refresh : int
        Samples between evaluations of what depends on the state only (each
        parameter's share of ``M`` and ``C qdot + g``, the noise std): they change
        little over a few ms, while the bound follows the command at every sample; they
        are evaluated sooner when the state has moved by ``REFRESH_MOVE`` (fast motions).
        1: every sample.
    compiled : bool
        Do the arithmetic in the numba kernels of
        :mod:`uam_control.kernels.bound_kernels` (default); False: in their Python
        reference functions (same results to rounding; for tests).
    """

    def __init__(self, spec: RobotSpec, model_of: Callable, gain: Sequence[float],
                 mass_uncertainty: float, inertia_uncertainty: float,
                 friction_uncertainty: Sequence[float], position_noise: float,
                 velocity_noise: float, refresh: int = 10, compiled: bool = True):
        self.n = spec.n
        self.model = model_of(spec)
        self.gain = _per_joint(gain, self.n)
        self.friction_uncertainty = _per_joint(friction_uncertainty, self.n)
        self.position_noise = float(position_noise)
        self.velocity_noise = float(velocity_noise)
        self.refresh = max(int(refresh), 1)
        self.compiled = bool(compiled)
        pick = (lambda f: f) if compiled else (lambda f: f.py_func)
        self._moved, self._part_difference = pick(moved), pick(part_difference)
        self._bound, self._noise_row, self._noise_std = (pick(model_error_bound),
                                                         pick(noise_row), pick(noise_std))
        # (uncertainty, model with that one parameter doubled) for each parameter > 0
        self._parts = []
        for field, uncertainty in (("link_mass", mass_uncertainty),
                                   ("link_inertia", inertia_uncertainty)):
            values = np.asarray(getattr(spec, field), dtype=float)
            for link in np.flatnonzero(values > 0.0) if uncertainty > 0.0 else ():
                doubled = values.copy()
                doubled[link] *= 2.0
                self._parts.append((float(uncertainty),
                                    model_of(spec.with_changes(**{field: doubled}))))
        self._uncertainty = np.array([u for u, _ in self._parts], dtype=float)
        self._calls = {"model_error": 0, "noise_std": 0}
        self._at = {"model_error": None, "noise_std": None}   # (q, qdot) of the last one
        self._dM = np.zeros((len(self._parts), self.n, self.n))
        self._dc = np.zeros((len(self._parts), self.n))
        self._noise = np.zeros(self.n)
        self._work = np.zeros((self.n + 2, self.n))     # model_error_bound's scratch
        self._rows = np.zeros((self.n, self.n))
        self._unused = np.zeros(self.n)   # stands for a measured acceleration not given

    def reset(self) -> None:
        """Evaluate the state-dependent parts afresh at the next call (the state jumped)."""
        self._calls = {key: 0 for key in self._calls}
        self._at = {key: None for key in self._at}

    def _due(self, what: str, q, qdot) -> bool:
        at = self._at[what]
        due = (self._calls[what] % self.refresh == 0 or at is None
               or self._moved(q, qdot, at[0], at[1], REFRESH_MOVE[0], REFRESH_MOVE[1]))
        self._calls[what] = 1 if due else self._calls[what] + 1
        if due:
            self._at[what] = (np.array(q, dtype=float), np.array(qdot, dtype=float))
        return due

    def _state(self, q, qdot):
        """``(q, qdot)`` as the kernels take them: C float64 arrays of shape (n,)."""
        q, qdot = as_carray(q), as_carray(qdot)
        if q.shape != (self.n,) or qdot.shape != (self.n,):
            raise ValueError(f"q, qdot: expected shape ({self.n},), got {q.shape} and "
                             f"{qdot.shape}")
        return q, qdot

    def model_error(self, q, qdot, tau, M=None, bias=None, qdd_measured=None) -> np.ndarray:
        """Bound of the inverse-dynamics error for the command ``tau``, shape (n,).

        Parameters
        ----------
        q, qdot, tau : array_like, shape (n,)
            State (m or rad, m/s or rad/s) and the effort held (N or N m).
        M, bias : ndarray, optional
            The model's ``M(q)`` (n, n) and ``C qdot + g`` (n,) at that state, when the
            caller has them (the observer does); evaluated otherwise.
        qdd_measured : ndarray, shape (n,), optional
            The mean acceleration over the sample interval (velocity difference / dt):
            the bound is then the larger of the two, since the model's prediction can be
            far off when the motion is fast and the passive joints' accelerations come
            from coupling the model gets wrong.

        Returns
        -------
        ndarray, shape (n,)
            N or N m, at the acceleration the model predicts for ``tau`` (and at the
            measured one).
        """
        n = self.n
        if M is None or bias is None:
            M, c, g, _ = self.model.momentum_terms(q, qdot)
            bias = c + g
        q, qdot = self._state(q, qdot)
        M, bias, tau = as_carray(M), as_carray(bias), as_carray(tau)
        if M.shape != (n, n) or bias.shape != (n,) or tau.shape != (n,):
            raise ValueError(f"M, bias, tau: expected shapes ({n}, {n}), ({n},), ({n},), "
                             f"got {M.shape}, {bias.shape}, {tau.shape}")
        if self._parts and self._due("model_error", q, qdot):
            for k, (_, model) in enumerate(self._parts):
                Mp, cp, gp, _ = model.momentum_terms(q, qdot)
                self._part_difference(as_carray(Mp), as_carray(cp), as_carray(gp), M, bias,
                                      k, self._dM, self._dc)
        measured = qdd_measured is not None
        qdd = self._unused
        if measured:
            qdd = as_carray(qdd_measured)
            if qdd.shape != (n,):
                raise ValueError(f"qdd_measured: expected shape ({n},), got {qdd.shape}")
        bound = np.empty(n)
        self._bound(M, tau, bias, qdot, self.friction_uncertainty, self._uncertainty,
                    self._dM, self._dc, qdd, measured, bound, self._work)
        return bound

    def noise_std(self, q, qdot, dt: float) -> np.ndarray:
        """Std of the residual from the measurement noise at ``(q, qdot)``, shape (n,).

        ``dt`` is the sampling period, s.
        """
        q, qdot = self._state(q, qdot)
        if not self._due("noise_std", q, qdot):
            return self._noise
        M = as_carray(self.model.momentum_terms(q, qdot)[0])
        if self.position_noise > 0.0:
            for j in range(self.n):
                shifted = q.copy()
                shifted[j] += _DQ
                self._noise_row(as_carray(self.model.momentum_terms(shifted, qdot)[0]), M,
                                qdot, _DQ, j, self._rows)
        noise = np.empty(self.n)     # a new array: the caller may hold the last one
        self._noise_std(M, self._rows, self.velocity_noise, self.position_noise, self.gain,
                        float(dt), noise)
        self._noise = noise
        return noise

    def __repr__(self) -> str:
        return (f"ResidualBounds(n={self.n}, parts={len(self._parts)}, "
                f"noise=({self.position_noise:g}, {self.velocity_noise:g}))")
