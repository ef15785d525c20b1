"""Predicted contraction of one iteration, from the terms the approximation drops (no rclpy).

One contraction iteration applies the cyclic input :func:`.cyclic_input.steer` computes
on the nilpotent approximation for the target ``eta e_k``. On the approximation it lands
exactly on ``eta e_k``; on the arm it lands on

    e_{k+1} = eta e_k + D3(e_k) + D4(e_k) + O(eps^5),        e_k = O(eps^2),

where ``D3``, ``D4`` come from the terms of weight 3 and 4 of ``z4'`` that the
truncation dropped (:mod:`.nilpotent`),

    N3 = k s z3 a + (k c gamma0^2 / 2) z1^2 a - k c gamma0 z1 z2^2,
    N4 = k c gamma0 z1 z3 a - (k s gamma0^3 / 6) z1^3 a - k c z3 z2^2
         + (k s gamma0^2 / 2) z1^2 z2^2,

by regular perturbation along the approximation's own trajectory ``zbar(t)`` (``z1``,
``z2`` are exact, so only ``z3``, ``z4`` are perturbed, and ``z3' = z4`` is exact):

    d1_4' = N3(zbar, a),                    d1_3' = d1_4,
    d2_4' = N4(zbar, a) + k s a d1_3,       d2_3' = d2_4       (d(N3)/dz3 = k s a).

``D3 = d1(T)``, ``D4 = d2(T)``. Nothing here integrates the arm: ``zbar`` is the closed
form of :mod:`.nilpotent`, the integrals are quadratures on a fine grid.

Orders. ``N3 = O(eps^3)`` but for the input of :mod:`.cyclic_input` (``z2``
symmetric, ``z1`` antisymmetric about ``T/2``) ``int_0^T N3 dt = 0`` identically
(integrate ``z1^2 a`` and ``z3 a`` by parts), so ``D3`` has only a ``z3`` component:
the map error is ``O(eps^3)`` in position and ``O(eps^4)`` in velocity, i.e. slopes
1.5 and 2 against ``|e_k|`` on a log-log plot. The predicted ratio
``N(e_{k+1}) / N(e_k)`` (norm :meth:`.nilpotent.NilpotentApproximation.norm`) tends to
``eta`` as ``e_k -> 0``, with a correction linear in ``eps ~ |e_k|^(1/2)``; the exact
steering (``eta = 0``) would instead contract super-linearly, ``N(e_{k+1}) =
O(N(e_k)^(3/2))``, but the sign of ``D3`` is not controlled and the elbow can land
outside the contraction region (it does for ``q2d = -2``), hence ``eta > 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uam_control.laws.steering.elbow.cyclic_input import CyclicInput
from uam_control.laws.steering.elbow.nilpotent import NilpotentApproximation

__all__ = ["predict_end_state", "predicted_ratio", "Prediction"]

_GRID = 4001


def _cumtrapz(y, h):
    out = np.empty_like(y)
    out[0] = 0.0
    np.cumsum(0.5 * h * (y[1:] + y[:-1]), out=out[1:])
    return out


@dataclass(frozen=True)
class Prediction:
    """The end state of one iteration as the analysis predicts it.

    Attributes
    ----------
    nilpotent : ndarray, shape (4,)
        ``z(T)`` of the approximation (the target when the iteration was planned for it).
    d3, d4 : ndarray, shape (4,)
        The weight-3 and weight-4 corrections ``D3``, ``D4``.
    """

    nilpotent: np.ndarray
    d3: np.ndarray
    d4: np.ndarray

    @property
    def end_state(self) -> np.ndarray:
        """``nilpotent + d3 + d4``, shape (4,)."""
        return self.nilpotent + self.d3 + self.d4


def _n4(approx, z1, z2, z3, a):
    k, s, c, g0 = approx.k, approx.s, approx.c, approx.gamma0
    return (k * c * g0 * z1 * z3 * a - k * s * g0 ** 3 / 6.0 * z1 ** 3 * a
            - k * c * z3 * z2 * z2 + 0.5 * k * s * g0 * g0 * z1 * z1 * z2 * z2)


def predict_end_state(approx: NilpotentApproximation, z0, cycle: CyclicInput,
                      grid: int = _GRID) -> Prediction:
    """``z(T)`` of the arm under ``cycle`` from ``z0``, to ``O(eps^5)``.

    Parameters
    ----------
    approx : NilpotentApproximation
    z0 : array_like, shape (4,)
        Start, privileged coordinates.
    cycle : CyclicInput
    grid : int
        Points of the trapezoid quadrature (relative error ~ ``grid^-2``).

    Returns
    -------
    Prediction
    """
    z0 = np.asarray(z0, dtype=float)
    T = cycle.T
    t = np.linspace(0.0, T, int(grid))
    h = t[1] - t[0]
    z1 = cycle.position(t)
    z2 = cycle.velocity(t)
    a = cycle.acceleration(t)
    K, kap = approx.K, approx.kappa
    z4 = z0[3] + K * (z1 * z2 - z0[0] * z0[1]) + kap * _cumtrapz(z2 * z2, h)
    z3 = z0[2] + _cumtrapz(z4, h)
    nil = cycle.end_state(approx, z0)
    d14 = _cumtrapz(approx.next_order(np.array([z1, z2, z3, z4]), a), h)
    d13 = _cumtrapz(d14, h)
    d24 = _cumtrapz(_n4(approx, z1, z2, z3, a) + approx.k * approx.s * a * d13, h)
    d23 = _cumtrapz(d24, h)
    return Prediction(nil, np.array([0.0, 0.0, d13[-1], d14[-1]]),
                      np.array([0.0, 0.0, d23[-1], d24[-1]]))


def predicted_ratio(approx: NilpotentApproximation, z0, cycle: CyclicInput,
                    T_norm: float) -> float:
    """``N(e_{k+1}) / N(e_k)`` predicted by :func:`predict_end_state` (norm with time
    constant ``T_norm``, s)."""
    n0 = approx.norm(z0, T_norm)
    if n0 == 0.0:
        return 0.0
    return approx.norm(predict_end_state(approx, z0, cycle).end_state, T_norm) / n0
