"""Flat outputs of the (XY)_a(RR)_u robot and the maps to and from them (no rclpy).

The linearizing output of Sect. VI-A is the centre of percussion of link 4, eq. (12),

    z = (x, y) + l3 e3 + k4 e4,    e_i = (cos th_i, sin th_i),  n_i = (-sin th_i, cos th_i),

with absolute angles ``th3 = q3``, ``th4 = q3 + q4`` (joint ``q4`` is relative).

Compensator state ("jet coordinates")
-------------------------------------
Eq. (11) implies ``n4 . z'' = 0`` for *any* input (ERRATA 7), so ``z'' = xi1 e4``. We use as
compensator state the acceleration of CP4 along link 4 and its first three derivatives,

    xi = (xi1, xi1', xi1'', xi1''')        (m/s^2, m/s^3, m/s^4, m/s^5).

Writing ``z^(k) = A_k e4 + B_k n4`` and differentiating ``e4' = w4 n4``, ``n4' = -w4 e4``
gives the recursion ``A_{k+1} = A_k' - w4 B_k``, ``B_{k+1} = B_k' + w4 A_k`` from
``A_2 = xi1, B_2 = 0``. With the passive accelerations of eq. (11) under eq. (14)
(ERRATA 6: ``th4'' = -t34 mu``, ``mu = xi1/(k4 - lambda34) + w4^2``) every ``A_k, B_k``
up to ``k = 5`` is a function of ``(th, th', xi)`` only, and ``z^(6)`` is affine in the
two remaining inputs: ``w = xi1''''`` (enters ``A_6`` with gain 1) and ``beta = n3 . a``
(enters ``B_6`` with gain ``psi/l3``, ``psi = mu xi1/c34^2``). The paper's compensator
state (eq. 13) is ``xi_paper_k = A_{k+1} = e4 . z^(k+1)``, k = 1..4; :func:`paper_xi`
converts (both coincide at rest).

Everything runs on plain floats in the 1 kHz hot path (numpy on 2-vectors costs more than
the arithmetic); the same code runs element-wise on numpy arrays for plan sampling.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["XYRRFlatness", "flat_outputs", "state_from_flat_outputs", "sixth_derivative_terms",
           "paper_xi", "xi_from_paper", "centre_of_percussion_4", "FlatnessError"]


class FlatnessError(ValueError):
    """A state where the flatness maps are singular (xi1 = 0, mu = 0 or c34 = 0)."""


def _lib(x):
    return math if isinstance(x, float) else np


class XYRRFlatness:
    """The flatness maps with the paper constants of one model, on floats or arrays.

    Parameters
    ----------
    model : XYRRModel
        Supplies ``l3``, ``k4``, ``lambda34``. The maps are exact only when link 4 is
        hinged at the centre of percussion of link 3 (``model.hinged_at_cp``).

    Notes
    -----
    Methods named ``*_abs`` take *absolute* angles and rates (th3, th4, w3, w4) as separate
    floats (or equal-shaped arrays) and return tuples; they are the hot path.
    """

    def __init__(self, model):
        if not model.hinged_at_cp:
            raise ValueError(f"DFL needs link 4 hinged at the centre of percussion of link 3 "
                             f"(k3 = l3); got k3 = {model.k3:.6g}, l3 = {model.l3:.6g}")
        self.model = model
        self.l3 = float(model.l3)
        self.k4 = float(model.k4)
        self.lam = float(model.lambda34)
        self.kap = self.k4 - self.lam

    # ---------------------------------------------------------------- forward map
    def jet_abs(self, th3, th4, w3, w4, x0, x1, x2, x3):
        """Intermediate quantities of the forward map and of z^(6).

        Returns
        -------
        tuple
            ``(c4, s4, cD, sD, t, sec2, Om, mu, p2, mud, td, p3, A3, A4, A5, B3, B4, B5)``
            where ``D = th3 - th4`` (so ``c34 = cD``), ``t = t34``, ``sec2 = 1/c34^2``,
            ``Om = w3 - w4``, ``p2 = th4''``, ``p3 = th4'''``, ``mud = mu'``, ``td = t34'``.
        """
        lib = _lib(th3)
        kap = self.kap
        c4, s4 = lib.cos(th4), lib.sin(th4)
        D = th3 - th4
        cD, sD = lib.cos(D), lib.sin(D)
        t = sD / cD
        sec2 = 1.0 / (cD * cD)
        Om = w3 - w4
        mu = x0 / kap + w4 * w4
        p2 = -t * mu                         # th4'' under eq. (14) (ERRATA 6)
        mud = x1 / kap + 2.0 * w4 * p2
        td = Om * sec2
        p3 = -(td * mu + t * mud)            # th4'''
        w4sq = w4 * w4
        A3 = x1
        B3 = w4 * x0
        A4 = x2 - w4sq * x0
        B4 = p2 * x0 + 2.0 * w4 * x1
        A5 = x3 - 3.0 * w4 * p2 * x0 - 3.0 * w4sq * x1
        B5 = p3 * x0 + 3.0 * p2 * x1 + 3.0 * w4 * x2 - w4sq * w4 * x0
        return (c4, s4, cD, sD, t, sec2, Om, mu, p2, mud, td, p3, A3, A4, A5, B3, B4, B5)

    def forward_abs(self, x, y, th3, th4, xd, yd, w3, w4, x0, x1, x2, x3):
        """``(theta, theta', xi) -> (z, z', ..., z^(5))`` as 12 floats.

        Returns
        -------
        tuple of 12
            ``(z1, z2, z1', z2', ..., z1^(5), z2^(5))``.
        """
        lib = _lib(th3)
        l3, k4 = self.l3, self.k4
        c3, s3 = lib.cos(th3), lib.sin(th3)
        (c4, s4, _, _, _, _, _, _, _, _, _, _, A3, A4, A5, B3, B4, B5) = self.jet_abs(
            th3, th4, w3, w4, x0, x1, x2, x3)
        return (x + l3 * c3 + k4 * c4, y + l3 * s3 + k4 * s4,
                xd - l3 * w3 * s3 - k4 * w4 * s4, yd + l3 * w3 * c3 + k4 * w4 * c4,
                x0 * c4, x0 * s4,
                A3 * c4 - B3 * s4, A3 * s4 + B3 * c4,
                A4 * c4 - B4 * s4, A4 * s4 + B4 * c4,
                A5 * c4 - B5 * s4, A5 * s4 + B5 * c4)

    def sixth_abs(self, th3, th4, w3, w4, x0, x1, x2, x3, jet=None):
        """Drift of z^(6) in the link-4 frame and the gain of beta.

        ``z^(6) = (A6_0 + w) e4 + (B6_0 + (psi/l3) beta) n4`` where ``w = xi1''''`` is the
        compensator's input and ``beta = n3 . a`` the component of the base acceleration
        across link 3.

        Returns
        -------
        tuple
            ``(A6_0, B6_0, psi)``.
        """
        if jet is None:
            jet = self.jet_abs(th3, th4, w3, w4, x0, x1, x2, x3)
        (c4, s4, cD, sD, t, sec2, Om, mu, p2, mud, td, p3, A3, A4, A5, B3, B4, B5) = jet
        lam, l3, kap = self.lam, self.l3, self.kap
        w4sq = w4 * w4
        # th3'' from the first row of eq. (11) with beta = 0 (beta's share is in psi/l3).
        q3dd0 = -lam * (sD * w4sq + cD * p2) / l3
        tdd0 = sec2 * (q3dd0 - p2 + 2.0 * t * Om * Om)
        mudd = x2 / kap + 2.0 * p2 * p2 + 2.0 * w4 * p3
        p4_0 = -(tdd0 * mu + 2.0 * td * mud + t * mudd)
        A6 = (-3.0 * p2 * p2 * x0 - 3.0 * w4 * p3 * x0 - 9.0 * w4 * p2 * x1
              - 3.0 * w4sq * x2 - w4 * B5)
        B6 = (p4_0 * x0 + 4.0 * p3 * x1 + 6.0 * p2 * x2 + 3.0 * w4 * x3
              - 3.0 * w4sq * p2 * x0 - w4sq * w4 * x1 + w4 * A5)
        psi = mu * x0 * sec2
        return A6, B6, psi

    def alpha_abs(self, cD, w3, w4, x0):
        """``e3 . a`` from eq. (14), first line, with ERRATA 6's ``c34^2``.

        ``alpha = ((k4 - lambda34 c34^2)/(k4 - lambda34) xi1 + k4 w4^2)/c34 + l3 w3^2``.
        """
        return ((self.k4 - self.lam * cD * cD) / self.kap * x0 + self.k4 * w4 * w4) / cD \
            + self.l3 * w3 * w3

    # ---------------------------------------------------------------- inverse map
    def inverse_abs(self, Z, xi1_sign=1.0, c34_sign=1.0):
        """``(z, ..., z^(5)) -> (theta, theta', xi)`` (ERRATA 7).

        Parameters
        ----------
        Z : sequence of 12 floats (or arrays)
            ``(z1, z2, z1', z2', ..., z1^(5), z2^(5))``.
        xi1_sign : float
            +1 or -1: the sign of xi1 (z'' = xi1 e4 fixes th4 only mod pi).
        c34_sign : float
            +1 or -1: the sign of cos(th3 - th4) (tan fixes th3 - th4 only mod pi).

        Returns
        -------
        tuple of 12
            ``(x, y, th3, th4, xd, yd, w3, w4, xi1, xi1', xi1'', xi1''')`` with ``th4`` in
            (-pi, pi] and ``th3 - th4`` in (-pi/2, pi/2) (or shifted by pi if
            ``c34_sign < 0``). Singular states give inf/NaN; callers check regularity.

        Notes
        -----
        ``th3 - th4 = atan(t34)`` with ``t34 = -th4''/mu`` is ERRATA 7's "link 3 is
        parallel to w = z'' - (k4 - lambda34)(th4'' n4 - th4'^2 e4)": that vector equals
        ``(k4 - lambda34) mu e3 / c34``.
        """
        lib = _lib(Z[0])
        l3, k4, kap = self.l3, self.k4, self.kap
        z2x, z2y = Z[4], Z[5]
        th4 = lib.atan2(xi1_sign * z2y, xi1_sign * z2x) if lib is math else \
            np.arctan2(xi1_sign * z2y, xi1_sign * z2x)
        c4, s4 = lib.cos(th4), lib.sin(th4)
        x0 = c4 * z2x + s4 * z2y                          # = xi1_sign |z''|
        A3, B3 = c4 * Z[6] + s4 * Z[7], c4 * Z[7] - s4 * Z[6]
        A4, B4 = c4 * Z[8] + s4 * Z[9], c4 * Z[9] - s4 * Z[8]
        A5, B5 = c4 * Z[10] + s4 * Z[11], c4 * Z[11] - s4 * Z[10]
        x1 = A3
        w4 = B3 / x0
        w4sq = w4 * w4
        x2 = A4 + w4sq * x0
        p2 = (B4 - 2.0 * w4 * x1) / x0                   # th4''
        mu = x0 / kap + w4sq
        t = -p2 / mu                                     # th4'' = -t34 mu
        D = lib.atan(t) if lib is math else np.arctan(t)
        if c34_sign < 0:
            D = D + math.pi
        th3 = th4 + D
        x3 = A5 + 3.0 * w4 * p2 * x0 + 3.0 * w4sq * x1
        p3 = (B5 - 3.0 * p2 * x1 - 3.0 * w4 * x2 + w4sq * w4 * x0) / x0
        mud = x1 / kap + 2.0 * w4 * p2
        td = -(p3 + t * mud) / mu                         # th4''' = -(t' mu + t mu')
        w3 = w4 + td / (1.0 + t * t)
        c3, s3 = lib.cos(th3), lib.sin(th3)
        return (Z[0] - l3 * c3 - k4 * c4, Z[1] - l3 * s3 - k4 * s4, th3, th4,
                Z[2] + l3 * w3 * s3 + k4 * w4 * s4, Z[3] - l3 * w3 * c3 - k4 * w4 * c4,
                w3, w4, x0, x1, x2, x3)

    def xi_from_flat_abs(self, Z, xi1_sign=1.0):
        """Only the compensator state from ``(z'', ..., z^(5))`` (no branch of th3 needed).

        Parameters
        ----------
        Z : sequence of 12 floats (entries 0-3, z and z', are not used).

        Returns
        -------
        tuple of 4 floats
            ``(xi1, xi1', xi1'', xi1''')``.
        """
        z2x, z2y = Z[4], Z[5]
        r = math.sqrt(z2x * z2x + z2y * z2y)
        c4, s4 = xi1_sign * z2x / r, xi1_sign * z2y / r
        x0 = xi1_sign * r
        A3, B3 = c4 * Z[6] + s4 * Z[7], c4 * Z[7] - s4 * Z[6]
        A4, B4 = c4 * Z[8] + s4 * Z[9], c4 * Z[9] - s4 * Z[8]
        A5 = c4 * Z[10] + s4 * Z[11]
        x1 = A3
        w4 = B3 / x0
        p2 = (B4 - 2.0 * w4 * x1) / x0
        return x0, x1, A4 + w4 * w4 * x0, A5 + 3.0 * w4 * p2 * x0 + 3.0 * w4 * w4 * x1

    # ---------------------------------------------------------------- linearizing input
    def input_abs(self, th3, th4, w3, w4, x0, x1, x2, x3, v1, v2):
        """The linearizing input for a desired ``z^(6) = v``.

        Returns
        -------
        tuple
            ``(ax, ay, w, beta, psi, cD)``: base acceleration (m/s^2, world frame), the
            compensator input ``w = xi1''''`` (m/s^6), ``beta = n3 . a``, and the
            regularity quantities psi and c34.
        """
        jet = self.jet_abs(th3, th4, w3, w4, x0, x1, x2, x3)
        c4, s4, cD = jet[0], jet[1], jet[2]
        A6, B6, psi = self.sixth_abs(th3, th4, w3, w4, x0, x1, x2, x3, jet)
        w = c4 * v1 + s4 * v2 - A6
        beta = self.l3 * (c4 * v2 - s4 * v1 - B6) / psi
        alpha = self.alpha_abs(cD, w3, w4, x0)
        lib = _lib(th3)
        c3, s3 = lib.cos(th3), lib.sin(th3)
        return alpha * c3 - beta * s3, alpha * s3 + beta * c3, w, beta, psi, cD


