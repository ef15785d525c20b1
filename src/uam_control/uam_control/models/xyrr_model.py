"""Closed-form dynamics of the planar (XY)_a(RR)_u robot (paper Sect. VI-A), no rclpy.

Coordinates
-----------
*Joint* coordinates ``q = (x, y, q3, q4)`` are what the simulator publishes and what
encoders measure: ``x``, ``y`` (m) place the base of link 3, ``q3`` (rad) is link 3 from
the world x axis and ``q4`` (rad) is link 4 *relative to link 3*.
The paper uses *absolute* angles ``theta = (x, y, th3, th4)`` with ``th3 = q3`` and
``th4 = q3 + q4``. The map is linear and constant, ``theta = P q``, so velocities and
accelerations transform with the same ``P`` and the efforts on ``x``, ``y`` are the same
in both. Everything public here takes and returns joint coordinates unless its name says
``absolute``.

Masses
------
The x carriage (``m_x``) carries the y carriage (``m_y``), which carries link 3
(``m3, d3, I3, l3``), which carries link 4 (``m4, d4, I4``) hinged at distance ``l3``
along link 3. So ``x`` moves ``M_x = m_x + m_y + m3 + m4`` and ``y`` moves
``M_y = m_y + m3 + m4``. The robot lies in the horizontal plane: no gravity.

Paper constants: ``k_i = (I_i + m_i d_i^2)/(m_i d_i)`` (centre of percussion),
``lambda34 = m4 l3 d4/(m3 d3 + m4 l3)``. The flatness of Sect. VI-A needs link 4 hinged at
the centre of percussion of link 3, ``k3 = l3`` (:attr:`XYRRModel.hinged_at_cp`); only
then do the passive rows reduce to eq. (11).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["XYRRModel", "joint_to_absolute", "absolute_to_joint"]


def joint_to_absolute(q):
    """Joint coordinates (or velocities, accelerations) to the paper's absolute ones.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        ``(x, y, q3, q4)`` with ``q4`` relative to link 3 (m, m, rad, rad), or their
        time derivatives.

    Returns
    -------
    ndarray, shape (..., 4)
        ``(x, y, th3, th4)`` with ``th4 = q3 + q4``.
    """
    q = np.asarray(q, dtype=float)
    out = q.copy()
    out[..., 3] = q[..., 2] + q[..., 3]
    return out


def absolute_to_joint(theta):
    """Inverse of :func:`joint_to_absolute` (positions, velocities or accelerations).

    Parameters
    ----------
    theta : array_like, shape (..., 4)
        ``(x, y, th3, th4)``, absolute link angles.

    Returns
    -------
    ndarray, shape (..., 4)
        ``(x, y, q3, q4)`` with ``q4 = th4 - th3``.
    """
    theta = np.asarray(theta, dtype=float)
    out = theta.copy()
    out[..., 3] = theta[..., 3] - theta[..., 2]
    return out


@dataclass(frozen=True)
class XYRRModel:
    """The controller's own closed-form model of the (XY)_a(RR)_u robot.

    Parameters
    ----------
    m_x, m_y : float
        Masses of the x and y carriages (kg).
    m3, d3, I3, l3 : float
        Link 3: mass (kg), joint axis to centre of mass (m), centroidal inertia
        (kg m^2), length = distance to the hinge of link 4 (m).
    m4, d4, I4, l4 : float
        Link 4: mass, joint axis to centre of mass, centroidal inertia, length (l4 is
        only used for drawing; it does not enter the dynamics).
    friction : tuple of 4 float
        Viscous friction ``b_i`` on each *joint* coordinate (N s/m, N m s/rad), so the
        friction force on joint ``i`` is ``-b_i qdot_i``. Friction on the passive joints
        breaks eq. (11) and with it the exact flatness; the config files have zero.
    effort_limit : tuple of 4 float
        Actuator bounds (N), 0 on the passive joints.
    """

    m_x: float = 1.0
    m_y: float = 1.0
    m3: float = 1.0
    d3: float = 0.5
    I3: float = 0.25
    l3: float = 1.0
    m4: float = 1.0
    d4: float = 0.5
    I4: float = 1.0 / 12.0
    l4: float = 1.0
    friction: tuple = (0.0, 0.0, 0.0, 0.0)
    effort_limit: tuple = (400.0, 400.0, 0.0, 0.0)
    # Derived constants, filled in __post_init__ (plain floats: they are read in the
    # 1 kHz hot path, where numpy scalars would be slow).
    M_x: float = field(init=False)
    M_y: float = field(init=False)
    h3: float = field(init=False)
    h4: float = field(init=False)
    J3: float = field(init=False)
    J4: float = field(init=False)

    #: Number of joints (x, y, q3, q4), as the generic RobotModel protocol has it.
    n = 4

    def __post_init__(self):
        for name in ("m_x", "m_y", "m3", "d3", "I3", "l3", "m4", "d4", "I4"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"XYRRModel.{name} must be finite and >= 0, got {value}")
            object.__setattr__(self, name, value)
        if self.m3 <= 0 or self.m4 <= 0 or self.d3 <= 0 or self.d4 <= 0:
            raise ValueError("XYRRModel: m3, m4, d3, d4 must be > 0 (centres of percussion)")
        fr = tuple(float(b) for b in self.friction)
        lim = tuple(float(b) for b in self.effort_limit)
        if len(fr) != 4 or len(lim) != 4:
            raise ValueError("XYRRModel.friction and effort_limit need 4 entries")
        object.__setattr__(self, "friction", fr)
        object.__setattr__(self, "effort_limit", lim)
        set_ = object.__setattr__
        set_(self, "M_x", self.m_x + self.m_y + self.m3 + self.m4)
        set_(self, "M_y", self.m_y + self.m3 + self.m4)
        # h3, h4: first moments that couple the base to links 3 and 4.
        set_(self, "h3", self.m3 * self.d3 + self.m4 * self.l3)
        set_(self, "h4", self.m4 * self.d4)
        # J3, J4: inertias of links 3 (with link 4's mass at its tip) and 4 about their
        # joint axes.
        set_(self, "J3", self.I3 + self.m3 * self.d3 ** 2 + self.m4 * self.l3 ** 2)
        set_(self, "J4", self.I4 + self.m4 * self.d4 ** 2)

    #: Joint <-> absolute coordinate maps (positions, velocities, accelerations).
    to_absolute = staticmethod(joint_to_absolute)
    to_joint = staticmethod(absolute_to_joint)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_spec(cls, spec) -> "XYRRModel":
        """Build from a :class:`uam_common.robot_spec.RobotSpec` of structure ``"xyrr"``.

        ``link_mass[0]`` is the x carriage, ``link_mass[1]`` the y carriage; bodies 2, 3
        are links 3, 4 (``link_com`` = d, ``link_inertia`` = I, ``link_length`` = l).
        """
        if spec.structure != "xyrr":
            raise ValueError(f"XYRRModel needs an xyrr robot, got structure '{spec.structure}'")
        if any(spec.gravity):
            raise ValueError(f"XYRRModel is the horizontal-plane model, got gravity "
                             f"{list(spec.gravity)} m/s^2 (PlanarChainModel has it)")
        m, d, inertia, length = (spec.link_mass, spec.link_com, spec.link_inertia,
                                 spec.link_length)
        return cls(m_x=float(m[0]), m_y=float(m[1]), m3=float(m[2]), d3=float(d[2]),
                   I3=float(inertia[2]), l3=float(length[2]), m4=float(m[3]), d4=float(d[3]),
                   I4=float(inertia[3]), l4=float(length[3]),
                   friction=tuple(float(b) for b in spec.viscous_friction),
                   effort_limit=tuple(float(b) for b in spec.effort_limit))

    # ------------------------------------------------------------------ paper constants
    @property
    def k3(self) -> float:
        """Centre of percussion of link 3, ``(I3 + m3 d3^2)/(m3 d3)`` (m)."""
        return (self.I3 + self.m3 * self.d3 ** 2) / (self.m3 * self.d3)

    @property
    def k4(self) -> float:
        """Centre of percussion of link 4, ``(I4 + m4 d4^2)/(m4 d4)`` (m)."""
        return (self.I4 + self.m4 * self.d4 ** 2) / (self.m4 * self.d4)

    @property
    def lambda34(self) -> float:
        """``m4 l3 d4/(m3 d3 + m4 l3)`` (m), the coupling length of eq. (11)."""
        return self.m4 * self.l3 * self.d4 / self.h3

    @property
    def kappa(self) -> float:
        """``k4 - lambda34`` (m); > 0 always (it appears in mu and in eq. (14))."""
        return self.k4 - self.lambda34

    @property
    def hinged_at_cp(self) -> bool:
        """True when link 4 is hinged at the centre of percussion of link 3 (k3 = l3)."""
        return abs(self.k3 - self.l3) <= 1e-9 * max(1.0, self.l3)

    # ------------------------------------------------------------------ full dynamics
    def inertia(self, q) -> np.ndarray:
        """Inertia matrix ``B(q)`` in joint coordinates.

        Parameters
        ----------
        q : array_like, shape (4,)
            ``(x, y, q3, q4)`` (m, m, rad, rad), q4 relative.

        Returns
        -------
        ndarray, shape (4, 4)
            Symmetric positive definite, kg / kg m / kg m^2.
        """
        q3 = float(q[2])
        th4 = q3 + float(q[3])
        s3, c3, s4, c4 = math.sin(q3), math.cos(q3), math.sin(th4), math.cos(th4)
        c34 = math.cos(float(q[3]))  # cos(th3 - th4) = cos(q4)
        h3, h4 = self.h3, self.h4
        # Absolute-angle entries, then B_joint = P^T B_abs P with d/dq3 = d/dth3 + d/dth4.
        bx3, by3 = -h3 * s3, h3 * c3
        bx4, by4 = -h4 * s4, h4 * c4
        b34 = h4 * self.l3 * c34
        J3, J4 = self.J3, self.J4
        return np.array([
            [self.M_x, 0.0, bx3 + bx4, bx4],
            [0.0, self.M_y, by3 + by4, by4],
            [bx3 + bx4, by3 + by4, J3 + 2.0 * b34 + J4, b34 + J4],
            [bx4, by4, b34 + J4, J4],
        ])

    def momentum_terms(self, q, qdot):
        """``(B, C qdot, g, C^T qdot)`` for the generalized-momentum observer, joint coordinates.

        ``C^T qdot = dT/dq`` (Lagrange), T the kinetic energy; with ``w4 = q3' + q4'``
        (the absolute rate of link 4)::

            dT/dq3 = -x' (h3 c3 q3' + h4 c4 w4) - y' (h3 s3 q3' + h4 s4 w4)
            dT/dq4 = -h4 w4 (x' c4 + y' s4) - h4 l3 sin(q4) q3' w4

        No gravity; friction is not included (the observer is given its own).
        """
        q3 = float(q[2])
        th4 = q3 + float(q[3])
        xd, yd, w3, w4r = (float(v) for v in qdot)
        w4 = w3 + w4r
        s3, c3, s4, c4 = math.sin(q3), math.cos(q3), math.sin(th4), math.cos(th4)
        h3, h4 = self.h3, self.h4
        ct3 = -xd * (h3 * c3 * w3 + h4 * c4 * w4) - yd * (h3 * s3 * w3 + h4 * s4 * w4)
        ct4 = -h4 * w4 * (xd * c4 + yd * s4) - h4 * self.l3 * math.sin(float(q[3])) * w3 * w4
        friction = np.asarray(self.friction, dtype=float) * np.asarray(qdot, dtype=float)
        return (self.inertia(q), self.bias(q, qdot) - friction, np.zeros(4),
                np.array([0.0, 0.0, ct3, ct4]))

    def bias(self, q, qdot) -> np.ndarray:
        """Velocity (Coriolis/centrifugal) and friction terms ``c(q, qdot)``.

        The dynamics are ``B(q) qddot + c(q, qdot) = tau``.

        Parameters
        ----------
        q, qdot : array_like, shape (4,)
            Joint positions and velocities.

        Returns
        -------
        ndarray, shape (4,)
            N, N, N m, N m.
        """
        return np.array(self._bias_tuple(q, qdot))

    def _bias_tuple(self, q, qdot):
        q3 = float(q[2])
        th4 = q3 + float(q[3])
        w3 = float(qdot[2])
        w4 = w3 + float(qdot[3])          # absolute rate of link 4
        s3, c3, s4, c4 = math.sin(q3), math.cos(q3), math.sin(th4), math.cos(th4)
        s34 = -math.sin(float(q[3]))      # sin(th3 - th4)
        h3, h4, l3 = self.h3, self.h4, self.l3
        cx = -h3 * c3 * w3 * w3 - h4 * c4 * w4 * w4
        cy = -h3 * s3 * w3 * w3 - h4 * s4 * w4 * w4
        c3a = h4 * l3 * s34 * w4 * w4     # absolute-angle rows ...
        c4a = -h4 * l3 * s34 * w3 * w3
        b = self.friction
        return (cx + b[0] * float(qdot[0]), cy + b[1] * float(qdot[1]),
                c3a + c4a + b[2] * w3, c4a + b[3] * float(qdot[3]))   # ... times P^T

    def kinetic_energy(self, q, qdot) -> float:
        """``0.5 qdot^T B(q) qdot`` (J)."""
        qd = np.asarray(qdot, dtype=float)
        return 0.5 * float(qd @ self.inertia(q) @ qd)

    def acceleration(self, q, qdot, tau) -> np.ndarray:
        """Forward dynamics ``qddot = B^{-1} (tau - c)``.

        Parameters
        ----------
        q, qdot : array_like, shape (4,)
            Joint positions and velocities.
        tau : array_like, shape (4,)
            Joint efforts (N, N, N m, N m); the passive entries are normally 0.

        Returns
        -------
        ndarray, shape (4,)
            Joint accelerations.
        """
        rhs = np.asarray(tau, dtype=float) - np.array(self._bias_tuple(q, qdot))
        return np.linalg.solve(self.inertia(q), rhs)

    def acceleration_xyrr(self, q3, q4, xd, yd, q3d, q4d, tx, ty, t3=0.0, t4=0.0):
        """Scalar fast path of :meth:`acceleration` (plain floats, joint coordinates).

        Block elimination of the 4x4 system (the base block is diagonal), about ten times
        faster than ``numpy.linalg.solve`` on a 4x4; for simulation loops in tests and
        offline computations. Returns ``(xdd, ydd, q3dd, q4dd)``.
        """
        (bx3, bx4, by3, by4, u33, u34, u44, cx, cy, cu3, cu4) = self._passive_blocks(
            q3, q4, q3d, q4d, xd, yd)
        ix, iy = 1.0 / self.M_x, 1.0 / self.M_y
        rx, ry = tx - cx, ty - cy
        # Schur complement of the base block: S = B_uu - B_ua M_a^-1 B_au.
        s33 = u33 - bx3 * bx3 * ix - by3 * by3 * iy
        s34 = u34 - bx3 * bx4 * ix - by3 * by4 * iy
        s44 = u44 - bx4 * bx4 * ix - by4 * by4 * iy
        r3 = t3 - cu3 - bx3 * ix * rx - by3 * iy * ry
        r4 = t4 - cu4 - bx4 * ix * rx - by4 * iy * ry
        det = s33 * s44 - s34 * s34
        p3 = (s44 * r3 - s34 * r4) / det
        p4 = (s33 * r4 - s34 * r3) / det
        return (rx - bx3 * p3 - bx4 * p4) * ix, (ry - by3 * p3 - by4 * p4) * iy, p3, p4

    # ------------------------------------------------------------------ PFL (eq. 4)
    def pfl_effort(self, q, qdot, a) -> np.ndarray:
        """Partial feedback linearization, eq. (4): the effort that makes ``qddot_a = a``.

        Parameters
        ----------
        q, qdot : array_like, shape (4,)
            Joint positions and velocities.
        a : array_like, shape (2,)
            Desired accelerations of ``x`` and ``y`` (m/s^2).

        Returns
        -------
        ndarray, shape (4,)
            ``(tau_x, tau_y, 0, 0)`` (N).
        """
        tx, ty = self.pfl_effort_xy(float(q[2]), float(q[3]), float(qdot[0]),
                                    float(qdot[1]), float(qdot[2]), float(qdot[3]),
                                    float(a[0]), float(a[1]))
        return np.array([tx, ty, 0.0, 0.0])

    def pfl_effort_xy(self, q3, q4, xd, yd, q3d, q4d, ax, ay):
        """Scalar fast path of :meth:`pfl_effort` (plain floats, joint coordinates).

        Works element-wise on numpy arrays too. Returns ``(tau_x, tau_y)`` in N.
        It solves the passive rows ``B_uu qddot_u = -B_ua a - c_u`` and then evaluates
        the actuated rows, which is eq. (4) without forming the Schur complement.
        """
        B = self._passive_blocks(q3, q4, q3d, q4d, xd, yd)
        (bx3, bx4, by3, by4, u33, u34, u44, cx, cy, cu3, cu4) = B
        r3 = -(bx3 * ax + by3 * ay) - cu3
        r4 = -(bx4 * ax + by4 * ay) - cu4
        det = u33 * u44 - u34 * u34
        p3 = (u44 * r3 - u34 * r4) / det
        p4 = (u33 * r4 - u34 * r3) / det
        tx = self.M_x * ax + bx3 * p3 + bx4 * p4 + cx
        ty = self.M_y * ay + by3 * p3 + by4 * p4 + cy
        return tx, ty

    def _passive_blocks(self, q3, q4, q3d, q4d, xd, yd):
        """Entries of B_ua, B_uu, c_a, c_u in joint coordinates (floats or arrays)."""
        lib = math if isinstance(q3, float) else np
        th4 = q3 + q4
        w4 = q3d + q4d
        s3, c3, s4, c4 = lib.sin(q3), lib.cos(q3), lib.sin(th4), lib.cos(th4)
        c34, s34 = lib.cos(q4), -lib.sin(q4)
        h3, h4, l3 = self.h3, self.h4, self.l3
        bx4, by4 = -h4 * s4, h4 * c4
        bx3, by3 = -h3 * s3 + bx4, h3 * c3 + by4          # joint column q3
        b34 = h4 * l3 * c34
        u33, u34, u44 = self.J3 + 2.0 * b34 + self.J4, b34 + self.J4, self.J4
        b = self.friction
        cx = -h3 * c3 * q3d * q3d - h4 * c4 * w4 * w4 + b[0] * xd
        cy = -h3 * s3 * q3d * q3d - h4 * s4 * w4 * w4 + b[1] * yd
        c3a = h4 * l3 * s34 * w4 * w4
        c4a = -h4 * l3 * s34 * q3d * q3d
        cu3 = c3a + c4a + b[2] * q3d
        cu4 = c4a + b[3] * q4d
        return bx3, bx4, by3, by4, u33, u34, u44, cx, cy, cu3, cu4

    def passive_acceleration(self, q, qdot, a) -> np.ndarray:
        """Passive joint accelerations under PFL, eq. (6), in joint coordinates.

        Parameters
        ----------
        q, qdot : array_like, shape (4,)
        a : array_like, shape (2,)
            Accelerations of x, y (m/s^2).

        Returns
        -------
        ndarray, shape (2,)
            ``(q3ddot, q4ddot)`` with q4 relative (rad/s^2).
        """
        bx3, bx4, by3, by4, u33, u34, u44, _, _, cu3, cu4 = self._passive_blocks(
            float(q[2]), float(q[3]), float(qdot[2]), float(qdot[3]), float(qdot[0]),
            float(qdot[1]))
        r3 = -(bx3 * a[0] + by3 * a[1]) - cu3
        r4 = -(bx4 * a[0] + by4 * a[1]) - cu4
        det = u33 * u44 - u34 * u34
        return np.array([(u44 * r3 - u34 * r4) / det, (u33 * r4 - u34 * r3) / det])

    # ------------------------------------------------------------------ eq. (11)
    def eq11(self, theta, thetadot):
        """The reduced passive dynamics, eq. (11), in absolute angles.

        After PFL and a constant scaling of the passive rows (divide the th3 row by
        ``m3 d3 + m4 l3`` and the th4 row by ``m4 d4``) the passive dynamics read

            l3 th3'' + lambda34 c34 th4'' = s3 a_x - c3 a_y - lambda34 s34 th4'^2
            l3 c34 th3'' + k4 th4''       = s4 a_x - c4 a_y + l3 s34 th3'^2

        This holds only when ``k3 = l3`` (the th3'' coefficient is ``J3/h3 = k3`` in
        general); friction on passive joints is not part of eq. (11).

        Parameters
        ----------
        theta, thetadot : array_like, shape (4,)
            Absolute coordinates ``(x, y, th3, th4)`` and their rates.

        Returns
        -------
        M : ndarray, shape (2, 2)
            Coefficients of ``(th3'', th4'')``.
        N : ndarray, shape (2, 2)
            Coefficients of ``(a_x, a_y)`` on the right-hand side.
        r : ndarray, shape (2,)
            Velocity terms on the right-hand side.
        """
        th3, th4 = float(theta[2]), float(theta[3])
        w3, w4 = float(thetadot[2]), float(thetadot[3])
        lam, l3, k4 = self.lambda34, self.l3, self.k4
        s3, c3, s4, c4 = math.sin(th3), math.cos(th3), math.sin(th4), math.cos(th4)
        s34, c34 = math.sin(th3 - th4), math.cos(th3 - th4)
        M = np.array([[l3, lam * c34], [l3 * c34, k4]])
        N = np.array([[s3, -c3], [s4, -c4]])
        r = np.array([-lam * s34 * w4 * w4, l3 * s34 * w3 * w3])
        return M, N, r

    def eq11_acceleration(self, theta, thetadot, a) -> np.ndarray:
        """Absolute passive accelerations ``(th3'', th4'')`` solving eq. (11) for input a."""
        M, N, r = self.eq11(theta, thetadot)
        return np.linalg.solve(M, N @ np.asarray(a, dtype=float) + r)
