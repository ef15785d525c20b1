"""Linearizing dynamic compensators of the (XY)_a(RR)_u robot, eqs. (13)-(15) (no rclpy).

Two implementations of the same compensator:

:class:`JetCompensator` (used by the tracking law)
    State ``xi = (xi1, xi1', xi1'', xi1''')``, a chain of four integrators
    ``xi' = (xi1', xi1'', xi1''', w)``. For a desired ``z^(6) = v`` the inputs
    ``w`` and ``beta = n3 . a`` solve ``z^(6) = (A6_0 + w) e4 + (B6_0 + psi/l3 beta) n4``
    (see :mod:`.flat_outputs`), and ``a = R(q3) (alpha, beta)`` with ``alpha`` from
    eq. (14) corrected by ERRATA 6 (``c34^2``). It is the paper's compensator in other
    coordinates: the paper's ``xi_k`` are ``e4 . z^(k+1)`` (see ``paper_xi``), its
    ``u1 = e4 . v`` and its ``u2 = beta``.

:class:`PaperCompensator`
    Eqs. (13), (14), (15) literally, in the paper's state ``xi_paper``, with the
    time derivatives ``phi'`` and ``psi'`` of (15b) expanded along the closed loop. The
    flag ``corrected`` selects ERRATA 6's ``c34^2`` (True) or the printed ``c34`` (False),
    so tests can show that only the corrected one linearizes.

Both take *joint* coordinates (q4 relative); they convert to absolute angles inside.
"""

from __future__ import annotations

import math

import numpy as np

from .flat_outputs import XYRRFlatness

__all__ = ["JetCompensator", "PaperCompensator"]


def _abs(q, qdot):
    return (float(q[2]), float(q[2]) + float(q[3]), float(qdot[2]),
            float(qdot[2]) + float(qdot[3]))


class JetCompensator:
    """Dynamic compensator in jet coordinates (exact equivalent of eqs. 13-15).

    Parameters
    ----------
    model : XYRRModel
    """

    def __init__(self, model):
        self.flat = XYRRFlatness(model)

    def output(self, q, qdot, xi, v):
        """Compensator output and state derivative for the new input ``v``.

        Parameters
        ----------
        q, qdot : array_like, shape (4,)
            Joint positions and velocities.
        xi : array_like, shape (4,)
            ``(xi1, xi1', xi1'', xi1''')``.
        v : array_like, shape (2,)
            Desired ``z^(6)`` (m/s^6).

        Returns
        -------
        a : ndarray, shape (2,)
            Base acceleration ``(a_x, a_y)`` (m/s^2) for PFL.
        xi_dot : ndarray, shape (4,)
            ``(xi1', xi1'', xi1''', w)``.
        """
        th3, th4, w3, w4 = _abs(q, qdot)
        x = [float(c) for c in xi]
        ax, ay, w, _, _, _ = self.flat.input_abs(th3, th4, w3, w4, *x, float(v[0]),
                                                  float(v[1]))
        return np.array([ax, ay]), np.array([x[1], x[2], x[3], w])


class PaperCompensator:
    """Eqs. (13)-(15) as printed, with ERRATA 6 optionally applied to eq. (14).

    Parameters
    ----------
    model : XYRRModel
    corrected : bool
        True: first line of (14) uses ``(k4 - lambda34 c34^2)`` (ERRATA 6). False: the
        printed ``(k4 - lambda34 c34)``.
    """

    def __init__(self, model, corrected: bool = True):
        self.l3 = float(model.l3)
        self.k4 = float(model.k4)
        self.lam = float(model.lambda34)
        self.kap = self.k4 - self.lam
        self.corrected = bool(corrected)

    def output(self, q, qdot, xi_p, v):
        """State derivative (13) and output (14)-(15) of the paper's compensator.

        Parameters
        ----------
        q, qdot : array_like, shape (4,)
            Joint positions and velocities (converted to absolute angles inside).
        xi_p : array_like, shape (4,)
            The paper's state ``(xi1, xi2, xi3, xi4)``.
        v : array_like, shape (2,)
            New input.

        Returns
        -------
        a : ndarray, shape (2,)
            ``(a_x, a_y)`` of eq. (14).
        xi_dot : ndarray, shape (4,)
            Eq. (13).
        """
        q3, q4, w3, w4 = _abs(q, qdot)
        x1, x2, x3, x4 = (float(c) for c in xi_p)
        v1, v2 = float(v[0]), float(v[1])
        l3, k4, lam, kap = self.l3, self.k4, self.lam, self.kap
        c3, s3, c4, s4 = math.cos(q3), math.sin(q3), math.cos(q4), math.sin(q4)
        c34, s34 = math.cos(q3 - q4), math.sin(q3 - q4)
        t34 = s34 / c34
        Om = w3 - w4
        mu = x1 / kap + w4 * w4
        psi = mu * x1 / c34 ** 2
        # Along the closed loop th4'' = -t34 mu (a consequence of eq. 14 corrected); the
        # time derivatives below use it, as the paper's derivation does.
        w4d = -t34 * mu
        t34d = Om / c34 ** 2
        x1d = x2
        x2d = x3 + w4 * w4 * x1                                   # (13b)
        x3d = x4 + 2.0 * w4 * w4 * x2 - mu * t34 * w4 * x1        # (13c)
        mud = x2 / kap + 2.0 * w4 * w4d
        phi = 2.0 * w4 ** 3 * x1 - 3.0 * t34 * mu * x2 + 3.0 * w4 * x3 - t34 * x1 * mud
        # phi' and psi' (needed in 15b), expanded by the chain rule.
        w4dd = -(t34d * mu + t34 * mud)
        mudd = x2d / kap + 2.0 * w4d * w4d + 2.0 * w4 * w4dd
        phid = (6.0 * w4 * w4 * w4d * x1 + 2.0 * w4 ** 3 * x1d
                - 3.0 * (t34d * mu * x2 + t34 * mud * x2 + t34 * mu * x2d)
                + 3.0 * (w4d * x3 + w4 * x3d)
                - (t34d * x1 * mud + t34 * x1d * mud + t34 * x1 * mudd))
        sec2 = 1.0 / c34 ** 2
        psid = (mud * x1 + mu * x1d) * sec2 + mu * x1 * 2.0 * t34 * t34d   # (sec2)' = 2 t34 t34'
        delta = t34 * ((l3 + lam * c34) / (l3 * kap) * x1 + w4 * w4)
        u1 = c4 * v1 + s4 * v2                                    # (15a)
        u2 = l3 / psi * (c4 * v2 - s4 * v1 - w4 * x4 + Om * psid - phid + psi * delta)
        x4d = u1 + phi * w4 - psi * Om * w4                       # (13d)
        cc = c34 * c34 if self.corrected else c34
        alpha = ((k4 - lam * cc) / kap * x1 + k4 * w4 * w4) / c34 + l3 * w3 * w3   # (14)
        a = np.array([c3 * alpha - s3 * u2, s3 * alpha + c3 * u2])
        return a, np.array([x1d, x2d, x3d, x4d])
