"""Closed-form rigid-body dynamics of any planar serial chain of a robot file (no rclpy).

The robot files describe chains of ``slide_x``, ``slide_y`` and ``hinge`` joints in a plane
(:mod:`uam_common.robot_spec`): a slide translates the next body along the x / y axis of
the previous body's frame (the world for the first joint), a hinge rotates it about z.
This module gives, for any such chain, the terms of eq. (1)

    M(q) q'' + C(q, q') q' + G(q) + B q' = tau,

computed from the chain's forward kinematics: with ``c_i(q)`` the centre of mass of body
``i``, ``J_i = dc_i/dq`` (2 x n) and ``phi_i`` its angle (``dphi_i/dq_j = 1`` for every
hinge ``j <= i``),

* ``M = sum_i m_i J_i^T J_i + I_i w_i^T w_i`` (``w_i`` the row of ones on the hinges up to
  ``i``),
* ``C q' = sum_i m_i J_i^T (J_i' q')``: the centre of mass's acceleration at ``q'' = 0``,
  by the velocity recursion below (a planar body's angular acceleration has no such term),
* ``G = -sum_i m_i J_i^T g``,
* ``dT/dq = sum_i m_i J_i'^T v_i``, since ``d v_i / dq_j = d/dt (dc_i/dq_j)`` (the
  second derivatives of ``c_i`` are symmetric); the generalized-momentum observer uses it
  as ``C^T q'``.

The closed forms of the paper's robots (:mod:`.pr_model`, :mod:`.xyrr_model`,
:mod:`.rr_model`) are special cases; the tests check all of them, MuJoCo and a numerical
Lagrangian against this one. The loops run over the joints (n <= 6 here): this model is
for analysis, planning and the robots without a hand-derived model, not for a hot loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["PlanarChainModel", "ChainKinematics"]


def _perp(v):
    """``z x v`` for a planar vector ``v``: ``(-v_y, v_x)``."""
    return np.array([-v[1], v[0]])


@dataclass(frozen=True)
class ChainKinematics:
    """Positions, velocities and Jacobians of every body at one state.

    Attributes
    ----------
    origins : ndarray, shape (n, 2)
        Joint ``i``'s point on body ``i`` (the body frame's origin), m.
    angles : ndarray, shape (n,)
        Body ``i``'s angle from the world x axis, rad.
    rates : ndarray, shape (n,)
        Body ``i``'s angular velocity, rad/s.
    com : ndarray, shape (n, 2)
        Centres of mass, m.
    com_jacobian : ndarray, shape (n, 2, n)
        ``dc_i/dq``.
    com_velocity : ndarray, shape (n, 2)
        ``c_i' = J_i q'``, m/s.
    com_bias_acceleration : ndarray, shape (n, 2)
        ``J_i' q'``: the acceleration of ``c_i`` when ``q'' = 0``, m/s^2.
    com_jacobian_rate : ndarray, shape (n, 2, n)
        ``J_i'``, the time derivative of ``dc_i/dq``.
    """

    origins: np.ndarray
    angles: np.ndarray
    rates: np.ndarray
    com: np.ndarray
    com_jacobian: np.ndarray
    com_velocity: np.ndarray
    com_bias_acceleration: np.ndarray
    com_jacobian_rate: np.ndarray


@dataclass(frozen=True)
class PlanarChainModel:
    """The controller's closed-form model of a planar chain.

    Parameters
    ----------
    joint_types : tuple of str
        ``slide_x`` / ``slide_y`` / ``hinge`` per joint, base to tip.
    link_mass, link_com, link_inertia, link_length : ndarray, shape (n,)
        Body mass (kg), joint axis to centre of mass along the body (m), centroidal
        inertia about z (kg m^2), joint ``i`` to joint ``i+1`` along body ``i`` (m).
    gravity : ndarray, shape (2,)
        In the plane, m/s^2.
    friction : ndarray, shape (n,)
        Viscous friction ``b_i`` (N s/m or N m s/rad).
    """

    joint_types: tuple
    link_mass: np.ndarray
    link_com: np.ndarray
    link_inertia: np.ndarray
    link_length: np.ndarray
    gravity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    friction: np.ndarray | None = None

    def __post_init__(self):
        n = len(self.joint_types)
        for name in ("link_mass", "link_com", "link_inertia", "link_length"):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != (n,):
                raise ValueError(f"{name}: expected {n} values, got shape {value.shape}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        friction = np.zeros(n) if self.friction is None else np.array(self.friction, float)
        if friction.shape != (n,):
            raise ValueError(f"friction: expected {n} values, got shape {friction.shape}")
        friction.setflags(write=False)
        object.__setattr__(self, "friction", friction)
        gravity = np.array(self.gravity, dtype=float)
        if gravity.shape != (2,):
            raise ValueError(f"gravity: expected (x, y), got shape {gravity.shape}")
        gravity.setflags(write=False)
        object.__setattr__(self, "gravity", gravity)
        unknown = set(self.joint_types) - {"slide_x", "slide_y", "hinge"}
        if unknown:
            raise ValueError(f"joint_types: unknown {sorted(unknown)}")
        # rotational[i, j] = 1 when hinge j turns body i (j <= i)
        hinge = np.array([t == "hinge" for t in self.joint_types], dtype=float)
        object.__setattr__(self, "_rotational", np.tril(np.ones((n, n))) * hinge[None, :])

    @classmethod
    def from_spec(cls, spec, friction=None) -> "PlanarChainModel":
        """The model of a :class:`~uam_common.robot_spec.RobotSpec` (any chain)."""
        return cls(joint_types=tuple(spec.joint_types), link_mass=spec.link_mass,
                   link_com=spec.link_com, link_inertia=spec.link_inertia,
                   link_length=spec.link_length,
                   gravity=spec.gravity,
                   friction=spec.viscous_friction if friction is None else friction)

    @property
    def n(self) -> int:
        return len(self.joint_types)

    def centre_of_percussion(self, i: int) -> float:
        """``k_i = (I_i + m_i d_i^2)/(m_i d_i)`` of body ``i``, m."""
        m, d = self.link_mass[i], self.link_com[i]
        return float((self.link_inertia[i] + m * d * d) / (m * d))

    # -- kinematics ------------------------------------------------------------------
    def kinematics(self, q, qdot=None) -> ChainKinematics:
        """Every body's frame, centre of mass, Jacobian and their rates at ``(q, q')``.

        Parameters
        ----------
        q, qdot : array_like, shape (n,)
            Joint positions (m or rad) and velocities (0 when omitted).
        """
        n = self.n
        q = np.asarray(q, dtype=float)
        qdot = np.zeros(n) if qdot is None else np.asarray(qdot, dtype=float)
        origins = np.zeros((n, 2))
        velocities = np.zeros((n, 2))       # of the origins
        bias = np.zeros((n, 2))             # origin accelerations at q'' = 0
        angles = np.zeros(n)
        rates = np.zeros(n)
        axes = np.zeros((n, 2))             # world direction of each joint's motion
        axis_rates = np.zeros((n, 2))       # its time derivative (slides on a rotating body)
        o, v, a = np.zeros(2), np.zeros(2), np.zeros(2)
        phi, w = 0.0, 0.0
        for i, kind in enumerate(self.joint_types):
            if i > 0:
                e = np.array([math.cos(phi), math.sin(phi)]) * self.link_length[i - 1]
                o = o + e
                v = v + w * _perp(e)
                a = a - w * w * e
            if kind == "hinge":
                axes[i] = 0.0   # a hinge has no direction; its column is z x (c - o)
                phi, w = phi + q[i], w + qdot[i]
            else:
                base = phi + (0.0 if kind == "slide_x" else 0.5 * math.pi)
                u = np.array([math.cos(base), math.sin(base)])
                axes[i] = u
                axis_rates[i] = w * _perp(u)
                o = o + q[i] * u
                # d/dt(q u) = q' u + q w (z x u); at q'' = 0 its rate is
                # 2 q' w (z x u) - q w^2 u
                v = v + qdot[i] * u + q[i] * w * _perp(u)
                a = a + 2.0 * qdot[i] * w * _perp(u) - q[i] * w * w * u
            origins[i], velocities[i], bias[i] = o, v, a
            angles[i], rates[i] = phi, w
        com = np.zeros((n, 2))
        com_v = np.zeros((n, 2))
        com_a = np.zeros((n, 2))
        jac = np.zeros((n, 2, n))
        jac_rate = np.zeros((n, 2, n))
        for i in range(n):
            e = np.array([math.cos(angles[i]), math.sin(angles[i])]) * self.link_com[i]
            com[i] = origins[i] + e
            com_v[i] = velocities[i] + rates[i] * _perp(e)
            com_a[i] = bias[i] - rates[i] ** 2 * e
            for j in range(i + 1):
                if self.joint_types[j] == "hinge":
                    jac[i, :, j] = _perp(com[i] - origins[j])
                    jac_rate[i, :, j] = _perp(com_v[i] - velocities[j])
                else:
                    jac[i, :, j] = axes[j]
                    jac_rate[i, :, j] = axis_rates[j]
        return ChainKinematics(origins, angles, rates, com, jac, com_v, com_a, jac_rate)

    def point(self, q, body: int, distance: float) -> np.ndarray:
        """The point ``distance`` m along body ``body``'s x axis from its joint, shape (2,)."""
        k = self.kinematics(q)
        phi = k.angles[body]
        return k.origins[body] + distance * np.array([math.cos(phi), math.sin(phi)])

    # -- dynamics --------------------------------------------------------------------
    def inertia_matrix(self, kin: ChainKinematics) -> np.ndarray:
        """``M`` from precomputed kinematics, shape (n, n)."""
        jac = kin.com_jacobian
        return (np.einsum("i,iak,ial->kl", self.link_mass, jac, jac)
                + np.einsum("i,ik,il->kl", self.link_inertia, self._rotational, self._rotational))

    def inertia(self, q) -> np.ndarray:
        """``M(q)``, shape (n, n), kg and kg m^2 (mixed units per joint type)."""
        return self.inertia_matrix(self.kinematics(q))

    def coriolis(self, q, qdot) -> np.ndarray:
        """``C(q, q') q'``, shape (n,)."""
        kin = self.kinematics(q, qdot)
        return np.einsum("i,iak,ia->k", self.link_mass, kin.com_jacobian, kin.com_bias_acceleration)

    def gravity_torque(self, q) -> np.ndarray:
        """``G(q) = dV/dq``, shape (n,)."""
        kin = self.kinematics(q)
        return -np.einsum("i,iak,a->k", self.link_mass, kin.com_jacobian, self.gravity)

    def bias(self, q, qdot) -> np.ndarray:
        """``h(q, q') = C q' + G + B q'``, shape (n,)."""
        kin = self.kinematics(q, qdot)
        return self._bias(kin, np.asarray(qdot, dtype=float))

    def _bias(self, kin: ChainKinematics, qdot: np.ndarray) -> np.ndarray:
        jac = kin.com_jacobian
        return (np.einsum("i,iak,ia->k", self.link_mass, jac, kin.com_bias_acceleration)
                - np.einsum("i,iak,a->k", self.link_mass, jac, self.gravity)
                + self.friction * qdot)

    def momentum_terms(self, q, qdot):
        """``(M, C q', G, C^T q')`` for the generalized-momentum observer.

        ``C^T q' = dT/dq`` (Lagrange); friction is not included (the observer is given its
        own)."""
        kin = self.kinematics(q, qdot)
        jac = kin.com_jacobian
        c_qdot = np.einsum("i,iak,ia->k", self.link_mass, jac, kin.com_bias_acceleration)
        g = -np.einsum("i,iak,a->k", self.link_mass, jac, self.gravity)
        dt_dq = np.einsum("i,iak,ia->k", self.link_mass, kin.com_jacobian_rate, kin.com_velocity)
        return self.inertia_matrix(kin), c_qdot, g, dt_dq

    def forward_dynamics(self, q, qdot, tau) -> np.ndarray:
        """``q'' = M^-1 (tau - h)``, shape (n,)."""
        qdot = np.asarray(qdot, dtype=float)
        kin = self.kinematics(q, qdot)
        return np.linalg.solve(self.inertia_matrix(kin),
                               np.asarray(tau, dtype=float) - self._bias(kin, qdot))

    def kinetic_energy(self, q, qdot) -> float:
        """``0.5 q'^T M q'``, J."""
        v = np.asarray(qdot, dtype=float)
        return 0.5 * float(v @ self.inertia(q) @ v)

    def potential_energy(self, q) -> float:
        """``V(q) = -g . sum_i m_i c_i``, J (0 with every centre of mass at the origin)."""
        kin = self.kinematics(q)
        return -float(self.gravity @ (self.link_mass @ kin.com))

    def energy(self, q, qdot) -> float:
        """``T + V``, J."""
        return self.kinetic_energy(q, qdot) + self.potential_energy(q)
