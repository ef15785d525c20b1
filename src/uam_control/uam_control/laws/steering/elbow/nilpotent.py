"""Nilpotent approximation of the PFL-reduced R_a R_u arm at its goal (no rclpy).

Derivation (the long form, with the checks, is ``docs/elbow_steering.md``)
---------------------------------------------------------------------------
Reduced dynamics (:mod:`.reduced`), error state ``x = (q1 - q1d, q1', q2 - q2d, q2')``:

    x' = f(x) + g(x) a,   f = (x2, 0, x4, -k sin(q2d + x3) x2^2),
                          g = (0, 1, 0, gamma(q2d + x3)),   gamma(q) = -(1 + k cos q).

Write ``s = sin q2d``, ``c = cos q2d``, ``gamma0 = gamma(q2d)`` and
``kappa = k^2 s c = (k^2 / 2) sin 2 q2d``. At the goal ``x = 0`` (an equilibrium,
``f(0) = 0``):

    g(0) = e2 + gamma0 e4,            [f, g](0) = -(e1 + gamma0 e3),
    ad_f^2 g(0) = 0,                  [g, [f, g]](0) = -2 kappa e4,
    [f, [g, [f, g]]](0) = 2 kappa e3.

The linearization has rank 2 (only ``g`` and ``[f, g]``): it loses the passive joint
entirely. The four brackets span R^4 iff ``sin 2 q2d != 0``; the one that brings ``e4``,
``[g, [f, g]]``, is a *bad* bracket (one ``f``, two ``g``) that no lower bracket
neutralises, so the arm is not small-time locally controllable at the goal (Sussmann's
necessary condition): hence the contraction regions below.

Weights. Give ``g`` weight 1 and ``f`` weight ``theta`` in [0, 1]; the brackets above
then have weights ``1, 1 + theta, 2 + theta, 2 + 2 theta``. Coordinates adapted to that
flag (linear, so exactly invertible) are the *privileged coordinates*

    z1 = x1,  z2 = x2,  z3 = x3 - gamma0 x1,  z4 = x4 - gamma0 x2,

of weights ``r = (1 + theta, 1, 2 + 2 theta, 2 + theta)``: in them ``g(0) = d/dz2``,
``[f, g](0) = -d/dz1``, ``[g, [f, g]](0) = -2 kappa d/dz4``,
``[f, [g, [f, g]]](0) = 2 kappa d/dz3``, and the Lie derivatives of each ``z_j`` along
every bracket product of weight below ``r_j`` vanish at 0. (``z4 = q2' - gamma0 q1'`` is
the passive momentum ``m21 q1' + m22 q2'`` per unit ``m22`` at ``q2d``, conserved by the
linearization, and ``z3`` its integral.) The steering works at a *fixed
horizon* ``T``, i.e. with ``theta = 0``: the dilation ``delta_eps z = (eps z1, eps z2,
eps^2 z3, eps^2 z4)``, ``a -> eps a``, time not scaled; this is the grading in which
amplitudes go like ``|error|^(1/2)`` and errors are compared (:meth:`norm`).

Homogeneous truncation. In ``z`` the first three equations are exact (``z1' = z2``,
``z2' = a``, ``z3' = z4``); expanding ``z4' = (gamma(q2d + x3) - gamma0) a - k sin(q2d +
x3) z2^2`` with ``x3 = z3 + gamma0 z1`` and keeping the terms of weight 2 (those
homogeneous of the degrees of ``f`` and ``g`` themselves, for every ``theta``) gives the
nilpotent approximation

    z1' = z2,   z2' = a,   z3' = z4,   z4' = K z1 a - C z2^2,
    K = k s gamma0,   C = k s,   K + C = -kappa.

It is polynomial and strictly triangular, nilpotent of step 4 with the same four brackets
at 0 as the arm (so it keeps the controllability structure, which the linearization does
not), and integrates in closed form, using ``z1 a = (z1 z2)' - z2^2``:

    z4(t) = z4(0) + K [z1 z2]_0^t + kappa int_0^t z2^2,
    z3(t) = z3(0) + z4(0) t - K z1(0) z2(0) t + K (z1(t)^2 - z1(0)^2) / 2
            + kappa int_0^t (t - s) z2(s)^2 ds.

The terms it drops start one weight higher (weight 3, :meth:`next_order`):

    N3 = k s z3 a + (k c gamma0^2 / 2) z1^2 a - k c gamma0 z1 z2^2,

so over a fixed horizon the one-period map of the arm differs from the approximation's by
``O(eps^3)`` while the errors are ``O(eps^2)``: the map error goes like
``|error|^(3/2)`` (a log-log slope of 1.5; in velocity it is ``|error|^2`` for the
symmetric input of :mod:`.cyclic_input`, see :mod:`.rate`).

Consequence for steering: a cyclic input (``z1``, ``z2`` back to 0) changes ``z4`` by
``kappa int z2^2``, whose sign is that of ``sin 2 q2d`` whatever the input. The passive
velocity can be driven to 0 only if ``sigma z4 < 0`` and, to reach ``z3 = 0`` too,
``sigma z3 > 0``, with ``sigma = sign(sin 2 q2d)``: the elbow must approach ``q2d``
from the ``sigma`` side. :meth:`goal_frame` gives ``(p, v) = (sigma z3, -sigma z4)``,
both > 0 in that *contraction region*.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.laws.steering.elbow.parameters import ElbowParameters

__all__ = ["NilpotentApproximation", "FIXED_HORIZON_WEIGHTS", "TIME_SCALED_WEIGHTS"]

#: Weights of (z1, z2, z3, z4) for theta = 0 (fixed horizon, used here) and theta = 1.
FIXED_HORIZON_WEIGHTS = (1, 1, 2, 2)
TIME_SCALED_WEIGHTS = (2, 1, 4, 3)

#: Below this ``|sin 2 q2d|`` the brackets do not span R^4 (degenerate goal).
DEGENERATE_SIN2 = 1e-3


class NilpotentApproximation:
    """The nilpotent approximation at the goal ``(q1d, q2d)`` and its coordinates.

    Parameters
    ----------
    params : ElbowParameters
        Inertia constants (``k = a3 / a2``).
    q2d : float
        Elbow goal angle, rad. ``|sin 2 q2d|`` must exceed 1e-3 (otherwise the
        approximation loses rank): ValueError naming ``q2d``.

    Attributes
    ----------
    k, s, c, gamma0, K, C, kappa : float
        Constants of the module docstring (dimensionless).
    sigma : float
        ``sign(sin 2 q2d)``: the elbow approaches the goal from this side.
    """

    def __init__(self, params: ElbowParameters, q2d: float):
        q2d = float(q2d)
        if not math.isfinite(q2d):
            raise ValueError(f"q2d must be finite, got {q2d!r}")
        if abs(math.sin(2.0 * q2d)) < DEGENERATE_SIN2:
            raise ValueError(f"q2d = {q2d!r}: sin(2 q2d) = 0 (elbow straight or at a right "
                             "angle): the nilpotent approximation loses rank there")
        self.params = params
        self.q2d = q2d
        self.k = params.k
        self.s, self.c = math.sin(q2d), math.cos(q2d)
        self.gamma0 = -(1.0 + self.k * self.c)
        self.K = self.k * self.s * self.gamma0
        self.C = self.k * self.s
        self.kappa = self.k * self.k * self.s * self.c
        self.sigma = 1.0 if self.kappa > 0.0 else -1.0

    @property
    def validity_scale(self) -> float:
        """``min(|tan q2d|, |cot q2d|)`` (rad): the passive error at which the first dropped
        terms are as large as the kept ones (their ratio is ``x3 cot q2d`` for the terms in
        ``C``, ``K`` and ``x3 tan q2d`` for those against ``kappa``). The approximation is
        used well inside it."""
        t = abs(math.tan(self.q2d))
        return min(t, 1.0 / t)

    # ------------------------------------------------------------------ coordinates
    def to_privileged(self, x) -> np.ndarray:
        """``z`` from the error state ``x`` (shape (4,) or (4, N))."""
        x = np.asarray(x, dtype=float)
        return np.array([x[0], x[1], x[2] - self.gamma0 * x[0], x[3] - self.gamma0 * x[1]])

    def from_privileged(self, z) -> np.ndarray:
        """Inverse of :meth:`to_privileged`."""
        z = np.asarray(z, dtype=float)
        return np.array([z[0], z[1], z[2] + self.gamma0 * z[0], z[3] + self.gamma0 * z[1]])

    @staticmethod
    def dilate(z, eps: float) -> np.ndarray:
        """Fixed-horizon dilation ``(eps z1, eps z2, eps^2 z3, eps^2 z4)``."""
        z = np.asarray(z, dtype=float)
        return np.array([eps * z[0], eps * z[1], eps * eps * z[2], eps * eps * z[3]])

    def goal_frame(self, z3: float, z4: float):
        """``(p, v) = (sigma z3, -sigma z4)``: distance still to go (rad) and speed toward
        the goal (rad/s); both > 0 in the contraction region."""
        return self.sigma * z3, -self.sigma * z4

    def norm(self, z, T: float) -> float:
        """Degree-2 homogeneous norm (rad) of the fixed-horizon dilation.

        ``N(z) = |z3| + T |z4| + |C| (|z1| + T |z2|)^2``: every term scales as ``eps^2``
        (``z3, z4`` have weight 2, ``z1, z2`` weight 1), ``T`` (s) makes the units agree
        and ``C = k sin q2d`` weighs the shoulder errors by their passive effect. The
        degree-1 homogeneous norm is ``sqrt(N)``. At the start and end of an iteration
        ``z1 = z2 = 0`` and ``N = |q2 - q2d| + T |q2'|``.
        """
        z = np.asarray(z, dtype=float)
        return float(abs(z[2]) + T * abs(z[3]) + abs(self.C) * (abs(z[0]) + T * abs(z[1])) ** 2)

    # ------------------------------------------------------------------ vector fields
    def rhs(self, z, a) -> np.ndarray:
        """Nilpotent approximation ``z'`` (``z`` shape (4,) or (4, N))."""
        z = np.asarray(z, dtype=float)
        return np.array([z[1], a + 0.0 * z[1], z[3], self.K * z[0] * a - self.C * z[1] ** 2])

    def next_order(self, z, a):
        """``N3``: the weight-3 terms of ``z4'`` the approximation drops (rad/s^2)."""
        z = np.asarray(z, dtype=float)
        k, s, c, g0 = self.k, self.s, self.c, self.gamma0
        return (k * s * z[2] * a + 0.5 * k * c * g0 * g0 * z[0] ** 2 * a
                - k * c * g0 * z[0] * z[1] ** 2)

    def exact_rhs(self, z, a) -> np.ndarray:
        """The reduced dynamics of :mod:`.reduced` written in ``z`` (no approximation)."""
        z = np.asarray(z, dtype=float)
        q2 = self.q2d + z[2] + self.gamma0 * z[0]
        g = -(1.0 + self.k * np.cos(q2))
        return np.array([z[1], a + 0.0 * z[1], z[3],
                         (g - self.gamma0) * a - self.k * np.sin(q2) * z[1] ** 2])

    # ------------------------------------------------------------------ closed forms
    def end_state(self, z0, T: float, z1T: float, z2T: float, I0: float, I1: float):
        """Closed-form ``z(T)`` of the approximation.

        Parameters
        ----------
        z0 : array_like, shape (4,)
            Start.
        T : float
            Horizon, s.
        z1T, z2T : float
            ``z1(T)``, ``z2(T)`` of the input (rad, rad/s).
        I0, I1 : float
            ``int_0^T z2^2 dt`` (rad^2/s) and ``int_0^T (T - t) z2^2 dt`` (rad^2).

        Returns
        -------
        ndarray, shape (4,)
        """
        z10, z20, z30, z40 = (float(v) for v in z0)
        K, kap = self.K, self.kappa
        z4 = z40 + K * (z1T * z2T - z10 * z20) + kap * I0
        z3 = (z30 + z40 * T - K * z10 * z20 * T + 0.5 * K * (z1T * z1T - z10 * z10)
              + kap * I1)
        return np.array([z1T, z2T, z3, z4])

    def effective_passive_error(self, z0):
        """``(Z3, Z4)``: the passive errors a start with ``z1, z2 != 0`` is equivalent to
        for inputs that end with ``z1 = z2 = 0`` (``Z4 = z4 - K z1 z2``, ``Z3 = z3 -
        K z1^2 / 2``)."""
        z10, z20, z30, z40 = (float(v) for v in z0)
        return z30 - 0.5 * self.K * z10 * z10, z40 - self.K * z10 * z20
