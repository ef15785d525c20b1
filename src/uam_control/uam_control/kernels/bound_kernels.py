"""Kernels of the healthy residual's bounds (see :mod:`uam_control.faults.residual_bounds`).

The models' ``momentum_terms`` stay Python; these kernels do the per-sample arithmetic
around them: whether the state moved enough for the state-dependent parts to be
evaluated again, each parameter's share of ``M`` and ``C qdot + g``, the model-error bound
for a command (a solve with ``M`` and a sum over the parameters) and the noise std.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.kernels.jit import kernel, mat, stack, vec

__all__ = ["moved", "part_difference", "model_error_bound", "noise_row", "noise_std"]


@kernel(lambda: [(vec(), vec(), vec(), vec(), 1.0, 1.0)])
def moved(q, qdot, at_q, at_qdot, move_q, move_qdot):
    """Whether the state moved from ``(at_q, at_qdot)`` by more than the refresh steps.

    ``max|q - at_q| > move_q`` or ``max|qdot - at_qdot| > move_qdot (1 + max|at_qdot|)``,
    with the maxima propagating NaN as ``np.max`` does (a NaN never counts as moved).

    Parameters
    ----------
    q, qdot, at_q, at_qdot : ndarray, shape (n,)
        Now and at the last evaluation (m or rad, m/s or rad/s).
    move_q : float
        m or rad.
    move_qdot : float
        Share of the speed (plus 1 m/s or rad/s).

    Returns
    -------
    bool
    """
    n = q.shape[0]
    dq = dv = scale = 0.0
    for i in range(n):
        d = abs(q[i] - at_q[i])
        if d > dq or d != d or i == 0:      # a NaN stays (nothing compares greater)
            dq = d
        d = abs(qdot[i] - at_qdot[i])
        if d > dv or d != d or i == 0:
            dv = d
        d = abs(at_qdot[i])
        if d > scale or d != d or i == 0:
            scale = d
    return dq > move_q or dv > move_qdot * (1.0 + scale)


@kernel(lambda: [(mat(), vec(), vec(), mat(), vec(), 0, stack(), mat())])
def part_difference(Mp, cp, gp, M, bias, k, dM, dc):
    """Store parameter ``k``'s share: ``dM[k] = Mp - M``, ``dc[k] = cp + gp - bias``.

    Parameters
    ----------
    Mp, cp, gp : ndarray, shapes (n, n), (n,), (n,)
        ``M``, ``C qdot`` and ``g`` of the model with that parameter doubled.
    M, bias : ndarray, shapes (n, n), (n,)
        The model's ``M`` and ``C qdot + g``.
    k : int
        Index of the parameter.
    dM, dc : ndarray, shapes (m, n, n), (m, n)
        Written in row ``k``.
    """
    n = M.shape[0]
    for i in range(n):
        for j in range(n):
            dM[k, i, j] = Mp[i, j] - M[i, j]
        dc[k, i] = cp[i] + gp[i] - bias[i]


def _no_examples():
    return ()


@kernel(_no_examples)
def _solve_into(M, f, work, x):
    """``x = M^-1 f`` by Gaussian elimination with partial pivoting in ``work[:n]`` (a
    copy of ``M``; ``f`` is overwritten too)."""
    n = M.shape[0]
    for i in range(n):
        for j in range(n):
            work[i, j] = M[i, j]
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(work[i, k]) > abs(work[p, k]):
                p = i
        if p != k:
            for j in range(n):
                work[k, j], work[p, j] = work[p, j], work[k, j]
            f[k], f[p] = f[p], f[k]
        for i in range(k + 1, n):
            r = work[i, k] / work[k, k]
            for j in range(k + 1, n):
                work[i, j] -= r * work[k, j]
            f[i] -= r * f[k]
    for i in range(n - 1, -1, -1):
        s = f[i]
        for j in range(i + 1, n):
            s -= work[i, j] * x[j]
        x[i] = s / work[i, i]


@kernel(lambda: [(mat(), vec(), vec(), vec(), vec(), vec(), stack(), mat(), vec(), True,
                  vec(), mat(4, 2))])
def model_error_bound(M, tau, bias, qdot, friction_uncertainty, uncertainty, dM, dc,
                      qdd_measured, measured, out, work):
    """Bound of the inverse-dynamics error for the command ``tau`` (written to ``out``).

    ``out = friction_uncertainty |qdot| + sum_k uncertainty_k |dM_k qdd + dc_k|`` at the
    acceleration ``qdd = M^-1 (tau - bias)`` the model predicts, or the larger of that and
    the same sum at ``qdd_measured``.

    Parameters
    ----------
    M : ndarray, shape (n, n)
        ``M(q)``.
    tau, bias, qdot : ndarray, shape (n,)
        The effort held (N or N m), ``C qdot + g`` (N or N m), the velocities.
    friction_uncertainty : ndarray, shape (n,)
        N s/m or N m s/rad.
    uncertainty : ndarray, shape (m,)
        Relative uncertainty of each of the ``m`` parameters (may be 0 of them).
    dM, dc : ndarray, shapes (m, n, n), (m, n)
        Each parameter's share of ``M`` and of ``C qdot + g``.
    qdd_measured : ndarray, shape (n,)
        Mean measured acceleration over the interval; used only with ``measured``.
    measured : bool
    out : ndarray, shape (n,)
        N or N m.
    work : ndarray, shape (n + 2, n)
        Scratch (overwritten): a tick allocates nothing.
    """
    n = M.shape[0]
    f = work[n]
    qdd = work[n + 1]
    for i in range(n):
        f[i] = tau[i] - bias[i]
    if n == 2:     # closed form: M is symmetric positive definite
        a, c, d = M[0, 0], M[0, 1], M[1, 1]
        det = a * d - c * c
        qdd[0] = (d * f[0] - c * f[1]) / det
        qdd[1] = (a * f[1] - c * f[0]) / det
    else:
        _solve_into(M, f, work, qdd)
    m = uncertainty.shape[0]
    for i in range(n):
        bound = friction_uncertainty[i] * abs(qdot[i])
        if m > 0:
            share = 0.0
            for k in range(m):
                s = dc[k, i]
                for j in range(n):
                    s += dM[k, i, j] * qdd[j]
                share += uncertainty[k] * abs(s)
            if measured:
                other = 0.0
                for k in range(m):
                    s = dc[k, i]
                    for j in range(n):
                        s += dM[k, i, j] * qdd_measured[j]
                    other += uncertainty[k] * abs(s)
                if other > share or other != other:    # np.maximum: a NaN wins
                    share = other
            bound = bound + share
        out[i] = bound


@kernel(lambda: [(mat(), mat(), vec(), 1.0, 0, mat())])
def noise_row(M_shifted, M, qdot, dq, j, rows):
    """Column ``j`` of the position-noise sensitivity: ``(dM/dq_j qdot)`` by a difference.

    ``rows[:, j] = (M_shifted - M) qdot / dq``, with ``M_shifted = M(q + dq e_j)``.

    Parameters
    ----------
    M_shifted, M : ndarray, shape (n, n)
    qdot : ndarray, shape (n,)
    dq : float
        The step, m or rad.
    j : int
    rows : ndarray, shape (n, n)
        Written in column ``j``.
    """
    n = M.shape[0]
    for i in range(n):
        s = 0.0
        for col in range(n):
            s += (M_shifted[i, col] - M[i, col]) * qdot[col]
        rows[i, j] = s / dq


@kernel(lambda: [(mat(), mat(), 1.0, 1.0, vec(), 1.0, vec())])
def noise_std(M, rows, velocity_noise, position_noise, gain, dt, out):
    """Std of the residual from white measurement noise (written to ``out``).

    ``s_p^2 = s_v^2 |M_i,:|^2 + s_q^2 |rows_i,:|^2`` (the second term only with
    ``position_noise > 0``), filtered by the residual: ``out = (1 - a) / dt
    sqrt(2 / (1 + a)) s_p``, ``a = exp(-K dt)``.

    Parameters
    ----------
    M : ndarray, shape (n, n)
        ``M(q)``.
    rows : ndarray, shape (n, n)
        ``dM/dq_j qdot`` in column ``j`` (:func:`noise_row`); read only with position noise.
    velocity_noise, position_noise : float
        Stds, m/s or rad/s and m or rad.
    gain : ndarray, shape (n,)
        Residual gains K, 1/s.
    dt : float
        Sampling period, s.
    out : ndarray, shape (n,)
        N or N m.
    """
    n = M.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += M[i, j] * M[i, j]
        var = velocity_noise ** 2 * s
        if position_noise > 0.0:
            s = 0.0
            for j in range(n):
                s += rows[i, j] * rows[i, j]
            var = var + position_noise ** 2 * s
        a = math.exp(-gain[i] * dt)
        out[i] = (1.0 - a) / dt * math.sqrt(2.0 / (1.0 + a)) * math.sqrt(var)
