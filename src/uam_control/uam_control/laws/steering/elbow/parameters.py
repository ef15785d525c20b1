"""The three inertia constants of the R_a R_u arm, read off any model of it (no rclpy).

A planar two-link arm with relative elbow angle ``q2`` has, for every set of link
parameters, the inertia matrix and velocity terms

    M11 = a1 + 2 a3 cos q2,   M12 = a2 + a3 cos q2,   M22 = a2,
    c1 = -a3 sin q2 (2 q1' q2' + q2'^2),   c2 = a3 sin q2 q1'^2

(:mod:`uam_control.models.rr_model`). :meth:`ElbowParameters.from_model` recovers
``(a1, a2, a3)`` from the model's own ``inertia(q)`` (at ``q2 = 0`` and ``pi/2``) and
checks, at two more configurations and one velocity, that the model has this structure,
no gravity and no friction: the elbow steering law is derived for that system only (the
paper's "underactuated manipulator in the absence of gravity"). Both
:class:`~uam_control.models.rr_model.RRModel` and
:class:`~uam_control.models.planar_chain.PlanarChainModel` of ``rr_horizontal`` qualify.

The constant the passive dynamics depends on is ``k = a3 / a2`` (dimensionless, 1.5 for
two uniform 1 m, 1 kg links): under PFL ``q2'' = -(1 + k cos q2) a - k sin q2 q1'^2``
(:mod:`.reduced`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ElbowParameters"]

# Configurations and velocity at which the model's structure is checked.
_CHECK_Q = ((0.3, 1.1), (-2.0, -2.5))
_CHECK_V = (0.7, -0.4)


@dataclass(frozen=True)
class ElbowParameters:
    """Inertia constants of the arm (kg m^2).

    Attributes
    ----------
    a1 : float
        ``M11`` at ``cos q2 = 0``.
    a2 : float
        ``M22`` (> 0).
    a3 : float
        Coupling ``m2 l1 r2``: ``M12 = a2 + a3 cos q2``.
    """

    a1: float
    a2: float
    a3: float

    def __post_init__(self):
        for name in ("a1", "a2", "a3"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"ElbowParameters.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, value)
        if self.a2 <= 0.0:
            raise ValueError(f"ElbowParameters.a2 must be > 0, got {self.a2!r}")
        if self.a1 - self.a2 - self.a3 ** 2 / self.a2 <= 0.0:
            raise ValueError("ElbowParameters: the inertia matrix must be positive definite "
                             "(a1 - a2 - a3^2/a2 > 0)")

    @property
    def k(self) -> float:
        """``a3 / a2`` (dimensionless)."""
        return self.a3 / self.a2

    @classmethod
    def from_model(cls, model, tol: float = 1e-9) -> "ElbowParameters":
        """Read ``(a1, a2, a3)`` off ``model.inertia`` and check ``model.bias``.

        Parameters
        ----------
        model : object
            Has ``inertia(q) -> (2, 2)`` and ``bias(q, qdot) -> (2,)`` (SI units).
        tol : float
            Relative tolerance of the structure check.

        Raises
        ------
        ValueError
            The model is not a friction-free, gravity-free planar 2R arm.
        """
        m0 = np.asarray(model.inertia(np.array([0.0, 0.0])), dtype=float)
        m90 = np.asarray(model.inertia(np.array([0.0, 0.5 * math.pi])), dtype=float)
        if m0.shape != (2, 2):
            raise ValueError(f"model: expected a 2-joint model, inertia has shape {m0.shape}")
        a1, a2 = float(m90[0, 0]), float(m90[1, 1])
        a3 = float(m0[0, 1]) - a2
        params = cls(a1, a2, a3)
        scale = max(abs(a1), abs(a2), abs(a3), 1.0)
        for q in _CHECK_Q:
            q = np.asarray(q, dtype=float)
            M = np.asarray(model.inertia(q), dtype=float)
            if np.abs(M - params.inertia(q[1])).max() > tol * scale:
                raise ValueError("model: inertia is not that of a planar 2R arm "
                                 "(M11 = a1 + 2 a3 cos q2, M12 = a2 + a3 cos q2, M22 = a2)")
            v = np.asarray(_CHECK_V, dtype=float)
            h = np.asarray(model.bias(q, v), dtype=float)
            if np.abs(h - params.bias(q[1], v[0], v[1])).max() > tol * scale:
                raise ValueError("model: bias has gravity, friction or terms other than a "
                                 "planar 2R arm's velocity terms")
            if np.abs(np.asarray(model.bias(q, np.zeros(2)), dtype=float)).max() > tol * scale:
                raise ValueError("model: bias is not zero at rest (gravity or elasticity)")
        return params

    # ------------------------------------------------------------------ closed forms
    def inertia(self, q2: float) -> np.ndarray:
        """``M(q2)``, shape (2, 2), kg m^2."""
        c = math.cos(q2)
        m12 = self.a2 + self.a3 * c
        return np.array([[self.a1 + 2.0 * self.a3 * c, m12], [m12, self.a2]])

    def bias(self, q2: float, v1: float, v2: float) -> np.ndarray:
        """``C(q, q') q'``, shape (2,), N m (rad/s in)."""
        h = self.a3 * math.sin(q2)
        return np.array([-h * (2.0 * v1 * v2 + v2 * v2), h * v1 * v1])

    def reduced_inertia(self, q2: float) -> float:
        """``M11 - M12^2 / M22`` (kg m^2): the effort per unit of ``a`` under PFL."""
        c = math.cos(q2)
        return self.a1 - self.a2 - self.a3 ** 2 * c * c / self.a2

    @property
    def reduced_inertia_max(self) -> float:
        """Largest :meth:`reduced_inertia`, ``a1 - a2`` (at ``cos q2 = 0``)."""
        return self.a1 - self.a2
