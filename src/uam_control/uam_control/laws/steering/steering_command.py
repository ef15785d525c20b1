"""Steering command of the P_a R_u robot, paper Sect. VII-A with ERRATA 1-5 (no rclpy).

Pure functions (floats in, floats out, no state). After the PFL of eq. (4) the robot is

    q1'' = a,        q2'' = sin(q2) a / k2                           (reduced model)

and the contraction phase applies, for ``0 <= t <= T``, ``l = t / T``,

    a(t) = A / T^2 p(l),  p(l) = 42 l^5 - 105 l^4 + 90 l^3 - 30 l^2 + 3 l    (eq. 20)

whose first and second integrals ``P1``, ``P2`` vanish at ``l = 1``: q1 and q1' return to
their values at the start of the iteration, and, to second order in ``A``, the passive
velocity changes by ``-beta A^2 sin(2 q2k) / (k2^2 T)`` with ``beta = int P1^2 / 2 =
3/80080`` (ERRATA 2).

The same command, with an amplitude sized for a wanted velocity change instead of
``-(1 - eta2) q2k'``, is the transition *pulse* of :mod:`uam_control.laws.steering.transition`.
"""

from __future__ import annotations

import math

import numpy as np

from uam_common.angles import wrap_angle

__all__ = [
    "BETA", "P_MAX", "P1_MAX", "P2_MAX",
    "shape", "steering_acceleration", "steering_velocity", "steering_displacement",
    "average_acceleration", "iteration_period", "contraction_amplitude",
    "amplitude_sign", "velocity_change", "path_weighted_sin2", "predicted_passive",
    "position_contraction_factor", "period_ratio", "acceleration_ratio", "eta1_bounds",
    "check_contraction_rates", "validate_contraction_rates", "in_contraction_region",
    "goal_frame", "to_goal_frame", "nilpotent_rhs",
]

# --------------------------------------------------------------------------- polynomials
#: Coefficients (ascending powers of l) of p(l) (eq. 20), P1 = int p, P2 = int P1.
P_COEF = (0.0, 3.0, -30.0, 90.0, -105.0, 42.0)
P1_COEF = (0.0, 0.0, 1.5, -10.0, 22.5, -21.0, 7.0)
P2_COEF = (0.0, 0.0, 0.0, 0.5, -2.5, 4.5, -3.5, 1.0)

#: ERRATA 2: beta = int_0^1 P1(l)^2 dl / 2 = 3/80080.
BETA = 3.0 / 80080.0


def _q_coefficients():
    """Q with Q'' = P2 p, Q(0) = Q'(0) = 0: shape of the second-order passive deviation."""
    prod = np.polynomial.polynomial.polymul(P2_COEF, P_COEF)
    q1 = np.polynomial.polynomial.polyint(prod)
    q0 = np.polynomial.polynomial.polyint(q1)
    return tuple(float(c) for c in q0), tuple(float(c) for c in q1)


#: Q(l) and Q'(l); Q'(1) = -2 beta, Q(1) = -beta.
Q_COEF, DQ_COEF = _q_coefficients()


def _horner(coef, x):
    r = 0.0
    for c in reversed(coef):
        r = r * x + c
    return r


def _extreme(coef):
    x = np.linspace(0.0, 1.0, 20001)
    return float(np.max(np.abs(np.polynomial.polynomial.polyval(x, coef))))


#: max |p|, max |P1|, max |P2| over [0, 1] (0.12352, 1/64, 0.0018595).
P_MAX = _extreme(P_COEF)
P1_MAX = _extreme(P1_COEF)
P2_MAX = _extreme(P2_COEF)


def shape(l: float) -> float:
    """p(l) of eq. (20), 0 outside [0, 1] (printed correctly; ERRATA 2 gives its beta)."""
    if l <= 0.0 or l >= 1.0:
        return 0.0
    return _horner(P_COEF, l)


def steering_acceleration(t: float, T: float, A: float) -> float:
    """Eq. (20): ``a(t) = A / T^2 p(t / T)`` for 0 <= t <= T, else 0 (m/s^2)."""
    return A / (T * T) * shape(t / T)


def steering_velocity(t: float, T: float, A: float) -> float:
    """q1' - q1k' under eq. (20): ``(A / T) P1(t / T)`` (m/s)."""
    l = min(max(t / T, 0.0), 1.0)
    return A / T * _horner(P1_COEF, l)


def steering_displacement(t: float, T: float, A: float) -> float:
    """q1 - q1k - q1k' t under eq. (20): ``A P2(t / T)`` (m)."""
    l = min(max(t / T, 0.0), 1.0)
    return A * _horner(P2_COEF, l)


