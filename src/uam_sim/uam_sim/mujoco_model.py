"""Generic controller-side rigid-body model read from MuJoCo (no rclpy).

:class:`MuJoCoModel` builds its *own* ``MjModel``/``MjData`` from a
:class:`~uam_common.robot_spec.RobotSpec` with :func:`uam_sim.mjcf.build_mjcf`
(so it never touches the simulator's state) and evaluates, at any state the
caller gives,

* ``M(q)`` (:meth:`MuJoCoModel.inertia`, composite rigid body + ``mj_fullM``),
* ``C(q, qdot) qdot + g(q)`` (+ the model's own viscous friction, zero by
  default: a controller does not know the plant's friction)
  (:meth:`MuJoCoModel.bias`, recursive Newton-Euler ``mj_rne`` without the
  inertial term),
* ``Mdot(q, qdot) qdot`` (:meth:`MuJoCoModel.mdot_times_qdot`), the
  directional derivative of ``M`` along ``qdot`` applied to ``qdot``,
* ``C(q, qdot)^T qdot = Mdot qdot - C qdot``
  (:meth:`MuJoCoModel.coriolis_transpose_times_qdot`), with ``C`` the
  Christoffel factorisation, for which ``Mdot = C + C^T``. It equals
  ``dT/dq`` at fixed ``qdot`` (``T`` the kinetic energy), the term the
  generalized-momentum observer needs.

``Mdot qdot`` has no closed form in MuJoCo; it is a 4th-order central finite
difference of ``s -> M(q + s v) qdot`` with ``v = qdot/|qdot|`` and step
:data:`FD_STEP` (in the units of ``q``: m and rad mixed, so the step is in the
norm of the joint vector). Truncation error ``~ FD_STEP^4 |d^5 M/ds^5| /30 *
|qdot|^2``, rounding ``~ eps |M| / FD_STEP * |qdot|^2``: about 1e-13 |qdot|^2
for the shipped robots (trigonometric ``M``), checked against the closed-form
PR and XYRR models in ``tests/test_mujoco_model.py``.

All vectors are in the spec's joint order (MuJoCo dof order; checked at
construction), SI units.
"""

from __future__ import annotations

import mujoco
import numpy as np

from uam_sim.mjcf import build_mjcf

__all__ = ["MuJoCoModel", "FD_STEP"]

#: Finite-difference step (norm of the joint-space displacement) for Mdot qdot.
FD_STEP = 1.0e-3
# 4th-order central stencil for f'(0): sum c_k f(k h) / h.
_STENCIL = ((-2.0, 1.0 / 12.0), (-1.0, -8.0 / 12.0), (1.0, 8.0 / 12.0), (2.0, -1.0 / 12.0))


