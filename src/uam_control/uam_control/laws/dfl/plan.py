"""A planned DFL motion to rest and its evaluation (Sect. VI-A), no rclpy.

Each flat output ``z_i(t)``, ``t in [0, T]``, is a polynomial (degree 11, or more with a shape term); the joint
trajectory, compensator state, input ``a`` and effort follow from the inverse flatness
map (ERRATA 7) and the linearizing input with ``v = z_d^(6)``. Plans are built and checked
by :mod:`.plan_construction` and :mod:`.plan_search`.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, fields

import numpy as np

from .flat_outputs import XYRRFlatness
from .plan_checks import PlanReport

__all__ = ["RestToRestPlan"]

_TWO_PI = 2.0 * math.pi


@dataclass
class RestToRestPlan:
    """A planned motion to rest; build it with :func:`.plan_rest_to_rest` (from rest) or
    :func:`.plan_from_state` (from a moving state).

    Attributes
    ----------
    q_start, q_goal : ndarray, shape (4,)
        Joint start and rest goal configurations (m, m, rad, rad; q4 relative).
    duration : float
        T (s).
    xi_start, xi_goal : ndarray, shape (4,)
        Compensator values at 0 and T.
    coefficients : ndarray, shape (2, n)
        ``z_i(t) = sum_k coefficients[i, k] (t/T)^k``: n = 12 for the boundary conditions
        alone, more with a shape term (:func:`.plan_construction.construct_plan`).
    xi1_sign, c34_sign : float
        Branches of the inverse flatness map along the plan (+-1).
    report : PlanReport or None
        Checks and sizes measured on the grid; None until the plan is checked.
    qdot_start : ndarray, shape (4,)
        Joint velocities at t = 0 (zero for a rest-to-rest plan; ``None`` means zero).
    shape_terms : ndarray, shape (2, m), or None
        The shape terms the path was built with (m; None: none), part of
        ``coefficients`` (:func:`.plan_construction.shape_polynomial`).
    """

    model: object
    q_start: np.ndarray
    q_goal: np.ndarray
    duration: float
    xi_start: np.ndarray
    xi_goal: np.ndarray
    coefficients: np.ndarray
    xi1_sign: float
    c34_sign: float
    report: PlanReport | None = None
    qdot_start: np.ndarray | None = None
    shape_terms: np.ndarray | None = None

    def __post_init__(self):
        self.qdot_start = (np.zeros(4) if self.qdot_start is None
                           else np.asarray(self.qdot_start, dtype=float).reshape(4))
        self._flat = XYRRFlatness(self.model)
        T = float(self.duration)
        n = self.coefficients.shape[1]
        # Derivative coefficients in *time* (already divided by T^j), highest power first,
        # as plain floats: Horner on lists is the cheapest evaluation in the hot path.
        self._horner = []
        for i in range(2):
            rows = []
            c = [float(v) for v in self.coefficients[i]]
            for j in range(7):
                scale = T ** (-j)
                d = [c[k] * math.perm(k, j) * scale for k in range(j, n)]
                rows.append(d[::-1])
            self._horner.append(rows)
        # The same as one matrix: row k holds the s^k coefficients of the 14 outputs
        # z_i^(j) (column 2 j + i), for evaluating several times with one product.
        P = np.zeros((n, 14))
        for i in range(2):
            for j in range(7):
                d = self._horner[i][j][::-1]
                P[:len(d), 2 * j + i] = d
        self._P = P
        self._powers = np.arange(float(n))
        self._grid_t: list = []
        self._grid_th4: list = []

    @property
    def flatness(self) -> XYRRFlatness:
        """The flatness maps of the plan's model."""
        return self._flat

    def anchor_angles(self, t, th4) -> None:
        """Anchor later evaluations of th4 (atan2, mod 2 pi) to a checked grid.

        Parameters
        ----------
        t : array_like, shape (N,)
            Increasing plan times (s).
        th4 : array_like, shape (N,)
            Absolute angle of link 4 there (rad), continuous from ``q_start``.
        """
        self._grid_t = [float(v) for v in t]
        self._grid_th4 = [float(v) for v in th4]

    # ---------------------------------------------------------------- flat outputs
    def flat_scalar(self, t: float, clamp: bool = True):
        """``z_d^(j)(t)``, j = 0..6, as 14 floats ``(z1, z2, z1', z2', ..., z1^(6), z2^(6))``.

        ``t`` is clamped to ``[0, T]`` unless ``clamp`` is False (then the polynomials
        are extrapolated, which the tracking law's one-period prediction uses when T is
        not a multiple of its period).
        """
        T = self.duration
        if clamp:
            s = 0.0 if t <= 0.0 else (1.0 if t >= T else t / T)
        else:
            s = t / T
        out = [0.0] * 14
        for i in range(2):
            rows = self._horner[i]
            for j in range(7):
                acc = 0.0
                for c in rows[j]:
                    acc = acc * s + c
                out[2 * j + i] = acc
        return out

    def flat_rows(self, t) -> np.ndarray:
        """``z_d^(j)`` at a few times, *extrapolated* outside [0, T] (hot path).

        Parameters
        ----------
        t : array_like, shape (K,)

        Returns
        -------
        ndarray, shape (K, 14)
            Row k is ``(z1, z2, z1', z2', ..., z1^(6), z2^(6))`` at ``t[k]``.
        """
        s = np.asarray(t, dtype=float) / self.duration
        return np.power.outer(s, self._powers) @ self._P

    def flat(self, t) -> np.ndarray:
        """``z_d^(j)(t)`` for an array of times.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times (s), clamped to ``[0, T]``.

        Returns
        -------
        ndarray, shape (N, 7, 2)
            ``[k, j, i]`` is the j-th derivative of output i at ``t[k]``.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.clip(t / self.duration, 0.0, 1.0)
        out = np.empty((t.size, 7, 2))
        for i in range(2):
            for j in range(7):
                out[:, j, i] = np.polyval(self._horner[i][j], s)
        return out

    # ---------------------------------------------------------------- states and inputs
    def sample(self, t) -> dict:
        """Everything the plan implies, at an array of times (for checks and plots).

        Parameters
        ----------
        t : array_like, shape (N,)
            Times in ``[0, T]`` (s), any order and density.

        Returns
        -------
        dict of ndarray
            ``t`` (N,); ``z`` (N, 7, 2) flat outputs and derivatives; ``q``, ``qdot``
            (N, 4) joint coordinates, angles continuous and starting at ``q_start``;
            ``xi`` (N, 4) compensator state; ``a`` (N, 2) base acceleration (m/s^2);
            ``tau`` (N, 4) PFL effort (N) with the controller's model; ``c34`` (N,),
            ``psi`` (N,) regularity quantities.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        Z = self.flat(t)
        cols = [Z[:, j, i] for j in range(6) for i in range(2)]
        f = self._flat
        with np.errstate(all="ignore"):
            x, y, th3, th4, xd, yd, w3, w4, x0, x1, x2, x3 = f.inverse_abs(
                cols, self.xi1_sign, self.c34_sign)
            ax, ay, _, _, psi, cD = f.input_abs(th3, th4, w3, w4, x0, x1, x2, x3,
                                               Z[:, 6, 0], Z[:, 6, 1])
        # atan2 gives th4 mod 2 pi. A planned motion is anchored to the dense check grid
        # (any sample times work); while planning, the grid itself is unwrapped and anchored
        # to the start. th3 - th4 is continuous by construction (atan branch).
        D = th3 - th4
        if self._grid_t:
            ref = np.interp(t, self._grid_t, self._grid_th4)
            th4 = th4 + _TWO_PI * np.round((ref - th4) / _TWO_PI)
        else:
            th4 = np.unwrap(th4)
            th4s = self.q_start[2] + self.q_start[3]
            th4 = th4 + _TWO_PI * np.round((th4s - th4[0]) / _TWO_PI)
        th3 = th4 + D
        q = np.stack([x, y, th3, th4 - th3], axis=1)
        qdot = np.stack([xd, yd, w3, w4 - w3], axis=1)
        tx, ty = self.model.pfl_effort_xy(q[:, 2], q[:, 3], qdot[:, 0], qdot[:, 1],
                                          qdot[:, 2], qdot[:, 3], ax, ay)
        tau = np.stack([tx, ty, np.zeros_like(tx), np.zeros_like(tx)], axis=1)
        return dict(t=t, z=Z, q=q, qdot=qdot, xi=np.stack([x0, x1, x2, x3], axis=1),
                    a=np.stack([ax, ay], axis=1), tau=tau, c34=cD, psi=psi)

    def _th4_near(self, t: float, th4_raw: float) -> float:
        """Shift a raw atan2 angle by 2 pi k to the unwrapped grid value nearest t."""
        g = self._grid_t
        if not g:
            return th4_raw
        k = bisect.bisect_left(g, t)
        k = min(max(k, 0), len(g) - 1)
        ref = self._grid_th4[k]
        return th4_raw + _TWO_PI * round((ref - th4_raw) / _TWO_PI)

    def reference_scalar(self, t: float, Zd=None):
        """Plan joint position and velocity at one time (no input), fast path.

        Returns
        -------
        tuple
            ``(q, qdot)``: lists of 4 floats, angles continuous with the plan grid.
        """
        if Zd is None:
            Zd = self.flat_scalar(t)
        x, y, th3, th4, xd, yd, w3, w4 = self._flat.inverse_abs(
            Zd[:12], self.xi1_sign, self.c34_sign)[:8]
        th4c = self._th4_near(t, th4)
        th3 = th3 + (th4c - th4)
        return [x, y, th3, th4c - th3], [xd, yd, w3, w4 - w3]

    def state_scalar(self, t: float, Zd=None):
        """Plan state at one time, fast path.

        Parameters
        ----------
        t : float
            Plan time (s), clamped to [0, T].
        Zd : sequence of 14 floats, optional
            ``flat_scalar(t)`` if already computed.

        Returns
        -------
        tuple
            ``(q, qdot, xi, a)``: lists of 4, 4, 4 and 2 floats (joint coordinates;
            angles continuous with the plan grid).
        """
        if Zd is None:
            Zd = self.flat_scalar(t)
        f = self._flat
        x, y, th3, th4, xd, yd, w3, w4, x0, x1, x2, x3 = f.inverse_abs(
            Zd[:12], self.xi1_sign, self.c34_sign)
        th4c = self._th4_near(t, th4)
        th3 = th3 + (th4c - th4)
        ax, ay, _, _, _, _ = f.input_abs(th3, th4c, w3, w4, x0, x1, x2, x3, Zd[12], Zd[13])
        return ([x, y, th3, th4c - th3], [xd, yd, w3, w4 - w3], [x0, x1, x2, x3], [ax, ay])

    def state(self, t: float):
        """Plan state at one time as arrays.

        Returns
        -------
        q, qdot, xi : ndarray, shape (4,)
        a : ndarray, shape (2,)
            Base acceleration of the plan (m/s^2).
        """
        q, qd, xi, a = self.state_scalar(float(t))
        return np.array(q), np.array(qd), np.array(xi), np.array(a)

    def effort(self, t: float) -> np.ndarray:
        """PFL effort of the plan at time t (N), shape (4,), zero on passive joints."""
        q, qd, _, a = self.state_scalar(float(t))
        tx, ty = self.model.pfl_effort_xy(q[2], q[3], qd[0], qd[1], qd[2], qd[3], a[0], a[1])
        return np.array([tx, ty, 0.0, 0.0])

    def summary(self) -> str:
        """One line per reported quantity (for logs and reports)."""
        if self.report is None:
            return ""
        return "\n".join(f"{f.name}: {getattr(self.report, f.name)}"
                         for f in fields(self.report))