def average_acceleration(t: float, dt: float, T: float, A: float) -> float:
    """Mean of eq. (20) over ``[t, t + dt]`` (clipped to [0, T]) divided by ``dt``.

    (Not an erratum: an implementation detail that keeps ERRATA 5's q1 drift from being
    polluted by sampling.)

    Held for one control period ``dt`` (zero-order hold, as the simulator applies an
    effort), this makes the velocity at the end of every period, and so ``int a = 0``
    over the iteration, exact; plain sampling would leave an O(dt) residual velocity.
    """
    l0 = min(max(t / T, 0.0), 1.0)
    l1 = min(max((t + dt) / T, 0.0), 1.0)
    return A / T * (_horner(P1_COEF, l1) - _horner(P1_COEF, l0)) / dt


# --------------------------------------------------------------------------- eqs. (21)-(22)
def iteration_period(q2d: float, q2k: float, q2k_dot: float, eta1: float) -> float:
    """Eq. (21): ``T_k = (1 - eta1) (q2d - q2k) / q2k'`` (s).

    Meaningful (finite, > 0) only inside a contraction region
    (:func:`in_contraction_region`); ``q2d`` must be the representative of the goal angle
    that ``q2k`` is heading for (see :func:`to_goal_frame`). ``inf`` if ``q2k' = 0``.
    On the true dynamics successive periods scale by ``rho1 / eta2`` (ERRATA 3,
    :func:`period_ratio`); the paper's ``eta1 < eta2`` does not keep them from growing.
    """
    if q2k_dot == 0.0:
        return math.inf
    return (1.0 - eta1) * (q2d - q2k) / q2k_dot


def amplitude_sign(q2k: float) -> float:
    """Sign of ``A_k``: ``-sign(cos q2k)`` (+1 when cos q2k = 0).

    ERRATA 2 fixes only ``A_k^2``: the second-order velocity change is even in A. The
    sign enters the odd-order terms; their leading one, linear in A, moves q2 at the end
    of the iteration by about ``-(A / k2) (sin q2k (wT)^2 / 1680 + cos q2k (wT)^3 / 5040)``
    (``w = q2k'``, from ``int (1 - l) l^2 p = int (1 - l) l^3 p = 1/840``). With
    ``A = -sign(cos q2k) |A|`` this shift points toward the goal in every contraction
    region, so the position error contracts at least as fast as ERRATA 3 predicts; with
    the other sign it contracts visibly less (tests/test_steering_errata.py).
    """
    return -1.0 if math.cos(q2k) > 0.0 else 1.0


def contraction_amplitude(T: float, q2k: float, q2k_dot: float, k2: float, eta2: float,
                          sin2: float | None = None) -> float:
    """ERRATA 2 corrected eq. (22): ``A_k = k2 sqrt(T_k (1 - eta2) q2k' / (beta sin 2q2k))``.

    The paper prints ``k2^2`` under the square root in the *denominator*; that makes the
    velocity change ``k2^4`` (39x for k2 = 2.5 m) too small (ERRATA 2). The sign is
    :func:`amplitude_sign`. ``sin2`` replaces ``sin(2 q2k)`` when given (e.g. the
    path-weighted value of :func:`path_weighted_sin2`).

    Raises
    ------
    ValueError
        If the radicand is not > 0, i.e. the state is outside a contraction region.
    """
    s2 = math.sin(2.0 * q2k) if sin2 is None else sin2
    radicand = T * (1.0 - eta2) * q2k_dot / (BETA * s2) if s2 != 0.0 else math.nan
    if not radicand > 0.0 or not math.isfinite(radicand):
        raise ValueError(f"contraction_amplitude: T (1 - eta2) q2k' / (beta sin 2q2k) = "
                         f"{radicand} is not > 0: (q2k, q2k') = ({q2k}, {q2k_dot}) is outside "
                         f"a contraction region")
    return amplitude_sign(q2k) * k2 * math.sqrt(radicand)


def velocity_change(A: float, T: float, q2k: float, k2: float, sin2: float | None = None) -> float:
    """ERRATA 2: passive velocity change over one iteration, ``-beta A^2 sin 2q2k/(k2^2 T)``.

    Second order in A, leading order in ``q2k' T`` (q2 taken as constant, = q2k).
    """
    s2 = math.sin(2.0 * q2k) if sin2 is None else sin2
    return -BETA * A * A * s2 / (k2 * k2 * T)


_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)
_GL_L = tuple(float(x) for x in 0.5 * (_GL_X + 1.0))
_P1SQ_W = tuple(float(w) * 0.5 * _horner(P1_COEF, l) ** 2 for w, l in zip(_GL_W, _GL_L))


