"""Kernels of the closed-form models' terms that compiled loops need (see
:mod:`uam_control.models`)."""

from __future__ import annotations

import math

from uam_control.kernels.jit import kernel, mat, vec

__all__ = ["pr_momentum_terms"]


@kernel(lambda: [(vec(5), vec(), vec(), mat(), vec(), vec(), vec())])
def pr_momentum_terms(p, q, qdot, M, c, g, ct):
    """:meth:`PRModel.momentum_terms <uam_control.models.pr_model.PRModel.momentum_terms>`,
    term for term, into ``M`` (2, 2), ``c = C qdot``, ``g``, ``ct = C^T qdot`` (2,).

    ``p`` is :func:`~uam_control.kernels.computed_torque_kernels.pr_parameters` of the
    model, ``(M11, m2 d2, J2, b1, b2)``; ``q``, ``qdot`` shape (2,) (m, rad; m/s, rad/s).
    """
    h2 = p[1]
    q2, v1, v2 = q[1], qdot[0], qdot[1]
    s2, c2 = math.sin(q2), math.cos(q2)
    m12 = -h2 * s2
    M[0, 0] = p[0]
    M[0, 1] = m12
    M[1, 0] = m12
    M[1, 1] = p[2]
    c[0] = -h2 * c2 * v2 * v2
    c[1] = 0.0
    g[0] = 0.0
    g[1] = 0.0
    ct[0] = 0.0
    ct[1] = -h2 * c2 * v1 * v2
