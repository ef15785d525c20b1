"""The cyclic steering input of one period and its closed-form sizing (no rclpy).

Over ``[0, T]``, with ``lam = t / T``, the shoulder velocity ``z2 = q1'`` is

    z2(t) = u(lam) + B psi(lam),        psi(lam) = cos(2 pi lam) - cos(4 pi lam),

and the commanded acceleration ``a = z2'`` is a sum of sinusoids plus, when the iteration
does not start exactly aligned, a linear correction:

    a(t) = (B / T) (4 pi sin(4 pi lam) - 2 pi sin(2 pi lam)) + a_u(t).

``psi`` vanishes at both ends with zero mean and ``int_0^1 psi^2 = 1``, so ``B psi``
alone returns the shoulder to ``(q1d, 0)`` with ``a(0) = a(T) = 0``; ``u`` is the
derivative of the cubic (Hermite) ``z1`` profile that takes ``(z1, z2)`` from the start
values ``(z10, z20)`` to ``(0, 0)``. ``psi^2`` is symmetric about ``lam = 1/2``.

Sizing on the nilpotent approximation (:mod:`.nilpotent`). With ``z1(T) = z2(T) = 0`` the
closed form there gives, for target passive errors ``(z3T, z4T)``,

    kappa int_0^T z2^2 = z4T - Z4,         kappa int_0^T (T - t) z2^2 = z3T - Z3 - Z4 T,

``(Z3, Z4)`` the effective start errors. For an aligned start (``u = 0``) the two
integrals are ``B^2 T`` and ``B^2 T^2 / 2``, hence the closed form

    T = 2 (z3T - Z3) / (z4T + Z4),         B = sqrt((z4T - Z4) / (kappa T)).

For the target ``eta (Z3, Z4)`` (the contraction of :mod:`.contraction`) this is
``T = 2 (1 - eta) tau / (1 + eta)`` with ``tau = -Z3 / Z4`` the time the coasting elbow
would take to reach ``q2d``, and ``B = sqrt((1 - eta) |Z4| / (|kappa| T))``: real iff
``kappa Z4 < 0``, ``T > 0`` iff ``Z3 Z4 < 0`` (the contraction region), and Hoelder
continuous with exponent 1/2 in the error along every ray (``B ~ |error|^(1/2)`` at
fixed ``tau``: the weight of ``z3, z4`` is 2, that of ``z2`` is 1). When ``u != 0`` a
few Newton steps on ``(T, B)`` from that closed form solve the same two equations, the
integrals computed by Gauss-Legendre quadrature (exact to rounding for these
trigonometric-polynomial integrands).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from uam_control.laws.steering.elbow.nilpotent import NilpotentApproximation

__all__ = ["CyclicInput", "steer", "steer_check", "profiles", "SteeringInfeasible", "DPSI_MAX"]

_TWO_PI = 2.0 * math.pi
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(64)
_LAM = 0.5 * (_NODES + 1.0)           # Gauss-Legendre on [0, 1]
_W = 0.5 * _WEIGHTS
_PEAK_GRID = np.linspace(0.0, 1.0, 513)


class SteeringInfeasible(ValueError):
    """No cyclic input of this family reaches the target (outside the contraction
    region, or the Newton steps did not converge)."""


def profiles(lam, T, B, z10=0.0, z20=0.0):
    """``(z1, z2, a)`` of the input at normalized times ``lam`` in [0, 1].

    Parameters
    ----------
    lam : float or ndarray
        ``t / T``.
    T, B, z10, z20 : float or ndarray
        As in :class:`CyclicInput` (arrays broadcast: one input per column).

    Returns
    -------
    tuple of ndarray
        ``q1 - q1d`` (rad), ``q1'`` (rad/s), ``q1''`` (rad/s^2).
    """
    lam = np.asarray(lam, dtype=float)
    x, x2 = _TWO_PI * lam, 2.0 * _TWO_PI * lam
    s1, s2 = np.sin(x), np.sin(x2)
    z1 = (z10 * ((2.0 * lam - 3.0) * lam * lam + 1.0)
          + T * z20 * ((lam - 2.0) * lam + 1.0) * lam
          + B * T * (s1 / _TWO_PI - s2 / (2.0 * _TWO_PI)))
    z2 = (z10 * 6.0 * lam * (lam - 1.0) / T + z20 * ((3.0 * lam - 4.0) * lam + 1.0)
          + B * (np.cos(x) - np.cos(x2)))
    a = (z10 * (12.0 * lam - 6.0) / (T * T) + z20 * (6.0 * lam - 4.0) / T
         + B * (2.0 * _TWO_PI * s2 - _TWO_PI * s1) / T)
    return z1, z2, a


#: ``max |psi'(lam)|``: the peak of ``a`` is ``DPSI_MAX |B| / T`` for an aligned start.
DPSI_MAX = float(np.abs(profiles(np.linspace(0.0, 1.0, 20001), 1.0, 1.0)[2]).max())


@dataclass(frozen=True)
class CyclicInput:
    """One period of the steering input.

    Attributes
    ----------
    T : float
        Period, s (> 0).
    B : float
        Amplitude of ``psi`` in ``q1'``, rad/s.
    z10, z20 : float
        Shoulder error and velocity at the start (rad, rad/s) that the cubic correction
        brings to zero; 0 for an aligned start.
    """

    T: float
    B: float
    z10: float = 0.0
    z20: float = 0.0

    # ------------------------------------------------------------------ profiles
    def _profiles(self, t):
        lam = np.clip(np.asarray(t, dtype=float) / self.T, 0.0, 1.0)
        return profiles(lam, self.T, self.B, self.z10, self.z20)

    def position(self, t):
        """``z1 = q1 - q1d`` (rad) at ``t`` (s; scalar or array, clipped to [0, T])."""
        return self._profiles(t)[0]

    def velocity(self, t):
        """``z2 = q1'`` (rad/s)."""
        return self._profiles(t)[1]

    def acceleration(self, t):
        """``a = q1''`` (rad/s^2)."""
        return self._profiles(t)[2]

    def sample(self, t: float) -> tuple[float, float, float]:
        """``(z1, z2, a)`` at one time ``t`` (s, clipped to [0, T]): the scalar path of the
        control tick (``math`` instead of numpy)."""
        T = self.T
        lam = min(max(float(t) / T, 0.0), 1.0)
        x = _TWO_PI * lam
        s1, s2, c1, c2 = math.sin(x), math.sin(2.0 * x), math.cos(x), math.cos(2.0 * x)
        z10, z20, B = self.z10, self.z20, self.B
        z1 = (z10 * ((2.0 * lam - 3.0) * lam * lam + 1.0)
              + T * z20 * ((lam - 2.0) * lam + 1.0) * lam
              + B * T * (s1 / _TWO_PI - s2 / (2.0 * _TWO_PI)))
        z2 = (z10 * 6.0 * lam * (lam - 1.0) / T + z20 * ((3.0 * lam - 4.0) * lam + 1.0)
              + B * (c1 - c2))
        a = (z10 * (12.0 * lam - 6.0) / (T * T) + z20 * (6.0 * lam - 4.0) / T
             + B * (2.0 * _TWO_PI * s2 - _TWO_PI * s1) / T)
        return z1, z2, a

    def mean_acceleration(self, t0: float, t1: float) -> float:
        """Mean of ``a`` over ``[t0, t1]`` (rad/s^2): held over a control tick it gives
        the exact ``q1'`` at the tick's end."""
        if t1 <= t0:
            return self.sample(t0)[2]
        return (self.sample(t1)[1] - self.sample(t0)[1]) / (t1 - t0)

    # ------------------------------------------------------------------ integrals
    def integrals(self):
        """``(int z2^2 dt, int (T - t) z2^2 dt)`` over the period (rad^2/s, rad^2)."""
        v = self.velocity(_LAM * self.T)
        v2 = v * v
        return (self.T * float(_W @ v2), self.T * self.T * float(_W @ ((1.0 - _LAM) * v2)))

    def peak_acceleration(self) -> float:
        """``max |a|`` over the period (rad/s^2), on a 513-point grid."""
        return float(np.abs(self.acceleration(_PEAK_GRID * self.T)).max())

    def peak_velocity(self) -> float:
        """``max |q1'|`` over the period (rad/s)."""
        return float(np.abs(self.velocity(_PEAK_GRID * self.T)).max())

    def peak_excursion(self) -> float:
        """``max |q1 - q1d|`` over the period (rad)."""
        return float(np.abs(self.position(_PEAK_GRID * self.T)).max())

    def end_state(self, approx: NilpotentApproximation, z0) -> np.ndarray:
        """``z(T)`` of the nilpotent approximation from ``z0`` under this input, shape (4,)."""
        I0, I1 = self.integrals()
        return approx.end_state(z0, self.T, 0.0, 0.0, I0, I1)