# ---------------------------------------------------------------------- array API
def _abs_args(q, qdot):
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qdot, dtype=float)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[2] + q[3]), float(qd[0]),
            float(qd[1]), float(qd[2]), float(qd[2] + qd[3]))


def centre_of_percussion_4(model, q) -> np.ndarray:
    """Eq. (12): ``z = (x + l3 c3 + k4 c4, y + l3 s3 + k4 s4)`` for joint ``q`` (m)."""
    q = np.asarray(q, dtype=float)
    th3, th4 = q[..., 2], q[..., 2] + q[..., 3]
    return np.stack([q[..., 0] + model.l3 * np.cos(th3) + model.k4 * np.cos(th4),
                     q[..., 1] + model.l3 * np.sin(th3) + model.k4 * np.sin(th4)], axis=-1)


def flat_outputs(model, q, qdot, xi) -> np.ndarray:
    """The map ``(q, qdot, xi) -> (z, z', ..., z^(5))``.

    Parameters
    ----------
    model : XYRRModel
    q, qdot : array_like, shape (4,)
        Joint positions/velocities (q4 relative to link 3).
    xi : array_like, shape (4,)
        Compensator state ``(xi1, xi1', xi1'', xi1''')`` (m/s^2 ... m/s^5).

    Returns
    -------
    ndarray, shape (6, 2)
        Row j is ``z^(j)`` (m/s^j).
    """
    f = XYRRFlatness(model)
    x = [float(v) for v in xi]
    return np.array(f.forward_abs(*_abs_args(q, qdot), *x)).reshape(6, 2)


