"""Kernel of the model calibration's least squares (see
:mod:`uam_control.estimation.model_calibration` for the method).

:func:`normal_solve` is :meth:`ModelCalibration._solve
<uam_control.estimation.model_calibration.ModelCalibration._solve>`'s numeric part: the
normal equations of some of the unknowns, their condition, solution and standard errors.
The estimate is asked for at every window's end (the controller checks whether it
changed), where numpy's call overhead on these 3x3 to 6x6 matrices was most of the cost.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.kernels.jit import kernel, mat, vec

__all__ = ["normal_solve", "MAX_CONDITION"]

#: Normal equations worse conditioned than this (2-norm) are not solved.
MAX_CONDITION = 1e12


@kernel(lambda: [(mat(4, 4), vec(4), 1.0, 1, np.zeros(3, dtype=np.int64), vec(3), vec(3))])
def normal_solve(N, r, yy, n, columns, theta, std):
    """Least squares over ``columns`` of the normal equations ``N x = r`` (the other
    unknowns held at 0).

    Parameters
    ----------
    N : ndarray, shape (k, k)
        ``A^T A`` of the rows counted.
    r : ndarray, shape (k,)
        ``A^T y``.
    yy : float
        ``y^T y``.
    n : int
        Number of rows counted.
    columns : ndarray of int64, shape (c,)
        The unknowns solved for.
    theta, std : ndarray, shape (c,)
        Written: their values and standard errors (``sqrt(diag(Ns^-1) rss / max(n - c,
        1))``).

    Returns
    -------
    bool
        False if the sub-matrix is not finite, worse conditioned than
        :data:`MAX_CONDITION`, or the results are not finite (``theta``, ``std`` then
        unspecified).
    """
    c = columns.shape[0]
    Ns = np.empty((c, c))
    rs = np.empty(c)
    for a in range(c):
        rs[a] = r[columns[a]]
        for b in range(c):
            x = N[columns[a], columns[b]]
            if not math.isfinite(x):
                return False
            Ns[a, b] = x
    if np.linalg.cond(Ns) > MAX_CONDITION:
        return False
    x = np.linalg.solve(Ns, rs)
    quad = 0.0
    for a in range(c):
        s = 0.0
        for b in range(c):
            s += Ns[a, b] * x[b]
        quad += x[a] * s
    cross = 0.0
    for a in range(c):
        cross += x[a] * rs[a]
    rss = max(yy - 2.0 * cross + quad, 0.0)
    sigma2 = rss / max(n - c, 1)
    inverse = np.linalg.inv(Ns)
    for a in range(c):
        theta[a] = x[a]
        std[a] = math.sqrt(max(inverse[a, a] * sigma2, 0.0))
        if not (math.isfinite(theta[a]) and math.isfinite(std[a])):
            return False
    return True
