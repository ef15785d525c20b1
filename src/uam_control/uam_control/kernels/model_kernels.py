"""Kernels of the closed-form models' terms that compiled loops need (see
:mod:`uam_control.models`).

Each kernel is its model's method term for term, so the two agree to the bit. The XYRR
terms are written out here rather than taken from
:mod:`~uam_control.kernels.computed_torque_kernels`: numba's on-disk cache of a kernel is
keyed on its own file only, so a helper of another module could change under it.
"""

from __future__ import annotations

import math

from uam_control.kernels.jit import kernel, mat, vec

__all__ = ["pr_momentum_terms", "xyrr_momentum_terms", "momentum_terms", "PR", "XYRR"]

#: ``kind`` of :func:`momentum_terms` (the values of ``computed_torque_kernels``' kinds).
PR, XYRR = 1, 2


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


@kernel(lambda: [(vec(11), vec(4), vec(4), mat(4, 4), vec(4), vec(4), vec(4))])
def xyrr_momentum_terms(p, q, qdot, M, c, g, ct):
    """:meth:`XYRRModel.momentum_terms <uam_control.models.xyrr_model.XYRRModel.
    momentum_terms>`, term for term, into ``M`` (4, 4), ``c = C qdot`` (the bias less
    the friction, as the model forms it), ``g`` (zeros: no gravity) and ``ct = C^T qdot``
    (4,).

    ``p`` is :func:`~uam_control.kernels.computed_torque_kernels.xyrr_parameters` of the
    model, ``(h3, h4, l3, J3, J4, M_x, M_y, b_x, b_y, b_3, b_4)``; ``q``, ``qdot`` shape
    (4,), ``(x, y, q3, q4)`` with q4 relative (m, rad; m/s, rad/s).
    """
    h3, h4, l3, J3, J4 = p[0], p[1], p[2], p[3], p[4]
    q3 = q[2]
    th4 = q3 + q[3]
    s3, c3, s4, c4 = math.sin(q3), math.cos(q3), math.sin(th4), math.cos(th4)
    # XYRRModel.inertia
    bx3, by3 = -h3 * s3, h3 * c3
    bx4, by4 = -h4 * s4, h4 * c4
    b34 = h4 * l3 * math.cos(q[3])
    M[0, 0], M[0, 1], M[0, 2], M[0, 3] = p[5], 0.0, bx3 + bx4, bx4
    M[1, 0], M[1, 1], M[1, 2], M[1, 3] = 0.0, p[6], by3 + by4, by4
    M[2, 0], M[2, 1], M[2, 2], M[2, 3] = bx3 + bx4, by3 + by4, J3 + 2.0 * b34 + J4, b34 + J4
    M[3, 0], M[3, 1], M[3, 2], M[3, 3] = bx4, by4, b34 + J4, J4
    # XYRRModel.bias less the friction
    xd, yd, w3 = qdot[0], qdot[1], qdot[2]
    w4 = w3 + qdot[3]
    s34 = -math.sin(q[3])
    cx = -h3 * c3 * w3 * w3 - h4 * c4 * w4 * w4
    cy = -h3 * s3 * w3 * w3 - h4 * s4 * w4 * w4
    c3a = h4 * l3 * s34 * w4 * w4
    c4a = -h4 * l3 * s34 * w3 * w3
    c[0] = (cx + p[7] * xd) - p[7] * xd
    c[1] = (cy + p[8] * yd) - p[8] * yd
    c[2] = (c3a + c4a + p[9] * w3) - p[9] * w3
    c[3] = (c4a + p[10] * qdot[3]) - p[10] * qdot[3]
    # dT/dq
    ct[0] = 0.0
    ct[1] = 0.0
    ct[2] = -xd * (h3 * c3 * w3 + h4 * c4 * w4) - yd * (h3 * s3 * w3 + h4 * s4 * w4)
    ct[3] = -h4 * w4 * (xd * c4 + yd * s4) - h4 * l3 * math.sin(q[3]) * w3 * w4
    for i in range(4):
        g[i] = 0.0


@kernel(lambda: [(PR, vec(5), vec(), vec(), mat(), vec(), vec(), vec())])
def momentum_terms(kind, p, q, qdot, M, c, g, ct):
    """:func:`pr_momentum_terms` (``kind`` :data:`PR`) or :func:`xyrr_momentum_terms`
    (:data:`XYRR`) of the model whose parameters are ``p``."""
    if kind == XYRR:
        xyrr_momentum_terms(p, q, qdot, M, c, g, ct)
    else:
        pr_momentum_terms(p, q, qdot, M, c, g, ct)