def sixth_derivative_terms(model, q, qdot, xi):
    """``z^(6) = drift + G @ (w, beta)`` at a state.

    Returns
    -------
    drift : ndarray, shape (2,)
        z^(6) with ``w = beta = 0`` (m/s^6), world frame.
    G : ndarray, shape (2, 2)
        Decoupling matrix ``[e4, (psi/l3) n4]``; singular iff psi = 0 (eq. 17).
    """
    f = XYRRFlatness(model)
    _, _, th3, th4, _, _, w3, w4 = _abs_args(q, qdot)
    x = [float(v) for v in xi]
    A6, B6, psi = f.sixth_abs(th3, th4, w3, w4, *x)
    c4, s4 = math.cos(th4), math.sin(th4)
    drift = np.array([A6 * c4 - B6 * s4, A6 * s4 + B6 * c4])
    G = np.array([[c4, -s4 * psi / f.l3], [s4, c4 * psi / f.l3]])
    return drift, G


def state_from_flat_outputs(model, z, *, xi1_sign=1.0, c34_sign=1.0, q_ref=None):
    """The map ``(z, ..., z^(5)) -> (q, qdot, xi)`` (inverse of :func:`flat_outputs`).

    Parameters
    ----------
    model : XYRRModel
    z : array_like, shape (6, 2)
        ``z^(j)`` in row j.
    xi1_sign, c34_sign : float
        Branches: sign of xi1 and of cos(q4) (ERRATA 7: th4 is known mod pi, th3 - th4 mod pi).
    q_ref : array_like, shape (4,), optional
        If given, the angles are shifted by multiples of 2 pi to be nearest to it.

    Returns
    -------
    q, qdot, xi : ndarray, shapes (4,), (4,), (4,)

    Raises
    ------
    FlatnessError
        If the data are singular (z'' = 0, mu = 0) or the result is not finite.
    """
    Z = [float(v) for v in np.asarray(z, dtype=float).reshape(12)]
    f = XYRRFlatness(model)
    if math.hypot(Z[4], Z[5]) == 0.0:
        raise FlatnessError("z'' = 0: xi1 = 0, the flatness map is singular (eq. 17)")
    with np.errstate(all="ignore"):
        try:
            out = f.inverse_abs(Z, xi1_sign, c34_sign)
        except ZeroDivisionError as exc:
            raise FlatnessError(f"singular flat-output data: {exc}") from None
    if not all(math.isfinite(v) for v in out):
        raise FlatnessError("singular flat-output data (mu = 0 or c34 = 0)")
    x, y, th3, th4, xd, yd, w3, w4 = out[:8]
    q = np.array([x, y, th3, th4 - th3])
    qdot = np.array([xd, yd, w3, w4 - w3])
    if q_ref is not None:
        q_ref = np.asarray(q_ref, dtype=float)
        for i in (2, 3):
            q[i] += 2.0 * math.pi * round((q_ref[i] - q[i]) / (2.0 * math.pi))
    return q, qdot, np.array(out[8:])


