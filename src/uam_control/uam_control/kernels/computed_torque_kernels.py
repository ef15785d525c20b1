"""Compiled kernel of the computed-torque tick (fully actuated robots).

:func:`computed_torque` is the numeric part of :meth:`~uam_control.laws.computed_torque.
computed_torque.ComputedTorque.update`: the reference (a set point, the rest-to-rest
quintic of :mod:`~uam_control.laws.computed_torque.rest_to_rest_quintic`, or any
trajectory evaluated by the caller), the PD acceleration with hinge errors wrapped to
(-pi, pi], ``tau = M(q) qdd + h(q, qdot)``, the clip to the effort limits and the goal
test. ``M`` and ``h`` are the closed forms of :class:`~uam_control.models.pr_model.PRModel`
(``kind`` 1) or :class:`~uam_control.models.xyrr_model.XYRRModel` (``kind`` 2), term for
term, or are passed in by the caller from any other model (``kind`` 0).

``M @ qdd`` is BLAS's dgemv through ``np.dot``, as in the reference, and the quintic uses
libm's pow as the reference's ``**`` does, so the two agree to the bit where numba's BLAS
(scipy's OpenBLAS) and numpy's compute alike.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.kernels.jit import kernel, mat, vec

__all__ = ["computed_torque", "pr_parameters", "xyrr_parameters", "GENERIC",
           "PR", "XYRR"]

#: ``kind`` of :func:`computed_torque`: M and h given, PRModel, XYRRModel.
GENERIC, PR, XYRR = 0, 1, 2

_TWO_PI = 2.0 * math.pi


def pr_parameters(model) -> np.ndarray:
    """``(M11, m2 d2, J2, b1, b2)`` of a :class:`PRModel` (kg, kg m, kg m^2, N s/m,
    N m s/rad), shape (5,)."""
    return np.array((model.M11, model.h2, model.J2, model.b1, model.b2), dtype=np.float64)


def xyrr_parameters(model) -> np.ndarray:
    """``(h3, h4, l3, J3, J4, M_x, M_y, b_x, b_y, b_3, b_4)`` of an :class:`XYRRModel`
    (kg m, kg m, m, kg m^2, kg m^2, kg, kg, friction), shape (11,)."""
    b = model.friction
    return np.array((model.h3, model.h4, model.l3, model.J3, model.J4, model.M_x, model.M_y,
                     b[0], b[1], b[2], b[3]), dtype=np.float64)


def _no_examples():
    return ()


@kernel(_no_examples)
def _pr_dynamics(p, q, qdot, M, h):
    """:meth:`PRModel.inertia` into ``M`` (2, 2) and :meth:`PRModel.bias` into ``h`` (2,)."""
    m12 = -p[1] * math.sin(q[1])
    M[0, 0], M[0, 1], M[1, 0], M[1, 1] = p[0], m12, m12, p[2]
    w = qdot[1]
    h[0] = -p[1] * math.cos(q[1]) * w * w + p[3] * qdot[0]
    h[1] = p[4] * w


@kernel(_no_examples)
def _xyrr_dynamics(p, q, qdot, M, h):
    """:meth:`XYRRModel.inertia` into ``M`` (4, 4) and :meth:`XYRRModel.bias` into ``h``
    (4,), joint coordinates."""
    h3, h4, l3, J3, J4 = p[0], p[1], p[2], p[3], p[4]
    q3 = q[2]
    th4 = q3 + q[3]
    s3, c3, s4, c4 = math.sin(q3), math.cos(q3), math.sin(th4), math.cos(th4)
    c34 = math.cos(q[3])
    bx3, by3 = -h3 * s3, h3 * c3
    bx4, by4 = -h4 * s4, h4 * c4
    b34 = h4 * l3 * c34
    M[0, 0], M[0, 1], M[0, 2], M[0, 3] = p[5], 0.0, bx3 + bx4, bx4
    M[1, 0], M[1, 1], M[1, 2], M[1, 3] = 0.0, p[6], by3 + by4, by4
    M[2, 0], M[2, 1], M[2, 2], M[2, 3] = bx3 + bx4, by3 + by4, J3 + 2.0 * b34 + J4, b34 + J4
    M[3, 0], M[3, 1], M[3, 2], M[3, 3] = bx4, by4, b34 + J4, J4
    w3 = qdot[2]
    w4 = w3 + qdot[3]
    s34 = -math.sin(q[3])
    cx = -h3 * c3 * w3 * w3 - h4 * c4 * w4 * w4
    cy = -h3 * s3 * w3 * w3 - h4 * s4 * w4 * w4
    c3a = h4 * l3 * s34 * w4 * w4
    c4a = -h4 * l3 * s34 * w3 * w3
    h[0] = cx + p[7] * qdot[0]
    h[1] = cy + p[8] * qdot[1]
    h[2] = c3a + c4a + p[9] * w3
    h[3] = c4a + p[10] * qdot[3]


def _examples():
    # Array types do not depend on the shapes, nor ``kind``, ``quintic`` on their values:
    # one signature serves every robot and reference.
    return ((np.zeros((4, 2)), vec(), vec(), np.zeros((3, 2)), 0.0, 0.0, 1.0, False,
             np.zeros((4, 2)), 1e-3, 1e-3, PR, vec(5), mat(), vec()),)


@kernel(_examples)
def computed_torque(out, q, qdot, ref, t, start_time, duration, quintic, gains, tolerance,
                    velocity_tolerance, kind, params, M, h):
    """The numeric part of one computed-torque tick.

    Parameters
    ----------
    out : ndarray, shape (4, n)
        Written, rows: the effort ``tau`` (N or N m, clipped), the acceleration ``qdd``
        (m/s^2 or rad/s^2), the reference position and velocity.
    q, qdot : ndarray, shape (n,)
        Measured state (m or rad, m/s or rad/s).
    ref : ndarray, shape (3, n)
        ``quintic``: rows ``q_start``, ``q_goal - q_start`` (third unused); else rows
        ``q_ref``, ``qd_ref``, ``qdd_ref``.
    t, start_time, duration : float
        Tick time, the quintic's start and duration (s); only with ``quintic``.
    quintic : bool
        The reference is the rest-to-rest quintic of ``ref``.
    gains : ndarray, shape (4, n)
        Rows ``kp`` (1/s^2), ``kd`` (1/s), effort limits (> 0) and 1.0 on the joints whose
        error is wrapped to (-pi, pi] (else 0.0).
    tolerance, velocity_tolerance : float
        The goal test's bounds.
    kind : int
        :data:`GENERIC` (``M``, ``h`` given), :data:`PR` or :data:`XYRR` (computed here
        from ``params`` into ``M``, ``h``).
    params : ndarray
        :func:`pr_parameters` or :func:`xyrr_parameters` (unused for GENERIC).
    M : ndarray, shape (n, n)
    h : ndarray, shape (n,)
        Inertia and bias at the state: read (GENERIC) or written.

    Returns
    -------
    tuple of bool
        ``(valid, saturated, done)``: ``q`` and ``qdot`` are finite (if not, nothing is
        written: the caller answers the invalid state); some effort was clipped; every
        ``|e| < tolerance`` and ``|qdot| < velocity_tolerance``.
    """
    n = q.shape[0]
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qdot[i])):
            return False, False, False
    s = ds = dds = 0.0
    if quintic:
        x = (t - start_time) / duration
        if 0.0 > x:     # min(max(x, 0), 1) as Python's builtins order it
            x = 0.0
        if 1.0 < x:
            x = 1.0
        s = math.pow(x, 3.0) * (10.0 - 15.0 * x + 6.0 * x * x)
        # The exponent 2 hidden from LLVM (0 * x = 0 for x in [0, 1]; NaN stays NaN): it
        # rewrites pow(y, 2.0) as y * y, which differs from libm's pow by an ulp at times,
        # and the reference's ``** 2`` is libm's pow.
        ds = 30.0 * x * x * math.pow(1.0 - x, 2.0 + 0.0 * x) / duration
        dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (duration * duration)
    if kind == PR:
        _pr_dynamics(params, q, qdot, M, h)
    elif kind == XYRR:
        _xyrr_dynamics(params, q, qdot, M, h)
    done = True
    for i in range(n):
        if quintic:
            q_ref, qd_ref, qdd_ref = ref[0, i] + s * ref[1, i], ds * ref[1, i], dds * ref[1, i]
        else:
            q_ref, qd_ref, qdd_ref = ref[0, i], ref[1, i], ref[2, i]
        e = q_ref - q[i]
        if gains[3, i] != 0.0:
            e = (e + math.pi) % _TWO_PI - math.pi
        out[1, i] = qdd_ref + gains[1, i] * (qd_ref - qdot[i]) + gains[0, i] * e
        out[2, i] = q_ref
        out[3, i] = qd_ref
        if not (abs(e) < tolerance and abs(qdot[i]) < velocity_tolerance):
            done = False
    saturated = False
    # M qdd into the effort row: dgemv, as the reference's M @ qdd (a loop rounds
    # otherwise), with no array allocated
    np.dot(M, out[1], out[0])
    for i in range(n):
        tau = out[0, i] + h[i]
        if abs(tau) > gains[2, i]:
            saturated = True
        out[0, i] = tau
    if saturated:
        for i in range(n):
            lim = gains[2, i]
            if out[0, i] > lim:
                out[0, i] = lim
            elif out[0, i] < -lim:
                out[0, i] = -lim
    return True, saturated, done