def _closed_form(approx, Z3, Z4, z3T, z4T):
    den = z4T + Z4
    if den == 0.0:
        raise SteeringInfeasible("z4 target equals -Z4: no finite period")
    T = 2.0 * (z3T - Z3) / den
    if not (T > 0.0 and math.isfinite(T)):
        raise SteeringInfeasible(f"period {T!r} s <= 0: the elbow is not moving toward the "
                                 "target (outside the contraction region)")
    B2 = (z4T - Z4) / (approx.kappa * T)
    if B2 < 0.0:
        raise SteeringInfeasible("the passive velocity would have to change against the "
                                 "sign of sin(2 q2d) (outside the contraction region)")
    return T, math.sqrt(B2)


def steer(approx: NilpotentApproximation, z0, target=(0.0, 0.0),
          newton_steps: int = 8, tol: float = 1e-13) -> CyclicInput:
    """The cyclic input that takes the nilpotent approximation from ``z0`` to
    ``(0, 0, z3T, z4T)`` in one period.

    Parameters
    ----------
    approx : NilpotentApproximation
    z0 : array_like, shape (4,)
        Start in privileged coordinates (rad, rad/s, rad, rad/s).
    target : (float, float)
        ``(z3T, z4T)``; ``(0, 0)`` steers exactly to the goal.
    newton_steps : int
        Cap on the Newton steps when the start is not aligned.
    tol : float
        Newton stops when the end-state error is below ``tol`` (rad, rad/s) scaled by the
        size of the start error.

    Returns
    -------
    CyclicInput

    Raises
    ------
    SteeringInfeasible
        Outside the contraction region (see module docstring), or no convergence.
    """
    z0 = np.asarray(z0, dtype=float)
    z3T, z4T = (float(v) for v in target)
    Z3, Z4 = approx.effective_passive_error(z0)
    T, B = _closed_form(approx, Z3, Z4, z3T, z4T)
    z10, z20 = float(z0[0]), float(z0[1])
    if z10 == 0.0 and z20 == 0.0:
        return CyclicInput(T, B)
    scale = abs(Z3) + abs(Z4) * T + 1e-300

    def residual(T_, B_):
        cyc = CyclicInput(T_, B_, z10, z20)
        zT = cyc.end_state(approx, z0)
        return np.array([zT[2] - z3T, (zT[3] - z4T) * T]), cyc

    r, cyc = residual(T, B)
    for _ in range(int(newton_steps)):
        if np.abs(r).max() <= tol * scale:
            return cyc
        hT, hB = 1e-7 * T, 1e-7 * max(abs(B), 1e-12)
        J = np.column_stack([(residual(T + hT, B)[0] - r) / hT,
                             (residual(T, B + hB)[0] - r) / hB])
        try:
            dT, dB = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            break
        # Damped: keep T positive.
        lam = 1.0
        while T + lam * dT <= 0.0 and lam > 1e-6:
            lam *= 0.5
        T, B = T + lam * dT, B + lam * dB
        r, cyc = residual(T, B)
    if np.abs(r).max() <= 1e3 * tol * scale:
        return cyc
    raise SteeringInfeasible(f"Newton on (T, B) did not converge (residual {r!r})")


def steer_check(approx: NilpotentApproximation, z0, target=(0.0, 0.0)) -> Optional[CyclicInput]:
    """:func:`steer`, or None where it is infeasible."""
    try:
        return steer(approx, z0, target)
    except SteeringInfeasible:
        return None