def path_weighted_sin2(q2k: float, q2k_dot: float, T: float) -> float:
    """``int sin(2 (q2k + q2k' T l)) P1(l)^2 dl / int P1^2``: sin 2q2 along the coast path.

    The second-order velocity change is ``-(1 / (2 k2^2)) int sin(2 q2(t)) q1'(t)^2 dt``;
    :func:`velocity_change` freezes q2 at q2k. When q2 moves a lot during the iteration
    (``q2k' T`` ~ 1 rad at the first iterations) the frozen value mis-sizes the command;
    this weighted mean is the drift-corrected replacement (not in the paper). It also
    keeps ``A_k`` finite when the iteration starts near a quadrant boundary (ERRATA 4).
    """
    acc = 0.0
    wT = q2k_dot * T
    for l, wt in zip(_GL_L, _P1SQ_W):
        acc += wt * math.sin(2.0 * (q2k + wT * l))
    return acc / (2.0 * BETA)


def predicted_passive(t: float, T: float, A: float, q2k: float, q2k_dot: float, k2: float):
    """Leading-order plan of the passive joint during an iteration: ``(q2, q2')``.

    ``q2 = q2k + w t + (s/k2) A P2(l) + (s c / k2^2) A^2 Q(l)`` with ``Q'' = P2 p``
    (first and second order in A, q2 frozen in the coefficients): at ``l = 1`` the
    velocity is ``w - beta A^2 sin 2q2k / (k2^2 T)`` (ERRATA 2). Used as the reference
    reported during contraction; it neglects the drift terms in ``w T``.
    """
    l = min(max(t / T, 0.0), 1.0)
    s, c = math.sin(q2k), math.cos(q2k)
    q2 = (q2k + q2k_dot * l * T + s / k2 * A * _horner(P2_COEF, l)
          + s * c / (k2 * k2) * A * A * _horner(Q_COEF, l))
    w = (q2k_dot + s / k2 * A / T * _horner(P1_COEF, l)
         + s * c / (k2 * k2) * A * A / T * _horner(DQ_COEF, l))
    return q2, w


# --------------------------------------------------------------------------- ERRATA 3
def position_contraction_factor(eta1: float, eta2: float) -> float:
    """ERRATA 3: ``rho1 = 1 - (1 - eta1)(1 + eta2)/2``, the per-iteration factor of the
    passive position error on the true dynamics (q2 advances by ``T (w + dw/2)``)."""
    return 1.0 - (1.0 - eta1) * (1.0 + eta2) / 2.0


def period_ratio(eta1: float, eta2: float) -> float:
    """ERRATA 3: ``T_{k+1} / T_k = rho1 / eta2`` (to leading order)."""
    return position_contraction_factor(eta1, eta2) / eta2


def acceleration_ratio(eta1: float, eta2: float) -> float:
    """ERRATA 3: ratio of the peak ``|a|`` of successive iterations, ``sqrt(eta2) /
    (rho1/eta2)^(3/2)`` (A ~ sqrt(T w), a ~ A / T^2, sin 2q2k -> sin 2q2d)."""
    r = period_ratio(eta1, eta2)
    return math.sqrt(eta2) / r ** 1.5


def eta1_bounds(eta2: float):
    """ERRATA 3: the ``eta1`` interval ``[lo, hi]`` for a given ``eta2``.

    ``hi = (3 eta2 - 1)/(1 + eta2)`` (T_k does not grow, rho1 <= eta2) and
    ``lo = 1 - 2 (1 - eta2^(4/3))/(1 + eta2)`` (accelerations stay bounded,
    rho1/eta2 >= eta2^(1/3)). Empty (lo > hi) or hi <= 0 when eta2 <= 1/3.
    """
    hi = (3.0 * eta2 - 1.0) / (1.0 + eta2)
    lo = 1.0 - 2.0 * (1.0 - eta2 ** (4.0 / 3.0)) / (1.0 + eta2)
    return lo, hi


def check_contraction_rates(eta1: float, eta2: float, rel_tol: float = 1e-9):
    """Problems with a choice of ``(eta1, eta2)``, as a list of messages (empty if fine).

    Paper: ``1 - eta1, 1 - eta2 in (0, 1)`` and ``eta1 < eta2``; the latter is not enough
    on the true dynamics (ERRATA 3): ``eta2 > 1/3`` and ``eta1`` within
    :func:`eta1_bounds`. Every message starts with the name of the parameter to change.
    """
    problems = []
    for name, v in (("eta1", eta1), ("eta2", eta2)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 < v < 1.0):
            problems.append(f"{name} = {v!r} must be in (0, 1) (paper: 1 - {name} in (0, 1))")
    if problems:
        return problems
    if eta2 <= 1.0 / 3.0:
        problems.append(f"eta2 = {eta2} must be > 1/3: otherwise T_k grows for every eta1 "
                        f"> 0 (ERRATA 3: eta1 <= (3 eta2 - 1)/(1 + eta2))")
        return problems
    lo, hi = eta1_bounds(eta2)
    rho1 = position_contraction_factor(eta1, eta2)
    if eta1 > hi * (1.0 + rel_tol):
        problems.append(f"eta1 = {eta1} makes T_k grow by rho1/eta2 = {rho1 / eta2:.3f} per "
                        f"iteration (rho1 = {rho1:.3f}); need eta1 <= (3 eta2 - 1)/(1 + eta2) "
                        f"= {hi:.4f} (ERRATA 3)")
    if eta1 < lo * (1.0 - rel_tol):
        problems.append(f"eta1 = {eta1} makes the accelerations grow by "
                        f"{acceleration_ratio(eta1, eta2):.3f} per iteration (unbounded); "
                        f"need rho1/eta2 >= eta2^(1/3), i.e. eta1 >= {lo:.4f} (ERRATA 3)")
    return problems