def paper_xi(model, q, qdot, xi) -> np.ndarray:
    """Jet coordinates -> the paper's compensator state of eq. (13).

    ``xi_paper = (A2, A3, A4, A5)`` with ``A_k = e4 . z^(k)``; at rest both coincide.
    """
    f = XYRRFlatness(model)
    _, _, th3, th4, _, _, w3, w4 = _abs_args(q, qdot)
    jet = f.jet_abs(th3, th4, w3, w4, *[float(v) for v in xi])
    return np.array([float(xi[0]), jet[12], jet[13], jet[14]])


def xi_from_paper(model, q, qdot, xi_p) -> np.ndarray:
    """Inverse of :func:`paper_xi`: ``xi1' = xi2``, ``xi1'' = xi3 + w4^2 xi1``,
    ``xi1''' = xi4 + 3 w4 th4'' xi1 + 3 w4^2 xi2`` with ``th4'' = -t34 mu``."""
    f = XYRRFlatness(model)
    _, _, th3, th4, _, _, w3, w4 = _abs_args(q, qdot)
    x0, x1, a4, a5 = (float(v) for v in xi_p)
    t = math.tan(th3 - th4)
    p2 = -t * (x0 / f.kap + w4 * w4)
    return np.array([x0, x1, a4 + w4 * w4 * x0, a5 + 3.0 * w4 * p2 * x0 + 3.0 * w4 * w4 * x1])
