"""Closed-form dynamics of a planar two-link arm under gravity (R R), no rclpy.

The Pendubot (R_a R_u) and the Acrobot (R_u R_a) of Table I, rows 3 and 4, and the fully
actuated arm they come from. Joint 1 (``q1``) rotates link 1 about the fixed base, joint 2
(``q2``) link 2 relative to link 1 (an encoder reading), both about z. Angles are measured
from the world x axis, and gravity ``g = (gx, gy)`` (m/s^2) lies in the plane of the arm:
the robot files put it along +x, so that ``q = 0`` hangs down and ``(pi, 0)`` is upright,
the convention of the RealAI Gym leaderboard (issue 16).

With ``m_i``, ``r_i`` (joint to centre of mass), ``I_i`` (centroidal), ``l1``,
``c2 = cos q2`` the dynamics are ``M(q) q'' + C(q, q') q' + G(q) + b q' = tau`` with

    M11 = I1 + m1 r1^2 + I2 + m2 (l1^2 + r2^2 + 2 l1 r2 c2)
    M12 = I2 + m2 (r2^2 + l1 r2 c2),   M22 = I2 + m2 r2^2
    C q' = h (-(2 q1' q2' + q2'^2), q1'^2),   h = m2 l1 r2 sin q2
    G = dV/dq,   V = -g . (m1 p1 + m2 p2)

where ``p1 = r1 e(q1)``, ``p2 = l1 e(q1) + r2 e(q1 + q2)``, ``e(a) = (cos a, sin a)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["RRModel"]


@dataclass(frozen=True)
class RRModel:
    """The controller's closed-form model of a two-link arm under gravity.

    Parameters
    ----------
    m1, m2 : float
        Link masses, kg (> 0).
    r1, r2 : float
        Joint axis to the centre of mass of each link, m (> 0).
    I1, I2 : float
        Centroidal moments of inertia about z, kg m^2 (>= 0).
    l1 : float
        Joint 1 to joint 2, m (> 0).
    gravity : tuple of 2 float
        ``(gx, gy)``, m/s^2, in the plane of the arm.
    friction : tuple of 2 float
        Viscous friction ``(b1, b2)``, N m s/rad, part of :meth:`bias`.
    """

    m1: float
    m2: float
    r1: float
    r2: float
    I1: float
    I2: float
    l1: float
    gravity: tuple = (0.0, 0.0)
    friction: tuple = (0.0, 0.0)
    # Derived constants (plain floats), filled in __post_init__.
    a1: float = field(init=False)     # I1 + m1 r1^2 + I2 + m2 (l1^2 + r2^2)
    a2: float = field(init=False)     # I2 + m2 r2^2
    a3: float = field(init=False)     # m2 l1 r2
    g1: float = field(init=False)     # m1 r1 + m2 l1: first moment about joint 1
    g2: float = field(init=False)     # m2 r2

    n = 2

    def __post_init__(self):
        for name in ("m1", "m2", "r1", "r2", "I1", "I2", "l1"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"RRModel.{name} must be finite and >= 0, got {value}")
            object.__setattr__(self, name, value)
        if min(self.m1, self.m2, self.r1, self.r2, self.l1) <= 0.0:
            raise ValueError("RRModel: m1, m2, r1, r2, l1 must be > 0")
        for name in ("gravity", "friction"):
            values = tuple(float(v) for v in getattr(self, name))
            if len(values) != 2 or not all(map(math.isfinite, values)):
                raise ValueError(f"RRModel.{name} must be 2 finite values, got {values}")
            object.__setattr__(self, name, values)
        set_ = object.__setattr__
        set_(self, "a1", self.I1 + self.m1 * self.r1 ** 2 + self.I2
             + self.m2 * (self.l1 ** 2 + self.r2 ** 2))
        set_(self, "a2", self.I2 + self.m2 * self.r2 ** 2)
        set_(self, "a3", self.m2 * self.l1 * self.r2)
        set_(self, "g1", self.m1 * self.r1 + self.m2 * self.l1)
        set_(self, "g2", self.m2 * self.r2)

    @classmethod
    def from_spec(cls, spec, friction=None) -> "RRModel":
        """Build from a :class:`uam_common.robot_spec.RobotSpec` of structure ``"rr"``."""
        if spec.structure != "rr":
            raise ValueError(f"RRModel needs an rr robot, got structure '{spec.structure}'")
        fr = spec.viscous_friction if friction is None else friction
        return cls(m1=float(spec.link_mass[0]), m2=float(spec.link_mass[1]),
                   r1=float(spec.link_com[0]), r2=float(spec.link_com[1]),
                   I1=float(spec.link_inertia[0]), I2=float(spec.link_inertia[1]),
                   l1=float(spec.link_length[0]), gravity=tuple(spec.gravity),
                   friction=tuple(float(b) for b in fr))

    # ------------------------------------------------------------------ dynamics
    def inertia(self, q) -> np.ndarray:
        """``M(q)``, shape (2, 2), kg m^2."""
        c2 = math.cos(float(q[1]))
        m12 = self.a2 + self.a3 * c2
        return np.array([[self.a1 + 2.0 * self.a3 * c2, m12], [m12, self.a2]])

    def coriolis(self, q, qdot) -> np.ndarray:
        """``C(q, q') q'``, shape (2,), N m."""
        h = self.a3 * math.sin(float(q[1]))
        v1, v2 = float(qdot[0]), float(qdot[1])
        return np.array([-h * (2.0 * v1 * v2 + v2 * v2), h * v1 * v1])

    def gravity_torque(self, q) -> np.ndarray:
        """``G(q) = dV/dq``, shape (2,), N m."""
        gx, gy = self.gravity
        q1, q12 = float(q[0]), float(q[0]) + float(q[1])
        # dV/da of -g . (k e(a)) is k (gx sin a - gy cos a)
        t2 = self.g2 * (gx * math.sin(q12) - gy * math.cos(q12))
        return np.array([self.g1 * (gx * math.sin(q1) - gy * math.cos(q1)) + t2, t2])

    def bias(self, q, qdot) -> np.ndarray:
        """``h(q, q') = C q' + G + b q'``, shape (2,), N m."""
        b = self.friction
        return (self.coriolis(q, qdot) + self.gravity_torque(q)
                + np.array([b[0] * float(qdot[0]), b[1] * float(qdot[1])]))

    def momentum_terms(self, q, qdot):
        """``(M, C qdot, G, C^T qdot)`` for the generalized-momentum observer.

        ``C^T qdot = dT/dq`` (Lagrange), here ``(0, -m2 l1 r2 sin(q2) q1' (q1' + q2'))``;
        friction is not included (the observer is given its own)."""
        h = self.a3 * math.sin(float(q[1]))
        v1, v2 = float(qdot[0]), float(qdot[1])
        return (self.inertia(q), self.coriolis(q, qdot), self.gravity_torque(q),
                np.array([0.0, -h * v1 * (v1 + v2)]))

    def forward_dynamics(self, q, qdot, tau) -> np.ndarray:
        """``q'' = M^-1 (tau - h)``, shape (2,), rad/s^2."""
        return np.linalg.solve(self.inertia(q), np.asarray(tau, dtype=float)
                               - self.bias(q, qdot))

    def kinetic_energy(self, q, qdot) -> float:
        """``0.5 q'^T M q'`` (J)."""
        v = np.asarray(qdot, dtype=float)
        return 0.5 * float(v @ self.inertia(q) @ v)

    def potential_energy(self, q) -> float:
        """``V(q) = -g . (m1 p1 + m2 p2)`` (J; 0 with both centres of mass on the base)."""
        gx, gy = self.gravity
        q1, q12 = float(q[0]), float(q[0]) + float(q[1])
        px = self.g1 * math.cos(q1) + self.g2 * math.cos(q12)
        py = self.g1 * math.sin(q1) + self.g2 * math.sin(q12)
        return -(gx * px + gy * py)

    def energy(self, q, qdot) -> float:
        """Total mechanical energy ``T + V`` (J)."""
        return self.kinetic_energy(q, qdot) + self.potential_energy(q)
