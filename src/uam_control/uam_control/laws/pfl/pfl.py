"""Partial feedback linearization, paper eqs. (4)-(6), for any actuated/passive split (no rclpy).

For dynamics ``M(q) q'' + h(q, q') = G tau`` partitioned as in eq. (2) into actuated
joints ``a`` (rows/columns ``actuated_idx``) and passive joints ``u`` (``passive_idx``),
with ``h = c + e`` collecting the velocity, friction and potential terms, the static
feedback (eq. 4)

    tau_a = (M_aa - M_au M_uu^{-1} M_ua) a + h_a - M_au M_uu^{-1} h_u

gives ``q_a'' = a`` (eq. 5) and ``M_uu q_u'' = -M_ua a - h_u`` (eq. 6). The robots of this
stack are in the horizontal plane, so ``e = 0``; a model with gravity or elasticity simply
includes ``e`` in its bias ``h``. With no passive joints eq. (4) is computed torque.

:func:`pfl_effort` runs its numbers as :func:`uam_control.kernels.pfl_kernels.pfl_effort`
after the argument checks (``compiled=False``: the Python reference below).
"""

from __future__ import annotations

from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from uam_control.kernels import pfl_kernels
from uam_control.kernels.control_kernels import use_compiled

__all__ = ["RobotModel", "pfl_effort", "passive_acceleration", "pfl", "model_pfl"]


@runtime_checkable
class RobotModel(Protocol):
    """What the generic laws need from a model: ``M(q) q'' + h(q, q') = tau``.

    ``n`` is the number of joints; :meth:`bias` returns Coriolis/centrifugal, friction
    and potential terms together (shape (n,)), :meth:`inertia` the SPD matrix (n, n).
    """

    n: int

    def inertia(self, q) -> np.ndarray:
        ...

    def bias(self, q, qdot) -> np.ndarray:
        ...


def _split(M, h, actuated_idx, passive_idx, a):
    M = np.asarray(M, dtype=float)
    h = np.asarray(h, dtype=float).reshape(-1)
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"M must be a square matrix, got shape {M.shape}")
    n = M.shape[0]
    if h.shape != (n,):
        raise ValueError(f"h must have shape ({n},), got {h.shape}")
    ia = np.asarray(actuated_idx, dtype=int).reshape(-1)
    iu = np.asarray(passive_idx, dtype=int).reshape(-1)
    both = np.concatenate([ia, iu])
    if both.size != n or not np.array_equal(np.sort(both), np.arange(n)):
        raise ValueError(f"actuated_idx {ia.tolist()} and passive_idx {iu.tolist()} must "
                         f"partition the {n} joints")
    a = np.asarray(a, dtype=float).reshape(-1)
    if a.shape != (ia.size,):
        raise ValueError(f"a must have one entry per actuated joint ({ia.size}), got "
                         f"{a.shape}")
    return M, h, ia, iu, a


def _kernel_array(x: np.ndarray) -> np.ndarray:
    """``x`` as the kernel takes it: writable and C-contiguous (a copy only if needed)."""
    return x if x.flags.c_contiguous and x.flags.writeable else np.array(x, order="C")


def pfl_effort(M, h, actuated_idx: Sequence[int], passive_idx: Sequence[int], a, *,
               compiled: bool | None = None) -> np.ndarray:
    """Eq. (4): the effort that makes the actuated accelerations equal ``a``.

    Parameters
    ----------
    M : array_like, shape (n, n)
        Inertia matrix at the current state (symmetric positive definite).
    h : array_like, shape (n,)
        Bias ``c(q, q') + e(q)`` (velocity, friction and potential terms) at the state.
    actuated_idx, passive_idx : sequence of int
        A partition of ``range(n)``.
    a : array_like, shape (m,)
        Desired accelerations of the actuated joints, in the order of ``actuated_idx``.
    compiled : bool, optional
        The kernel (True) or the Python reference (False); None:
        :data:`uam_control.kernels.control_kernels.COMPILED`.

    Returns
    -------
    ndarray, shape (n,)
        Efforts, zero on the passive joints.
    """
    M, h, ia, iu, a = _split(M, h, actuated_idx, passive_idx, a)
    # (no actuated or no passive joint: the reference's one product, no kernel needed)
    if use_compiled(compiled) and ia.size and iu.size:
        tau = np.empty(M.shape[0])
        try:
            pfl_kernels.pfl_effort(_kernel_array(M), _kernel_array(h), _kernel_array(ia),
                                   _kernel_array(iu), _kernel_array(a), tau)
            return tau
        except np.linalg.LinAlgError:
            pass    # M_uu singular: the reference raises numpy's own error
    tau = np.zeros(M.shape[0])
    Maa = M[np.ix_(ia, ia)]
    if iu.size == 0:
        tau[ia] = Maa @ a + h[ia]
        return tau
    Mau = M[np.ix_(ia, iu)]
    Muu = M[np.ix_(iu, iu)]
    # X = M_uu^{-1} M_ua, y = M_uu^{-1} h_u, without forming the inverse.
    X = np.linalg.solve(Muu, Mau.T)
    y = np.linalg.solve(Muu, h[iu])
    tau[ia] = (Maa - Mau @ X) @ a + h[ia] - Mau @ y
    return tau


def passive_acceleration(M, h, actuated_idx: Sequence[int], passive_idx: Sequence[int],
                         a) -> np.ndarray:
    """Eq. (6): ``q_u'' = -M_uu^{-1} (M_ua a + h_u)`` under the PFL, shape (n - m,)."""
    M, h, ia, iu, a = _split(M, h, actuated_idx, passive_idx, a)
    if iu.size == 0:
        return np.zeros(0)
    Mua = M[np.ix_(iu, ia)]
    Muu = M[np.ix_(iu, iu)]
    return -np.linalg.solve(Muu, Mua @ a + h[iu])


def pfl(M, h, actuated_idx, passive_idx, a):
    """Both at once: ``(tau (n,), q_u'' (n - m,))``."""
    return (pfl_effort(M, h, actuated_idx, passive_idx, a),
            passive_acceleration(M, h, actuated_idx, passive_idx, a))


def model_pfl(model: RobotModel, q, qdot, a, actuated_idx, passive_idx):
    """:func:`pfl` with ``M`` and ``h`` taken from a :class:`RobotModel` at ``(q, qdot)``."""
    return pfl(model.inertia(q), model.bias(q, qdot), actuated_idx, passive_idx, a)