class MuJoCoModel:
    """Rigid-body model ``M(q) qddot + C(q, qdot) qdot + g(q) + B qdot = tau``.

    Parameters
    ----------
    spec : RobotSpec
        The robot as the controller believes it is (pass a spec with changed
        masses to model a mismatch).
    friction : array_like, shape (n,), optional
        Viscous friction ``B = diag(b)`` the model includes in :meth:`bias`
        (N s/m, N m s/rad). Default: none.

    Attributes
    ----------
    n : int
        Number of joints.
    spec : RobotSpec
        The spec it was built from.
    """

    def __init__(self, spec, friction=None):
        self.spec = spec
        n = spec.n
        self.n = n
        if friction is None:
            b = np.zeros(n)
        else:
            b = np.array(friction, dtype=float)
            if b.shape != (n,) or not np.all(np.isfinite(b)) or np.any(b < 0.0):
                raise ValueError(f"friction: expected {n} finite numbers >= 0, got {friction!r}")
        self.friction = b
        # The MJCF damping is irrelevant here (qfrc_bias excludes passive forces);
        # build it friction-free so the model holds nothing the controller ignores.
        self._m = mujoco.MjModel.from_xml_string(build_mjcf(spec, friction=np.zeros(n)))
        self._d = mujoco.MjData(self._m)
        m = self._m
        if m.nq != n or m.nv != n:
            raise RuntimeError(f"MuJoCo model has nq={m.nq}, nv={m.nv}, expected {n}")
        for i, name in enumerate(spec.joint_names):
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid != i or m.jnt_qposadr[jid] != i or m.jnt_dofadr[jid] != i:
                raise RuntimeError(f"MJCF joint order differs from spec at '{name}'")
        self._qpos = self._d.qpos
        self._qvel = self._d.qvel
        self._M = np.zeros((n, n))
        self._vec = np.zeros(n)
        self._rne = np.zeros(n)

    # ------------------------------------------------------------ internals
    def _check(self, field: str, x) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        if arr.shape != (self.n,):
            raise ValueError(f"{field}: expected shape ({self.n},), got {arr.shape}")
        return arr

    def _set_position(self, q: np.ndarray) -> None:
        """Position stage: kinematics, com positions, composite inertia (qM)."""
        m, d = self._m, self._d
        self._qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)

    # ------------------------------------------------------------ public API
    def inertia(self, q) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)``, shape (n, n), symmetric p.d."""
        self._set_position(self._check("q", q))
        mujoco.mj_fullM(self._m, self._d, self._M)
        return self._M.copy()

    def inertia_times(self, q, v) -> np.ndarray:
        """``M(q) v``, shape (n,) (e.g. the generalized momentum for ``v = qdot``)."""
        self._set_position(self._check("q", q))
        out = np.zeros(self.n)
        mujoco.mj_mulM(self._m, self._d, out, self._check("v", v))
        return out

    def _velocity_terms(self, qdot: np.ndarray) -> np.ndarray:
        """``C qdot + g`` at the position already set (RNE with qacc = 0)."""
        self._qvel[:] = qdot
        mujoco.mj_comVel(self._m, self._d)
        mujoco.mj_rne(self._m, self._d, 0, self._rne)
        return self._rne.copy()

    def gravity(self, q) -> np.ndarray:
        """``g(q)``, shape (n,) (zero for the shipped horizontal-plane robots)."""
        self._set_position(self._check("q", q))
        return self._velocity_terms(np.zeros(self.n))

    def coriolis_times_qdot(self, q, qdot) -> np.ndarray:
        """``C(q, qdot) qdot`` (Coriolis and centrifugal), shape (n,)."""
        q = self._check("q", q)
        qdot = self._check("qdot", qdot)
        self._set_position(q)
        return self._velocity_terms(qdot) - self._velocity_terms(np.zeros(self.n))

    def bias(self, q, qdot) -> np.ndarray:
        """``C(q, qdot) qdot + g(q) + B qdot``, shape (n,): ``M qddot + bias = tau``.

        ``B`` is this model's friction (zero unless given at construction).
        """
        q = self._check("q", q)
        qdot = self._check("qdot", qdot)
        self._set_position(q)
        return self._velocity_terms(qdot) + self.friction * qdot

    def mdot_times_qdot(self, q, qdot) -> np.ndarray:
        """``Mdot(q, qdot) qdot = (sum_k dM/dq_k qdot_k) qdot``, shape (n,).

        4th-order central difference of ``M(q + s v) qdot`` along
        ``v = qdot / |qdot|`` with step :data:`FD_STEP` (see the module doc).
        """
        q = self._check("q", q)
        qdot = self._check("qdot", qdot)
        speed = float(np.linalg.norm(qdot))
        out = np.zeros(self.n)
        if speed == 0.0:
            return out
        v = qdot / speed
        h = FD_STEP
        tmp = self._vec
        for k, c in _STENCIL:
            self._set_position(q + (k * h) * v)
            mujoco.mj_mulM(self._m, self._d, tmp, qdot)
            out += c * tmp
        out *= speed / h
        return out

    def coriolis_transpose_times_qdot(self, q, qdot) -> np.ndarray:
        """``C(q, qdot)^T qdot = Mdot qdot - C qdot``, shape (n,).

        ``C`` is the Christoffel factorisation (``Mdot - 2C`` skew-symmetric,
        ``Mdot = C + C^T``), so this equals ``dT/dq`` with ``T = qdot^T M qdot/2``.
        """
        q = self._check("q", q)
        qdot = self._check("qdot", qdot)
        return self.mdot_times_qdot(q, qdot) - self.coriolis_times_qdot(q, qdot)

    def momentum_terms(self, q, qdot):
        """Everything the momentum observer needs at one sample, in one pass.

        Returns
        -------
        M : ndarray, shape (n, n)
            ``M(q)``.
        c : ndarray, shape (n,)
            ``C(q, qdot) qdot`` (no gravity, no friction).
        g : ndarray, shape (n,)
            ``g(q)``.
        ct_qdot : ndarray, shape (n,)
            ``C(q, qdot)^T qdot``.
        """
        q = self._check("q", q)
        qdot = self._check("qdot", qdot)
        self._set_position(q)
        mujoco.mj_fullM(self._m, self._d, self._M)
        M = self._M.copy()
        cg = self._velocity_terms(qdot)
        g = self._velocity_terms(np.zeros(self.n))
        c = cg - g
        ct = self.mdot_times_qdot(q, qdot) - c
        return M, c, g, ct

    def acceleration(self, q, qdot, tau) -> np.ndarray:
        """Forward dynamics ``qddot = M^-1 (tau - bias)``, shape (n,)."""
        rhs = self._check("tau", tau) - self.bias(q, qdot)
        return np.linalg.solve(self.inertia(q), rhs)

    def kinetic_energy(self, q, qdot) -> float:
        """``qdot^T M(q) qdot / 2`` (J)."""
        qdot = self._check("qdot", qdot)
        return 0.5 * float(qdot @ self.inertia_times(q, qdot))
