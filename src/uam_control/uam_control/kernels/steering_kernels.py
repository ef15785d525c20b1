"""Compiled kernels of the iterative steering tick of the P_a R_u robot (paper Sect. VII-A).

Two kernels, the numeric part of :meth:`~uam_control.laws.steering.iterative_steering.
IterativeSteering.update` once the phase machine has chosen what to do:

:func:`command_tick`
    The command (20) in force (a contraction iteration with its merged q1 correction, or
    a transition pulse) at one tick: what :meth:`~uam_control.laws.steering.command.
    ActiveCommand.evaluate` computes, from the command's parameters packed by
    :func:`command_parameters`.
:func:`steering_effort`
    The PFL (4) of the controller's :class:`~uam_control.models.pr_model.PRModel` at
    mid-tick, the clip to the force bound and the velocity filters' prediction for the
    next tick, written into the law's output vector.

Both do the reference's floating-point operations in the reference's order (the shape
polynomials by Horner's rule from the highest power, as the unrolled lambdas of
:mod:`uam_control.laws.steering.command` do), so the compiled and the Python tick agree
to the last bit on a machine whose libm serves both; the tests ask 1e-12.

The polynomial coefficients are literals of this module, not imported: numba freezes
globals into the compiled code and its on-disk cache is keyed on this file only, so a
coefficient changed elsewhere would silently keep the old one. The tests check that they
equal :mod:`~uam_control.laws.steering.steering_command`'s.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.kernels.jit import kernel, vec

__all__ = ["command_tick", "command_parameters", "steering_effort", "pfl_parameters",
           "COMMAND_SIZE", "P_COEF", "P1_COEF", "P2_COEF", "Q_COEF", "DQ_COEF",
           "H1_COEF", "H1D_COEF", "H2_COEF", "H2D_COEF"]

#: p(l) of eq. (20), its first and second integrals (ascending powers of l).
P_COEF = (0.0, 3.0, -30.0, 90.0, -105.0, 42.0)
P1_COEF = (0.0, 0.0, 1.5, -10.0, 22.5, -21.0, 7.0)
P2_COEF = (0.0, 0.0, 0.0, 0.5, -2.5, 4.5, -3.5, 1.0)
#: Q with Q'' = P2 p, Q(0) = Q'(0) = 0 (second-order passive deviation) and Q'.
Q_COEF = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.049999999999999996, -0.5357142857142857,
          2.3839285714285716, -5.875, 8.85, -8.386363636363637, 4.8977272727272725,
          -1.6153846153846154, 0.23076923076923078)
DQ_COEF = (0.0, 0.0, 0.0, 0.0, 0.0, 0.3, -3.75, 19.071428571428573, -52.875, 88.5, -92.25,
           58.77272727272727, -21.0, 3.230769230769231)
#: Quintic blends of the merged q1 correction (h1: 0 -> 1, h2: h2'(1) = 1) and slopes.
H1_COEF, H1D_COEF = (0.0, 0.0, 0.0, 10.0, -15.0, 6.0), (0.0, 0.0, 30.0, -60.0, 30.0)
H2_COEF, H2D_COEF = (0.0, 0.0, 0.0, -4.0, 7.0, -3.0), (0.0, 0.0, -12.0, 28.0, -15.0)

# Highest power first: Horner's rule in the order of command._polynomial.
_P, _P1, _P2, _Q, _DQ, _H1, _H1D, _H2, _H2D = (
    tuple(reversed(c)) for c in (P_COEF, P1_COEF, P2_COEF, Q_COEF, DQ_COEF, H1_COEF,
                                 H1D_COEF, H2_COEF, H2D_COEF))

_NAN = math.nan

#: Length of the vector of :func:`command_parameters`.
COMMAND_SIZE = 13


def _no_examples():
    return ()


@kernel(_no_examples)
def _horner(coef, x):
    """``sum coef[k] x^(n-1-k)`` for coefficients highest power first (a tuple)."""
    acc = coef[0]
    for k in range(1, len(coef)):
        acc = acc * x + coef[k]
    return acc


def command_parameters(t0, T, amp, q1k, v1k, q2k, wk, X, V, c1, c2, sk, steer) -> np.ndarray:
    """Pack a command (20) for :func:`command_tick`.

    Parameters
    ----------
    t0, T : float
        Start time and period (s).
    amp : float
        Signed amplitude A (m).
    q1k, v1k, q2k, wk : float
        Sampled state at the start (m, m/s, rad, rad/s).
    X, V : float
        Merged q1 correction: q1 moves by X (m), q1' by V / T (m/s).
    c1, c2, sk : float
        ``sin(q2k) A / k2``, ``sin(q2k) cos(q2k) A^2 / k2^2`` (rad) and ``sin(q2k) / k2``
        (1/m): the passive plan's coefficients.
    steer : bool
        A contraction iteration (True) or a transition pulse (False).

    Returns
    -------
    ndarray, shape (13,)
        In the order of the parameters (``steer`` as 1.0 or 0.0).
    """
    return np.array((t0, T, amp, q1k, v1k, q2k, wk, X, V, c1, c2, sk, 1.0 if steer else 0.0),
                    dtype=np.float64)


def _command_examples():
    return ((0.0, 0.0, vec(COMMAND_SIZE)),)


@kernel(_command_examples)
def command_tick(t, dt, c):
    """The command (20) in force at the tick at ``t`` (s) of period ``dt`` (s).

    Parameters
    ----------
    t, dt : float
        Tick time and period (s); ``dt = 0`` samples ``a(t)`` instead of averaging.
    c : ndarray, shape (13,)
        :func:`command_parameters`.

    Returns
    -------
    tuple of 5 float
        ``(a, r1, rv1, r2, rv2)``: acceleration of q1 (m/s^2; the mean of eq. (20) over
        ``[t, t + dt]`` when ``dt > 0``), planned ``(q1, q1')`` (m, m/s) and, for an
        iteration, the second-order passive plan ``(q2, q2')`` (rad, rad/s; NaN for a
        pulse). As :meth:`ActiveCommand.evaluate`, operation for operation.
    """
    t0, T, amp = c[0], c[1], c[2]
    tau = t - t0
    l = tau / T
    if l > 1.0:
        l = 1.0
    elif l < 0.0:
        l = 0.0
    l1 = l
    if dt > 0.0:
        l1 = (tau + dt) / T
        if l1 > 1.0:
            l1 = 1.0
        p1 = _horner(_P1, l)
        a = amp / T * (_horner(_P1, l1) - p1) / dt
    else:
        p1 = _horner(_P1, l)
        a = amp / (T * T) * _horner(_P, l) if l < 1.0 else 0.0
    p2 = _horner(_P2, l)
    r1 = c[3] + c[4] * tau + amp * p2
    rv1 = c[4] + amp / T * p1
    if c[12] == 0.0:
        return a, r1, rv1, _NAN, _NAN
    X, V = c[7], c[8]
    xc = 0.0
    xv = 0.0
    if X != 0.0 or V != 0.0:
        xc = X * _horner(_H1, l) + V * _horner(_H2, l)
        xv = (X * _horner(_H1D, l) + V * _horner(_H2D, l)) / T
        if dt > 0.0:
            a += ((X * _horner(_H1D, l1) + V * _horner(_H2D, l1)) / T - xv) / dt
        elif l < 1.0:
            # math.pow: the reference's ``l ** 3`` is libm's pow, not repeated products.
            a += (X * (60.0 * l - 180.0 * l * l + 120.0 * math.pow(l, 3.0))
                  + V * (-24.0 * l + 84.0 * l * l - 60.0 * math.pow(l, 3.0))) / (T * T)
        r1 += xc
        rv1 += xv
    c1, c2, sk = c[9], c[10], c[11]
    r2 = c[5] + c[6] * tau + c1 * p2 + c2 * _horner(_Q, l) + sk * xc
    rv2 = c[6] + c1 / T * p1 + c2 / T * _horner(_DQ, l) + sk * xv
    return a, r1, rv1, r2, rv2


def pfl_parameters(model) -> np.ndarray:
    """``(M11, m2 d2, J2, b1, b2)`` of a :class:`PRModel`, shape (5,), for
    :func:`steering_effort` (kg, kg m, kg m^2, N s/m, N m s/rad)."""
    return np.array((model.M11, model.h2, model.J2, model.b1, model.b2), dtype=np.float64)


@kernel(_no_examples)
def _pfl_force(m, q2, q1dot, q2dot, a):
    """:meth:`PRModel.pfl_force` (N) with ``m`` = :func:`pfl_parameters`."""
    s, c = math.sin(q2), math.cos(q2)
    m12 = -m[1] * s
    return ((m[0] - m12 * m12 / m[2]) * a - m[1] * c * q2dot * q2dot
            + m[3] * q1dot - (m12 / m[2]) * m[4] * q2dot)


def _effort_examples():
    return ((vec(7), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, vec(5)),)


@kernel(_effort_examples)
def steering_effort(out, q2, v1, w, a, r1, r2, rv1, rv2, h, k2, passive_friction, limit,
                    model):
    """The tick's prism force and output vector.

    The force is eq. (4) at mid-tick (``h`` = half the period, 0: at the sample) along the
    reduced model, clipped to ``+-limit``.

    Parameters
    ----------
    out : ndarray, shape (7,)
        Written: ``(f, 0, a, r1, r2, rv1, rv2)`` (N, -, m/s^2, m, rad, m/s, rad/s), the
        law's output vector.
    q2, v1, w : float
        Measured (filtered) q2 (rad), q1' (m/s), q2' (rad/s).
    a : float
        Commanded q1'' (m/s^2).
    r1, r2, rv1, rv2 : float
        Reference positions and velocities of the tick (copied to ``out``).
    h : float
        Half the control period (s).
    k2 : float
        Centre of percussion the law plans with (m).
    passive_friction : float
        ``-b2/J2`` of the k2 estimate (1/s).
    limit : float
        Force bound (N).
    model : ndarray, shape (5,)
        :func:`pfl_parameters`.

    Returns
    -------
    tuple
        ``(f, w_accel, sin_mid, saturated)``: the clipped force (N), the predicted q2''
        held over the next tick (rad/s^2), ``sin(q2 + h q2')`` (for the k2 estimator) and
        whether the force was clipped.
    """
    if h > 0.0:
        f = _pfl_force(model, q2 + h * w, v1 + h * a, w + h * math.sin(q2) * a / k2, a)
    else:
        f = _pfl_force(model, q2, v1, w, a)
    sm = math.sin(q2 + h * w)
    w_accel = sm * a / k2 + passive_friction * w
    saturated = False
    if f > limit or f < -limit:
        f = limit if f > 0.0 else -limit
        saturated = True
    out[0] = f
    out[1] = 0.0
    out[2] = a
    out[3] = r1
    out[4] = r2
    out[5] = rv1
    out[6] = rv2
    return f, w_accel, sm, saturated