def validate_contraction_rates(eta1: float, eta2: float) -> None:
    """Raise ``ValueError`` naming the parameter if :func:`check_contraction_rates` objects."""
    problems = check_contraction_rates(eta1, eta2)
    if problems:
        raise ValueError("; ".join(problems))


# --------------------------------------------------------------------------- regions
def in_contraction_region(q2: float, q2_dot: float, q2d: float) -> bool:
    """The paper's contraction regions, literally (angles not wrapped).

    ``q2' > 0, q2d > q2, q2 in I or III`` or ``q2' < 0, q2d < q2, q2 in II or IV``;
    "q2 in I or III" is ``sin 2q2 > 0``. The law uses the stricter :func:`to_goal_frame`
    test (q2 and q2d in the same open quadrant, modulo 2 pi): q2 moves monotonically
    toward q2d, so the whole way must keep the sign of sin 2q2. ERRATA 4: being inside is
    not enough to start; near the boundary (``sin 2q2 -> 0``) ``A_k`` blows up and the
    first iteration reverses q2', so enter with a margin.
    """
    s2 = math.sin(2.0 * q2)
    return (q2_dot > 0.0 and q2d > q2 and s2 > 0.0) or (q2_dot < 0.0 and q2d < q2 and s2 < 0.0)


def goal_frame(q2d: float):
    """``(S, sigma, phi_d)`` of a passive goal angle.

    ``S = pi round(q2d / pi)`` is the multiple of pi bounding the goal's quadrant (the
    link along the prism), ``sigma = sign(q2d - S)`` the direction the passive joint must
    move in a contraction region, ``phi_d = |q2d - S|`` in [0, pi/2]. In the goal frame
    ``phi = sigma (q2 - S)`` the region is ``0 < phi < phi_d`` with ``sigma q2' > 0``, and
    ``sin 2q2 = sigma sin 2phi``, so every formula reads as in quadrant I. ``sigma = +1``
    when q2d is a multiple of pi.
    """
    S = math.pi * round(q2d / math.pi)
    diff = q2d - S
    sigma = -1.0 if diff < 0.0 else 1.0
    return S, sigma, abs(diff)


def to_goal_frame(q2: float, q2_dot: float, S: float, sigma: float):
    """``(phi, v)``: ``phi = wrap(sigma (q2 - S))`` in (-pi, pi], ``v = sigma q2'``."""
    return wrap_angle(sigma * (q2 - S)), sigma * q2_dot


# --------------------------------------------------------------------------- ERRATA 1
def nilpotent_rhs(zeta, a: float, q2k: float, q2k_dot: float, k2: float,
                  corrected: bool = True):
    """The nilpotent approximation at ``(q_k, q_k')``, returning ``zeta'`` (tuple of 4).

    ``zeta1' = 1, zeta2' = a, zeta3' = -zeta2`` and, corrected by ERRATA 1,
    ``zeta4' = (-k2 q2k'^2 / (4 cos q2k) zeta1^2 - zeta3 / 2) a``. ``corrected=False``
    gives the line as printed (without the factor a), where the input cannot change
    ``zeta4(T)`` for any command of the form (20). In the coordinates ``zeta1 = t,
    zeta2 = q1', zeta3 = -(q1 - q1k)``, ``zeta4 = k2^2 / sin(2 q2k) (q2' - q2k' -
    (sin q2k / k2) q1' - (cos q2k q2k' / k2)(t q1' - (q1 - q1k)))`` (q1k' = 0) the
    corrected line is the expansion of the reduced model to second order.
    """
    z1, z2, z3, _ = zeta
    drift = -k2 * q2k_dot * q2k_dot / (4.0 * math.cos(q2k)) * z1 * z1 - 0.5 * z3
    return (1.0, a, -z2, drift * a if corrected else drift)
