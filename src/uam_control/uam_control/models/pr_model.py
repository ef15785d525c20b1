"""Closed-form dynamics of the planar P_a R_u robot (paper Sect. VII-A, ERRATA), no rclpy.

Joint 1 (``q1``, m) is a prism along the world x axis that carries the hinge of link 2;
joint 2 (``q2``, rad) is that hinge, ``q2`` measured from the x axis. The robot lies in
the horizontal plane (no gravity). With ``J2 = I2 + m2 d2^2``, ``s2 = sin q2``,
``c2 = cos q2`` the full dynamics (ERRATA, "P_a R_u robot") are

    (m1 + m2) q1'' - m2 d2 s2 q2'' - m2 d2 c2 q2'^2 + b1 q1' = tau_a
    -m2 d2 s2 q1'' + J2 q2''                        + b2 q2' = 0

i.e. ``M(q) q'' + h(q, q') = (tau_a, 0)`` with

    M = [[m1 + m2, -m2 d2 s2], [-m2 d2 s2, J2]],
    h = (-m2 d2 c2 q2'^2 + b1 q1', b2 q2').

Under the PFL of eq. (4) (with the friction of *this* model cancelled) the system becomes
``q1'' = a`` and ``J2 q2'' = m2 d2 s2 a`` (when b2 = 0: ``q2'' = sin(q2) a / k2``, with the
centre of percussion ``k2 = J2 / (m2 d2)``; 2.5 m for the paper's robot).

Everything in the 1 kHz hot path (:meth:`PRModel.pfl_force`) works on plain floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["PRModel"]


@dataclass(frozen=True)
class PRModel:
    """The controller's own closed-form model of the P_a R_u robot.

    Parameters
    ----------
    m1 : float
        Mass moved by the prism alone (the carriage), kg.
    m2 : float
        Mass of link 2, kg (> 0).
    I2 : float
        Centroidal moment of inertia of link 2 about z, kg m^2 (>= 0).
    d2 : float
        Hinge axis to the centre of mass of link 2, m (> 0: otherwise the passive joint is
        decoupled from the prism and uncontrollable).
    friction : tuple of 2 float
        Viscous friction ``(b1, b2)`` in N s/m and N m s/rad, part of :meth:`bias`.

    Attributes
    ----------
    n : int
        Number of joints (2). ``actuated_idx = (0,)``, ``passive_idx = (1,)``.
    J2 : float
        ``I2 + m2 d2^2``, inertia of link 2 about its hinge (kg m^2).
    k2 : float
        Centre of percussion ``J2 / (m2 d2)`` (m).
    """

    m1: float = 1.0
    m2: float = 1.0
    I2: float = 1.0
    d2: float = 0.5
    friction: tuple = (0.0, 0.0)
    n: int = field(default=2, init=False)
    actuated_idx: tuple = field(default=(0,), init=False)
    passive_idx: tuple = field(default=(1,), init=False)
    # Derived plain floats (read in the hot path).
    M11: float = field(init=False, repr=False)
    h2: float = field(init=False, repr=False)
    J2: float = field(init=False, repr=False)
    k2: float = field(init=False, repr=False)
    b1: float = field(init=False, repr=False)
    b2: float = field(init=False, repr=False)

    def __post_init__(self):
        set_ = object.__setattr__
        for name in ("m1", "m2", "I2", "d2"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"PRModel.{name} must be finite and >= 0, got {value}")
            set_(self, name, value)
        if self.m2 <= 0.0:
            raise ValueError(f"PRModel.m2 must be > 0, got {self.m2}")
        if self.d2 <= 0.0:
            raise ValueError(f"PRModel.d2 must be > 0 (centre of mass off the hinge axis), "
                             f"got {self.d2}")
        fr = tuple(float(b) for b in self.friction)
        if len(fr) != 2 or not all(math.isfinite(b) and b >= 0.0 for b in fr):
            raise ValueError(f"PRModel.friction must be two finite values >= 0, got "
                             f"{self.friction}")
        set_(self, "friction", fr)
        set_(self, "M11", self.m1 + self.m2)
        set_(self, "h2", self.m2 * self.d2)
        set_(self, "J2", self.I2 + self.m2 * self.d2 * self.d2)
        set_(self, "k2", self.J2 / self.h2)
        set_(self, "b1", fr[0])
        set_(self, "b2", fr[1])

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_spec(cls, spec, friction=None) -> "PRModel":
        """Build from a :class:`uam_common.robot_spec.RobotSpec` of structure ``"pr"``.

        ``link_mass = (m1, m2)``, ``link_inertia[1] = I2``, ``link_com[1] = d2``.
        ``friction=None`` takes ``spec.viscous_friction``; pass ``(0, 0)`` for a
        friction-free controller model whatever the plant has.
        """
        if spec.structure != "pr":
            raise ValueError(f"PRModel needs a pr robot, got structure '{spec.structure}'")
        if any(spec.gravity):
            raise ValueError(f"PRModel is the horizontal-plane model, got gravity "
                             f"{list(spec.gravity)} m/s^2 (PlanarChainModel has it)")
        fr = spec.viscous_friction if friction is None else friction
        return cls(m1=float(spec.link_mass[0]), m2=float(spec.link_mass[1]),
                   I2=float(spec.link_inertia[1]), d2=float(spec.link_com[1]),
                   friction=tuple(float(b) for b in fr))

    def with_friction(self, friction) -> "PRModel":
        """The same robot with other viscous friction ``(b1, b2)``."""
        return PRModel(self.m1, self.m2, self.I2, self.d2, friction=tuple(friction))

    # ------------------------------------------------------------------ full dynamics
    def inertia(self, q) -> np.ndarray:
        """Inertia matrix ``M(q)``, shape (2, 2): kg, kg m, kg m^2."""
        m12 = -self.h2 * math.sin(float(q[1]))
        return np.array([[self.M11, m12], [m12, self.J2]])

    def bias(self, q, qdot) -> np.ndarray:
        """Centrifugal and viscous friction terms ``h(q, qdot)``, shape (2,): N, N m.

        ``h = (-m2 d2 cos(q2) q2'^2 + b1 q1', b2 q2')``. No gravity (horizontal plane),
        and no Coriolis term in the passive row (M depends on q2 only).
        """
        w = float(qdot[1])
        return np.array([-self.h2 * math.cos(float(q[1])) * w * w + self.b1 * float(qdot[0]),
                         self.b2 * w])

    def momentum_terms(self, q, qdot):
        """``(M, C qdot, g, C^T qdot)`` for the generalized-momentum observer.

        ``C^T qdot = dT/dq`` (Lagrange; T the kinetic energy), here
        ``(0, -m2 d2 cos(q2) q1' q2')``; no gravity. Friction is not included (the
        observer is given its own).
        """
        q2, v1, v2 = float(q[1]), float(qdot[0]), float(qdot[1])
        s2, c2 = math.sin(q2), math.cos(q2)
        m12 = -self.h2 * s2
        inertia = np.array([[self.M11, m12], [m12, self.J2]])
        coriolis = np.array([-self.h2 * c2 * v2 * v2, 0.0])
        return inertia, coriolis, np.zeros(2), np.array([0.0, -self.h2 * c2 * v1 * v2])

    def forward_dynamics(self, q, qdot, tau) -> np.ndarray:
        """``qddot = M^{-1} (tau - h)`` for efforts ``tau = (tau_1, tau_2)``, shape (2,).

        ``tau_2`` is normally 0 (passive joint); it is accepted so that the fully actuated
        variant can use the same model.
        """
        r1, r2 = self.accelerations(float(q[1]), float(qdot[0]), float(qdot[1]),
                                    float(tau[0]), float(tau[1]))
        return np.array([r1, r2])

    def accelerations(self, q2, q1dot, q2dot, tau1, tau2=0.0):
        """Scalar fast path of :meth:`forward_dynamics`: returns ``(q1'', q2'')``."""
        s, c = math.sin(q2), math.cos(q2)
        m12 = -self.h2 * s
        f1 = tau1 + self.h2 * c * q2dot * q2dot - self.b1 * q1dot
        f2 = tau2 - self.b2 * q2dot
        det = self.M11 * self.J2 - m12 * m12
        return (self.J2 * f1 - m12 * f2) / det, (self.M11 * f2 - m12 * f1) / det

    def kinetic_energy(self, q, qdot) -> float:
        """``0.5 qdot^T M(q) qdot`` (J)."""
        v = np.asarray(qdot, dtype=float)
        return 0.5 * float(v @ self.inertia(q) @ v)

    # ------------------------------------------------------------------ PFL (eq. 4)
    def pfl_force(self, q2, q1dot, q2dot, a):
        """Eq. (4) for this robot: the prism force that makes ``q1'' = a`` (N).

        ``tau_a = (M11 - M12^2/J2) a + h1 - (M12/J2) h2`` with this model's friction; for
        b = 0 it is ERRATA's ``(m1 + m2 - (m2 d2 s2)^2/J2) a - m2 d2 c2 q2'^2``. Plain
        floats in, float out (also works element-wise on numpy arrays of equal shape).
        """
        lib = math if isinstance(q2, float) else np
        s, c = lib.sin(q2), lib.cos(q2)
        m12 = -self.h2 * s
        return ((self.M11 - m12 * m12 / self.J2) * a - self.h2 * c * q2dot * q2dot
                + self.b1 * q1dot - (m12 / self.J2) * self.b2 * q2dot)

    def pfl_effort(self, q, qdot, a) -> np.ndarray:
        """Eq. (4) as a full effort vector ``(tau_a, 0)`` for ``a`` of shape (1,) or scalar."""
        a1 = float(np.asarray(a, dtype=float).reshape(-1)[0])
        return np.array([self.pfl_force(float(q[1]), float(qdot[0]), float(qdot[1]), a1), 0.0])

    def passive_acceleration(self, q2, q2dot, a):
        """Eq. (6) for this robot: ``q2'' = (m2 d2 sin(q2) a - b2 q2') / J2`` (rad/s^2)."""
        return (self.h2 * math.sin(q2) * a - self.b2 * q2dot) / self.J2

    def reduced_passive_acceleration(self, q2, a):
        """The paper's reduced model ``q2'' = sin(q2) a / k2`` (friction-free)."""
        return math.sin(q2) * a / self.k2

    def max_force(self, a_abs, q2dot_abs=0.0, q1dot_abs=0.0):
        """Upper bound of ``|pfl_force|`` over q2 for ``|a| <= a_abs`` (N), for budgets."""
        return (self.M11 * a_abs + self.h2 * q2dot_abs * q2dot_abs + self.b1 * q1dot_abs
                + self.h2 / self.J2 * self.b2 * q2dot_abs)
