"""Kernels of the generalized-momentum observer's sample (see
:mod:`uam_control.estimation.momentum_observer` for the method).

The model's ``momentum_terms`` stays Python (one per robot structure); these kernels do
the rest of a sample in one call each: the check that the inputs are finite (before the
model sees them) and the update of the momentum, the integral of ``C^T qdot - g - B
qdot`` and the residual.
"""

from __future__ import annotations

import math

from uam_control.kernels.jit import kernel, mat, vec

__all__ = ["first_nonfinite", "momentum_step"]


@kernel(lambda: [(vec(), vec(), vec())])
def first_nonfinite(a, b, c):
    """Which of three vectors holds a non-finite value (NaN or inf).

    Parameters
    ----------
    a, b, c : ndarray, shape (n,)
        float64, any lengths.

    Returns
    -------
    int
        0, 1 or 2: the first of them with a non-finite element; -1: all finite.
    """
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return 0
    for i in range(b.shape[0]):
        if not math.isfinite(b[i]):
            return 1
    for i in range(c.shape[0]):
        if not math.isfinite(c[i]):
            return 2
    return -1


@kernel(lambda: [(1.0, 1.0, True, mat(), vec(), vec(), vec(), vec(), vec(),
                  mat(), mat(), vec(), vec(), mat(3))])
def momentum_step(dt, dt_prev, quadratic, M, qdot, tau, c, g, ct, params, betas, momentum,
                  residual, out):
    """One sample of the momentum residual (writes ``betas`` and ``out``).

    Parameters
    ----------
    dt : float
        ``t_k - t_{k-1}``, s (> 0).
    dt_prev : float
        ``t_{k-1} - t_{k-2}``, s; used only with ``quadratic``.
    quadratic : bool
        Integrate ``beta = C^T qdot - g - B qdot`` with the quadratic through the last
        three samples (``betas[1]``, ``betas[0]``, now); False: trapezoidal rule.
    M : ndarray, shape (n, n)
        ``M(q_k)``.
    qdot, tau : ndarray, shape (n,)
        Velocities at ``t_k``; the effort held over the interval (N or N m).
    c, g, ct : ndarray, shape (n,)
        ``C qdot``, ``g``, ``C^T qdot`` at the sample (N or N m).
    params : ndarray, shape (2, n)
        Rows: the viscous friction the observer assumes (N s/m or N m s/rad) and the
        gains ``K`` (1/s).
    betas : ndarray, shape (2, n)
        ``beta`` at the last sample and at the one before; shifted in place (row 0 gets
        this sample's, row 1 the last one's).
    momentum, residual : ndarray, shape (n,)
        ``p_{k-1}`` and ``r_{k-1}`` (read only).
    out : ndarray, shape (3, n)
        Written: rows ``p_k = M qdot``, ``r_k`` and ``C qdot + g``.
    """
    n = qdot.shape[0]
    w0 = w1 = w2 = 0.0
    if quadratic:      # the exact weights of the quadratic for non-uniform sampling
        h1 = dt_prev
        w0 = -dt ** 3 / (6.0 * h1 * (h1 + dt))
        w2 = dt * (2.0 * dt + 3.0 * h1) / (6.0 * (h1 + dt))
        w1 = dt - w0 - w2
    for i in range(n):
        p = 0.0
        for j in range(n):
            p += M[i, j] * qdot[j]
        beta = ct[i] - g[i] - params[0, i] * qdot[i]
        if quadratic:
            integral = w0 * betas[1, i] + w1 * betas[0, i] + w2 * beta
        else:
            integral = 0.5 * dt * (betas[0, i] + beta)
        de = (p - momentum[i]) - dt * tau[i] - integral
        a = math.exp(-params[1, i] * dt)
        out[0, i] = p
        out[1, i] = a * residual[i] + (1.0 - a) * (de / dt)
        out[2, i] = c[i] + g[i]
        betas[1, i] = betas[0, i]
        betas[0, i] = beta
