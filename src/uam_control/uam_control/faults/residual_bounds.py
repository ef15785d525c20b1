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

__all__ = ["ResidualBounds"]

#: Step of the finite differences of M(q), m or rad.
_DQ = 1e-6

#: The state-dependent parts are evaluated again once q moved by this (m or rad) or
#: qdot by this share of its size since they were.
REFRESH_MOVE = (0.005, 0.02)


def _solve(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    if M.shape == (2, 2):
        a, c, d = M[0, 0], M[0, 1], M[1, 1]
        det = a * d - c * c
        return np.array([(d * b[0] - c * b[1]) / det, (a * b[1] - c * b[0]) / det])
    return np.linalg.solve(M, b)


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
    """

    def __init__(self, spec: RobotSpec, model_of: Callable, gain: Sequence[float],
                 mass_uncertainty: float, inertia_uncertainty: float,
                 friction_uncertainty: Sequence[float], position_noise: float,
                 velocity_noise: float, refresh: int = 10):
        self.n = spec.n
        self.model = model_of(spec)
        self.gain = np.asarray(gain, dtype=float)
        self.friction_uncertainty = np.asarray(friction_uncertainty, dtype=float)
        self.position_noise = float(position_noise)
        self.velocity_noise = float(velocity_noise)
        self.refresh = max(int(refresh), 1)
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
        self._uncertainty = np.array([u for u, _ in self._parts])
        self._calls = {"model_error": 0, "noise_std": 0}
        self._at = {"model_error": None, "noise_std": None}   # (q, qdot) of the last one
        self._dM = np.zeros((len(self._parts), self.n, self.n))
        self._dc = np.zeros((len(self._parts), self.n))
        self._noise = np.zeros(self.n)

    def reset(self) -> None:
        """Evaluate the state-dependent parts afresh at the next call (the state jumped)."""
        self._calls = {key: 0 for key in self._calls}
        self._at = {key: None for key in self._at}

    def _due(self, what: str, q, qdot) -> bool:
        at = self._at[what]
        due = (self._calls[what] % self.refresh == 0 or at is None
               or np.max(np.abs(q - at[0])) > REFRESH_MOVE[0]
               or np.max(np.abs(qdot - at[1])) > REFRESH_MOVE[1] * (1.0 + np.max(np.abs(at[1]))))
        self._calls[what] = 1 if due else self._calls[what] + 1
        if due:
            self._at[what] = (np.array(q, dtype=float), np.array(qdot, dtype=float))
        return due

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
        if M is None or bias is None:
            M, c, g, _ = self.model.momentum_terms(q, qdot)
            bias = c + g
        q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        if self._parts and self._due("model_error", q, qdot):
            for k, (_, model) in enumerate(self._parts):
                Mp, cp, gp, _ = model.momentum_terms(q, qdot)
                self._dM[k] = Mp - M
                self._dc[k] = cp + gp - bias
        qdd = _solve(M, np.asarray(tau, dtype=float) - bias)
        bound = self.friction_uncertainty * np.abs(qdot)
        if self._parts:
            share = self._uncertainty @ np.abs(self._dM @ qdd + self._dc)
            if qdd_measured is not None:
                share = np.maximum(share, self._uncertainty @ np.abs(
                    self._dM @ np.asarray(qdd_measured, dtype=float) + self._dc))
            bound = bound + share
        return bound

    def noise_std(self, q, qdot, dt: float) -> np.ndarray:
        """Std of the residual from the measurement noise at ``(q, qdot)``, shape (n,).

        ``dt`` is the sampling period, s.
        """
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        if not self._due("noise_std", q, qdot):
            return self._noise
        M = self.model.momentum_terms(q, qdot)[0]
        var = self.velocity_noise ** 2 * np.sum(M * M, axis=1)
        if self.position_noise > 0.0:
            rows = np.zeros((self.n, self.n))
            for j in range(self.n):
                shifted = q.copy()
                shifted[j] += _DQ
                rows[:, j] = (self.model.momentum_terms(shifted, qdot)[0] - M) @ qdot / _DQ
            var = var + self.position_noise ** 2 * np.sum(rows * rows, axis=1)
        a = np.exp(-self.gain * dt)
        self._noise = (1.0 - a) / dt * np.sqrt(2.0 / (1.0 + a)) * np.sqrt(var)
        return self._noise

    def __repr__(self) -> str:
        return (f"ResidualBounds(n={self.n}, parts={len(self._parts)}, "
                f"noise=({self.position_noise:g}, {self.velocity_noise:g}))")

