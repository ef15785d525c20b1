"""Compiled kernel of the partial feedback linearization, paper eq. (4), for any split.

:func:`pfl_effort` is :func:`uam_control.laws.pfl.pfl.pfl_effort` past its argument
checks: ``tau_a = (M_aa - M_au M_uu^{-1} M_ua) a + h_a - M_au M_uu^{-1} h_u``, zero on the
passive joints, with the reference's operations: ``np.linalg.solve`` (LAPACK's dgesv) and
``np.dot`` (BLAS), which numba takes from scipy's OpenBLAS where numpy has its own, so the
two agree to the bit where those compute alike (the tests ask 1e-12).

The closed forms of the PR and XYRR robots' eq. (4) live with the kernels of the laws
that use them (:mod:`.steering_kernels`, :mod:`.dfl_kernels`): numba's cache of a kernel
is keyed on its own file only.
"""

from __future__ import annotations

import numpy as np

from uam_control.kernels.jit import kernel, mat, vec

__all__ = ["pfl_effort"]


def _examples():
    index = np.zeros(1, dtype=np.int64)
    return ((mat(), vec(), index, index, vec(1), vec()),)


@kernel(_examples)
def pfl_effort(M, h, actuated_idx, passive_idx, a, tau):
    """Eq. (4): the effort that makes the actuated accelerations equal ``a``.

    Parameters
    ----------
    M : ndarray, shape (n, n)
        Inertia matrix at the state (SPD).
    h : ndarray, shape (n,)
        Bias (velocity, friction, potential terms).
    actuated_idx, passive_idx : ndarray of int64, shapes (m,), (n - m,)
        A partition of ``range(n)`` (not checked here).
    a : ndarray, shape (m,)
        Actuated accelerations, in the order of ``actuated_idx``.
    tau : ndarray, shape (n,)
        Written: the efforts, zero on the passive joints.

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``M_uu`` is singular (the caller runs the reference, which raises its own).
    """
    n, m, u = M.shape[0], actuated_idx.shape[0], passive_idx.shape[0]
    for i in range(n):
        tau[i] = 0.0
    Maa = np.empty((m, m))
    ha = np.empty(m)
    for i in range(m):
        ha[i] = h[actuated_idx[i]]
        for j in range(m):
            Maa[i, j] = M[actuated_idx[i], actuated_idx[j]]
    if u == 0:
        r = np.dot(Maa, a)
        for i in range(m):
            tau[actuated_idx[i]] = r[i] + ha[i]
        return
    Mau = np.empty((m, u))
    MauT = np.empty((u, m))
    for i in range(m):
        for j in range(u):
            Mau[i, j] = M[actuated_idx[i], passive_idx[j]]
            MauT[j, i] = Mau[i, j]
    Muu = np.empty((u, u))
    hu = np.empty(u)
    for i in range(u):
        hu[i] = h[passive_idx[i]]
        for j in range(u):
            Muu[i, j] = M[passive_idx[i], passive_idx[j]]
    # X = M_uu^{-1} M_ua, y = M_uu^{-1} h_u, without forming the inverse (as the reference).
    X = np.linalg.solve(Muu, MauT)
    y = np.linalg.solve(Muu, hu)
    if m == 1:
        # numpy's matmul takes a (1, u) @ (u, 1) or (1, u) @ (u,) product as a dot (BLAS
        # ddot, which sums in another order than dgemm / dgemv): do the same.
        row = Mau[0].copy()
        col = X[:, 0].copy()
        tau[actuated_idx[0]] = ((Maa[0, 0] - np.dot(row, col)) * a[0] + ha[0]
                                - np.dot(row, y))
        return
    r = np.dot(Maa - np.dot(Mau, X), a)
    c = np.dot(Mau, y)
    for i in range(m):
        tau[actuated_idx[i]] = r[i] + ha[i] - c[i]
