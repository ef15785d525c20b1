"""Flatness maps and linearizing compensator of the (XY)_a (nR)_u CP-hinged chain (no rclpy).

The robot: two actuated world-axis slides ``x, y`` carry the hinge ``h_0`` of passive link
0; passive link ``i + 1`` is hinged at the centre of percussion (CP) of link ``i``,
``k_i = (I_i + m_i d_i^2)/(m_i d_i)``; the flat output ``z`` is the CP of the last link
``n - 1``. Joint ``q[2 + i]`` is link i's angle relative to link i - 1 (absolute angle
``th_i = q[2] + ... + q[2 + i]``). Link indices here are 0-based: link ``i`` is the body of
joint ``q[2 + i]`` (the paper's link ``i + 3``). See ``docs/dfl_chains.md`` for the
derivation; in short, with ``e_i = (cos th_i, sin th_i)``, ``n_i = (-sin th_i, cos th_i)``:

* ``h_n := z``, ``F_n := 0`` and, for ``i = n-1, ..., 0``,
  ``u_i = h_{i+1}'' - g + kappa_i F_{i+1}`` (``kappa_i = k_i/(m_i d_i)``) is parallel to
  ``e_i`` (the CP lemma), ``s_i = e_i . u_i``, ``th_i = angle(sigma_i u_i)``,
  ``h_i = h_{i+1} - k_i e_i``, ``c_i = h_{i+1} - (k_i - d_i) e_i`` (centre of mass),
  ``F_i = m_i (c_i'' - g) + F_{i+1}`` (the force link i's hinge transmits).
* ``h_0 = (x + l_x + l_y, y)`` (carriage lengths, normally 0), and the slides need
  ``tau_x = (m_x + m_y)(x'' - g_x) + F_0x + b_x x'``, ``tau_y = m_y (y'' - g_y) + F_0y + b_y y'``.

Each level costs two derivatives: ``(q, q')`` needs ``z, ..., z^(2n+1)``, forces ``z^(2n+2)``.

Compensator state
-----------------
``xi = (s, s', ..., s^(2n-1))`` with ``s = s_{n-1} = e_{n-1} . (z'' - g)`` the signed
magnitude of the last link's parallel vector (for n = 2 without gravity, the paper's
``xi1 = |z''|`` in the coordinates of :class:`.compensator.JetCompensator`). Its input is
``w = s^(2n)``; the other input is ``p = th_0''``. ``z^(2n+2)`` is affine in them:
``z^(2n+2) = D + w e_{n-1} + gamma p n_{n-1}``,
``gamma = s_{n-1} prod_{i<n-1} s_i / (Q_i cos(th_{i+1} - th_i))`` with
``Q_i = -(k_{i+1} + kappa_i m_{i+1} (k_{i+1} - d_{i+1})) < 0``.

Implementation
--------------
All time functions are truncated Taylor jets (coefficient ``a_k = f^(k)/k!``) with the
elementary operations below, so one code serves every n. The jet -> state map runs the
recursion above top-down. The state -> jet map solves the same recursion for the unknown
Taylor coefficients of the angles: the ``r``-th coefficient of ``n_i . u_i = 0`` is affine in
``th_{i+1}``'s coefficient ``r + 2`` with the slope ``Q_i cos(th_{i+1} - th_i) (r+2)(r+1)``
and involves only lower coefficients otherwise. Jets carry leading batch axes (``...``):
the same functions sample a whole plan at once.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from uam_control.models.planar_chain import PlanarChainModel

__all__ = ["ChainFlatness", "ChainState", "CP_TOLERANCE"]

#: Relative tolerance of "link i + 1 is hinged at the CP of link i" (``l_i`` vs ``k_i``).
CP_TOLERANCE = 1e-9


# --------------------------------------------------------------------- Taylor jets
_FACT = np.array([math.factorial(k) for k in range(40)], dtype=float)


# A jet is the array of Taylor coefficients a_k = f^(k)(0)/k! along its last axis; planar
# vectors are complex numbers (x + i y), so e_i = exp(i th_i), n_i = i e_i,
# a . b = Re(conj(a) b) and a x b = Im(conj(a) b).
@lru_cache(maxsize=None)
def _selection(length: int) -> np.ndarray:
    """``S`` with ``outer(a, b).ravel() @ S`` the truncated Cauchy product, (L*L, L)."""
    sel = np.zeros((length * length, length))
    for i in range(length):
        for j in range(length - i):
            sel[i * length + j, i + j] = 1.0
    return sel


def _mul(a, b):
    """Truncated product of jets ``(..., L)`` (broadcast), same length."""
    length = a.shape[-1]
    if a.ndim == 1 and b.ndim == 1:
        return np.convolve(a, b)[:length]
    outer = a[..., :, None] * b[..., None, :]
    return outer.reshape(outer.shape[:-2] + (length * length,)) @ _selection(length)


_RAMP = np.arange(1.0, 41.0)                     # k + 1
_RAMP2 = _RAMP[1:] * _RAMP[:-1]                   # (k + 2)(k + 1)


def _d1(a):
    """Jet of the derivative: one coefficient shorter."""
    return a[..., 1:] * _RAMP[:a.shape[-1] - 1]


def _d2(a):
    """Jet of the second derivative: two coefficients shorter."""
    return a[..., 2:] * _RAMP2[:a.shape[-1] - 2]


def _div(a, b):
    """``a / b`` for jets of equal length (``b[..., 0] != 0``)."""
    if a.ndim == 1 and b.ndim == 1:
        # Plain Python is ~3x faster than numpy on these few coefficients (hot path).
        al, bl, c = a.tolist(), b.tolist(), []
        for k in range(len(al)):
            acc = al[k]
            for j in range(1, k + 1):
                acc -= bl[j] * c[k - j]
            c.append(acc / bl[0])
        return np.array(c)
    c = np.zeros(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    for k in range(c.shape[-1]):
        acc = a[..., k] - np.einsum("...j,...j->...", b[..., 1:k + 1], c[..., k - 1::-1][..., :k])
        c[..., k] = acc / b[..., 0]
    return c


def _expi(th):
    """Jet of ``exp(i th)`` (from ``E' = i th' E``)."""
    if th.ndim == 1:
        t = th.tolist()
        jt = [1j * j * t[j] for j in range(len(t))]
        out = [cmath.exp(1j * t[0])]
        for k in range(1, len(t)):
            acc = 0j
            for j in range(1, k + 1):
                acc += jt[j] * out[k - j]
            out.append(acc / k)
        return np.array(out)
    out = np.zeros(th.shape, dtype=complex)
    out[..., 0] = np.exp(1j * th[..., 0])
    jt = 1j * th * np.arange(th.shape[-1])        # coefficients of t (i th)'
    for k in range(1, th.shape[-1]):
        out[..., k] = np.einsum("...j,...j->...", jt[..., 1:k + 1], out[..., k - 1::-1]) / k
    return out


def _angle(u):
    """Jet of the angle of a complex jet ``u``: ``th' = Im(u'/u)``."""
    th = np.zeros(u.shape)
    th[..., 0] = np.angle(u[..., 0])
    if u.shape[-1] > 1:
        th[..., 1:] = _div(_d1(u), u[..., :-1]).imag / np.arange(1, u.shape[-1])
    return th


def _to_complex(jet):
    """Rows ``(..., L, 2)`` of derivatives -> complex Taylor jet ``(..., L)``."""
    return (jet[..., 0] + 1j * jet[..., 1]) / _FACT[:jet.shape[-2]]


def _to_rows(z):
    """Complex Taylor jet ``(..., L)`` -> rows of derivatives ``(..., L, 2)``."""
    d = z * _FACT[:z.shape[-1]]
    return np.stack([d.real, d.imag], axis=-1)


@dataclass(frozen=True)
class ChainState:
    """The robot state that a flat-output jet determines (:meth:`ChainFlatness.state_from_jet`).

    Every array has the jet's leading batch axes ``...``.

    Attributes
    ----------
    q, qdot, qddot : ndarray, shape (..., n + 2)
        Joints ``(x, y, q3, ..., q_{n+2})`` (m, rad; relative angles), rates, accelerations.
    force : ndarray, shape (..., 2)
        Actuator forces ``(tau_x, tau_y)``, N.
    xi : ndarray, shape (..., 2n)
        Compensator state ``(s, s', ..., s^(2n-1))`` (m/s^2 ... m/s^(2n+1)).
    xi_dot : ndarray, shape (..., 2n)
        Its rate ``(s', ..., s^(2n))``; the last entry is the compensator input ``w``.
    magnitudes : ndarray, shape (..., n)
        ``s_i = e_i . u_i`` per link (N/kg = m/s^2 scaled per level); regular iff all
        nonzero (and of the branch's sign).
    cosines : ndarray, shape (..., n - 1)
        ``cos(th_{i+1} - th_i) = cos q[3 + i]``; the state -> jet map divides by them.
    """

    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    force: np.ndarray
    xi: np.ndarray
    xi_dot: np.ndarray
    magnitudes: np.ndarray
    cosines: np.ndarray


class ChainFlatness:
    """The flat maps of one (XY)_a (nR)_u CP-hinged chain (any n >= 1, any in-plane gravity).

    Parameters
    ----------
    mass, com, inertia : array_like, shape (n,)
        Passive link ``i``: mass (kg), hinge to centre of mass (m, > 0), centroidal inertia
        (kg m^2).
    carriage_mass : (float, float)
        ``(m_x, m_y)``: the body moved by x only and the one moved by x and y (kg).
    carriage_offset : float
        ``l_x + l_y``: x distance from the slides' origin to link 0's hinge (m).
    friction : (float, float)
        Viscous friction of the slides (N s/m); the passive hinges must be frictionless.
    gravity : array_like, shape (2,)
        In the plane (m/s^2).
    model : PlanarChainModel, optional
        The full model of the same robot (PFL of the hold phases, tests).
    """

    def __init__(self, mass, com, inertia, carriage_mass=(0.0, 0.0), carriage_offset=0.0,
                 friction=(0.0, 0.0), gravity=(0.0, 0.0), model=None):
        self.m = np.array(mass, dtype=float).reshape(-1)
        self.d = np.array(com, dtype=float).reshape(-1)
        self.inertia = np.array(inertia, dtype=float).reshape(-1)
        n = self.m.size
        if n < 1 or self.d.shape != (n,) or self.inertia.shape != (n,):
            raise ValueError(f"mass, com, inertia: need n >= 1 equal-length lists, got "
                             f"{self.m.size}, {self.d.size}, {self.inertia.size}")
        if not (np.all(self.m > 0) and np.all(self.d > 0) and np.all(self.inertia >= 0)):
            raise ValueError("link_mass, link_com, link_inertia: passive links need m > 0, "
                             "d > 0 and I >= 0")
        self.n = n
        self.k = (self.inertia + self.m * self.d ** 2) / (self.m * self.d)   # CP distances
        self.kappa = self.k / (self.m * self.d)
        # Q_i: coefficient of th_{i+1}'' n_{i+1} in u_i (negative since k > d > 0).
        self.Q = -(self.k[1:] + self.kappa[:-1] * self.m[1:] * (self.k[1:] - self.d[1:]))
        self.carriage_mass = tuple(float(v) for v in carriage_mass)
        self.carriage_offset = float(carriage_offset)
        self.friction = tuple(float(v) for v in friction)
        self.g = np.array(gravity, dtype=float).reshape(2)
        self.gc = complex(self.g[0], self.g[1])
        self.model = model

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_spec(cls, spec) -> "ChainFlatness":
        """The maps of a :class:`~uam_common.robot_spec.RobotSpec`.

        Raises
        ------
        ValueError
            Naming the field when the robot is not ``slide_x, slide_y`` (actuated) followed
            by ``n >= 1`` passive hinges, each hinged at the previous link's CP, with
            frictionless hinges.
        """
        types = tuple(spec.joint_types)
        n = len(types) - 2
        if n < 1 or types[:2] != ("slide_x", "slide_y") or any(t != "hinge" for t in types[2:]):
            raise ValueError(f"joint_types: the chain must be slide_x, slide_y, then n >= 1 "
                             f"hinges ((XY)_a (nR)_u); got {list(types)}")
        act = [bool(a) for a in spec.actuated]
        if act != [True, True] + [False] * n:
            raise ValueError(f"actuated: the slides must be actuated and the hinges passive; "
                             f"got {act}")
        fr = np.asarray(spec.viscous_friction, dtype=float)
        if np.any(fr[2:] != 0.0):
            raise ValueError(f"viscous_friction: the passive hinges must be frictionless for "
                             f"the CP lemma; got {fr[2:].tolist()}")
        m, d, inertia = (np.asarray(a, dtype=float)[2:] for a in
                         (spec.link_mass, spec.link_com, spec.link_inertia))
        if np.any(d <= 0.0) or np.any(m <= 0.0):
            raise ValueError(f"link_com: passive links need their centre of mass off the "
                             f"hinge (d > 0); got {d.tolist()}")
        k = (inertia + m * d ** 2) / (m * d)
        length = np.asarray(spec.link_length, dtype=float)
        for i in range(n - 1):
            if abs(length[2 + i] - k[i]) > CP_TOLERANCE * k[i]:
                raise ValueError(
                    f"link_length: joint '{spec.joint_names[3 + i]}' must sit at the centre "
                    f"of percussion of '{spec.joint_names[2 + i]}' (k = {k[i]:.12g} m), but "
                    f"link_length[{2 + i}] = {length[2 + i]:.12g} m")
        return cls(m, d, inertia, carriage_mass=(spec.link_mass[0], spec.link_mass[1]),
                   carriage_offset=float(length[0] + length[1]), friction=(fr[0], fr[1]),
                   gravity=spec.gravity, model=PlanarChainModel.from_spec(spec))

    # ------------------------------------------------------------------ shared recursion
    def _descend(self, z, th=None, sigma=None, lowest=0):
        """Top-down recursion from the flat output ``z`` to link ``lowest``.

        Parameters
        ----------
        z : ndarray, complex, shape (..., L)
            Taylor coefficients of the flat output.
        th : list of n ndarrays (..., >= L), optional
            Known angle jets (state -> jet); then every level keeps length L. Without it
            (jet -> state) ``th_i = angle(sigma_i u_i)`` and each level is two shorter.
        sigma : sequence of n floats
            Branches (only without ``th``).

        Returns
        -------
        dict
            ``th, e, u`` (lists indexed by link, None below ``lowest``), ``h`` and ``F``
            (hinge of link ``lowest`` and the force it transmits).
        """
        n = self.n
        h = z
        F = np.zeros(z.shape[:-1] + (z.shape[-1] - 2,), dtype=complex)
        out = {"th": [None] * n, "e": [None] * n, "u": [None] * n}
        for i in range(n - 1, lowest - 1, -1):
            u = _d2(h) + self.kappa[i] * F
            u[..., 0] -= self.gc
            ti = _angle(sigma[i] * u) if th is None else th[i][..., :h.shape[-1]]
            e = _expi(ti)
            li = ti.shape[-1]
            top = h[..., :li]
            com = top - (self.k[i] - self.d[i]) * e
            h = top - self.k[i] * e
            Fi = self.m[i] * _d2(com)
            Fi[..., 0] -= self.m[i] * self.gc
            F = Fi + F[..., :li - 2]
            out["th"][i], out["e"][i], out["u"][i] = ti, e, u
        out["h"], out["F"] = h, F
        return out

    def _forces(self, h0, F0):
        """Slide forces (N) from the carriage point's jet (>= 3 coefficients) and ``F_0``."""
        mx, my = self.carriage_mass
        acc = 2.0 * h0[..., 2]
        vel = h0[..., 1]
        tx = (mx + my) * (acc.real - self.g[0]) + F0[..., 0].real + self.friction[0] * vel.real
        ty = my * (acc.imag - self.g[1]) + F0[..., 0].imag + self.friction[1] * vel.imag
        return np.stack([tx, ty], axis=-1)

    @staticmethod
    def _magnitudes(out, lowest=0):
        """``s_i = e_i . u_i`` at the expansion point, shape (..., n - lowest)."""
        n = len(out["u"])
        return np.stack([(np.conj(out["e"][i][..., 0]) * out["u"][i][..., 0]).real
                         for i in range(lowest, n)], axis=-1)

    # ------------------------------------------------------------------ jet -> state
    def state_from_jet(self, jet, branches, q_ref=None) -> ChainState:
        """``(z, z', ..., z^(2n+2)) -> (q, q', q'', forces, xi)``.

        Parameters
        ----------
        jet : array_like, shape (..., 2n + 3, 2)
            Row j is ``z^(j)`` (m/s^j), world frame.
        branches : sequence of n floats (+1 or -1)
            ``sigma_i``: the sign of ``s_i`` (link i points along ``sigma_i u_i``).
        q_ref : array_like, shape (..., n + 2), optional
            Angles are shifted by multiples of 2 pi to be nearest to it (else in (-pi, pi]).

        Returns
        -------
        ChainState

        Raises
        ------
        ValueError
            ``jet`` of the wrong shape or not finite, ``branches`` not n signs. A singular jet
            (some ``u_i = 0``) gives non-finite entries; callers check ``magnitudes``.
        """
        jet = np.asarray(jet, dtype=float)
        n = self.n
        if jet.shape[-2:] != (2 * n + 3, 2):
            raise ValueError(f"jet: expected shape (..., {2 * n + 3}, 2) (z..z^({2 * n + 2})), "
                             f"got {jet.shape}")
        if not np.all(np.isfinite(jet)):
            raise ValueError("jet: must be finite")
        sigma = self._check_branches(branches)
        with np.errstate(all="ignore"):
            out = self._descend(_to_complex(jet), sigma=sigma)
        th = np.stack([t[..., :3] for t in out["th"]], axis=-2)      # (..., n, 3)
        h0 = out["h"]
        q = np.concatenate([np.stack([h0[..., 0].real - self.carriage_offset,
                                      h0[..., 0].imag], axis=-1),
                            th[..., :1, 0], np.diff(th[..., 0], axis=-1)], axis=-1)
        rel = np.diff(th, axis=-2)
        qdot = np.concatenate([np.stack([h0[..., 1].real, h0[..., 1].imag], axis=-1),
                               th[..., :1, 1], rel[..., 1]], axis=-1)
        qddot = 2.0 * np.concatenate([np.stack([h0[..., 2].real, h0[..., 2].imag], axis=-1),
                                      th[..., :1, 2], rel[..., 2]], axis=-1)
        s_jet = _mul(np.conj(out["e"][n - 1]), out["u"][n - 1]).real     # orders 0..2n
        derivs = s_jet * _FACT[:2 * n + 1]
        return ChainState(q=self._wrap(q, q_ref), qdot=qdot, qddot=qddot,
                          force=self._forces(h0, out["F"]), xi=derivs[..., :2 * n],
                          xi_dot=derivs[..., 1:], magnitudes=self._magnitudes(out),
                          cosines=np.cos(q[..., 3:]))

    def xi_from_jet(self, jet, sigma_last):
        """Only the compensator state, from ``z'', ..., z^(2n+1)`` (rows 0, 1 unused).

        Parameters
        ----------
        jet : array_like, shape (..., >= 2n + 2, 2)
        sigma_last : float
            Branch of the last link.

        Returns
        -------
        ndarray, shape (..., 2n)
        """
        jet = np.asarray(jet, dtype=float)
        n = self.n
        u = _d2(_to_complex(jet[..., :2 * n + 2, :]))
        u[..., 0] -= self.gc
        e = _expi(_angle(sigma_last * u))
        return _mul(np.conj(e), u).real * _FACT[:2 * n]

    # ------------------------------------------------------------------ state -> jet
    def _solve_angles(self, q, qdot, xi, w=None, p=None):
        """Angle and flat-output jets at a state (the recursion solved for the unknowns).

        With ``w`` and ``p`` the jets reach one order more (``z^(2n+2)``).

        Returns
        -------
        th : list of n ndarrays, shape (L,)
            Absolute angle jets, ``L = 2n + 2`` (``2n + 3`` with ``w, p``).
        z : ndarray, complex, shape (L,)
        """
        n = self.n
        extra = 0 if w is None else 1
        L = 2 * n + 2 + extra
        th_abs = np.cumsum(q[2:])
        rate_abs = np.cumsum(qdot[2:])
        th = [np.r_[a, b, np.zeros(L - 2)] for a, b in zip(th_abs, rate_abs)]
        s = np.r_[xi / _FACT[:2 * n], np.zeros(L - 2 * n)]
        if extra:
            th[0][2], s[2 * n] = 0.5 * p, w / _FACT[2 * n]
        e0 = np.exp(1j * th_abs)
        z0 = complex(q[0] + self.carriage_offset, q[1]) + self.k @ e0
        z1 = complex(qdot[0], qdot[1]) + (self.k * rate_abs) @ (1j * e0)
        slope = self.Q * np.cos(np.diff(th_abs))
        unit_n = 1j * e0                      # d e_i / d th_i at t = 0
        g = self.gc
        # Stage r: coefficient r of n_i . u_i = 0 fixes th_{i+1}[r + 2] (for the links that
        # still need it), top-down in one pass, since u_i needs the links above to r + 2.
        for r in range(2 * n - 2 + extra):
            low = max(0, (r - extra) // 2)      # lowest i with r <= 2 i + 1 + extra
            if low > n - 2:
                continue
            m = r + 3
            h = self._z_jet(z0, z1, s, th[n - 1], m)          # h_{i+1} on entry, h_n = z
            F = np.zeros(m - 2, dtype=complex)                # F_{i+1}
            for i in range(n - 1, low - 1, -1):
                e = _expi(th[i][:m])
                if i <= n - 2:
                    u = _d2(h) + self.kappa[i] * F
                    u[0] -= g
                    rho = np.dot(np.conj(e[:r + 1]), u[r::-1]).imag
                    delta = -rho / (slope[i] * (r + 2) * (r + 1))
                    th[i + 1][r + 2] = delta
                    # Link i + 1's jets were built with th_{i+1}[r + 2] = 0; within m
                    # coefficients it moves only coefficient r + 2 of e_{i+1}.
                    j = i + 1
                    h[r + 2] -= self.k[j] * unit_n[j] * delta
                    F[r] -= (self.m[j] * (r + 2) * (r + 1) * (self.k[j] - self.d[j])
                             * unit_n[j] * delta)
                com = h - (self.k[i] - self.d[i]) * e
                Fi = self.m[i] * _d2(com)
                Fi[0] -= self.m[i] * g
                F = Fi + F
                h = h - self.k[i] * e
        return th, self._z_jet(z0, z1, s, th[n - 1], L)

    def _z_jet(self, z0, z1, s, th_last, length):
        """``z`` from ``z'' = g + s e_last`` and ``z(0), z'(0)``, ``length`` coefficients."""
        z = np.zeros(length, dtype=complex)
        z[0], z[1] = z0, z1
        if length > 2:
            acc = _mul(s[:length - 2].astype(complex), _expi(th_last[:length - 2]))
            acc[0] += self.gc
            k = np.arange(length - 2)
            z[2:] = acc / ((k + 2) * (k + 1))
        return z

    def _check_state(self, q, qdot, xi):
        n = self.n
        q = np.asarray(q, dtype=float).reshape(-1)
        qdot = np.asarray(qdot, dtype=float).reshape(-1)
        xi = np.asarray(xi, dtype=float).reshape(-1)
        for name, val, size in (("q", q, n + 2), ("qdot", qdot, n + 2), ("xi", xi, 2 * n)):
            if val.shape != (size,):
                raise ValueError(f"{name}: expected {size} values, got {val.size}")
            if not np.all(np.isfinite(val)):
                raise ValueError(f"{name}: must be finite, got {val.tolist()}")
        return q, qdot, xi

    def jet_from_state(self, q, qdot, xi) -> np.ndarray:
        """``(q, q', xi) -> (z, z', ..., z^(2n+1))``, the inverse of :meth:`state_from_jet`.

        Parameters
        ----------
        q, qdot : array_like, shape (n + 2,)
            Joint positions (m, rad; relative angles) and rates.
        xi : array_like, shape (2n,)
            ``(s, ..., s^(2n-1))``.

        Returns
        -------
        ndarray, shape (2n + 2, 2)
            Row j is ``z^(j)``. Singular (non-finite) where some ``cos q[3 + i] = 0``.
        """
        q, qdot, xi = self._check_state(q, qdot, xi)
        return _to_rows(self._solve_angles(q, qdot, xi)[1])

    def magnitudes(self, q, qdot, xi) -> np.ndarray:
        """``s_i`` of every link at a state, shape (n,); the branches are their signs."""
        q, qdot, xi = self._check_state(q, qdot, xi)
        th, z = self._solve_angles(q, qdot, xi)
        return self._magnitudes(self._descend(z[:3], th=th))

    def branches(self, q, qdot, xi) -> tuple:
        """``sigma_i = sign(s_i)`` at a state (the branches :meth:`state_from_jet` needs)."""
        return tuple(float(np.sign(v)) for v in self.magnitudes(q, qdot, xi))

    # ------------------------------------------------------------------ compensator
    def compensator(self, q, qdot, xi, v):
        """Linearizing dynamic feedback: ``z^(2n+2) = v`` on the true dynamics.

        Parameters
        ----------
        q, qdot : array_like, shape (n + 2,)
            Measured joint positions and rates.
        xi : array_like, shape (2n,)
            Compensator state ``(s, ..., s^(2n-1))``.
        v : array_like, shape (2,)
            New input, the desired ``z^(2n+2)`` (m/s^(2n+2)).

        Returns
        -------
        force : ndarray, shape (2,)
            Slide forces ``(tau_x, tau_y)`` (N).
        xi_dot : ndarray, shape (2n,)
            ``(s', ..., s^(2n-1), w)`` with ``w = s^(2n)`` the compensator input.

        Raises
        ------
        ValueError
            Non-finite arguments or a singular state (``gamma = 0``: some ``s_i = 0``).
        """
        terms = self.compensator_terms(q, qdot, xi, v)
        return terms["force"], terms["xi_dot"]

    def compensator_terms(self, q, qdot, xi, v) -> dict:
        """:meth:`compensator` with its intermediate values.

        Returns
        -------
        dict
            ``force`` (2,), ``xi_dot`` (2n,), ``qddot`` (n + 2,), ``w``, ``p`` (= th_0'',
            rad/s^2), ``drift`` (2,) (``z^(2n+2)`` at ``w = p = 0``), ``gamma``,
            ``magnitudes`` (n,).
        """
        q, qdot, xi = self._check_state(q, qdot, xi)
        v = np.asarray(v, dtype=float).reshape(-1)
        if v.shape != (2,) or not np.all(np.isfinite(v)):
            raise ValueError(f"v: expected 2 finite values, got {v.tolist()}")
        n = self.n
        th, z = self._solve_angles(q, qdot, xi, w=0.0, p=0.0)
        drift = z[2 * n + 2] * _FACT[2 * n + 2]
        mags = self._magnitudes(self._descend(z[:3], th=th))
        th_abs = np.array([t[0] for t in th])
        gamma = mags[n - 1] * np.prod(mags[:-1] / (self.Q * np.cos(np.diff(th_abs))))
        if not (np.isfinite(gamma) and gamma != 0.0):
            raise ValueError(f"q: singular state for the compensator (s_i = {mags.tolist()}, "
                             f"q = {q.tolist()})")
        # z^(2n+2) = drift + w e + gamma p (i e): split v - drift along e and i e.
        rest = complex(v[0], v[1]) - drift
        along = np.conj(np.exp(1j * th_abs[-1])) * rest
        w, p = float(along.real), float(along.imag) / gamma
        th[0][2] = 0.5 * p
        out = self._descend(z[:3], th=th)
        acc_abs = np.array([2.0 * t[2] for t in th])
        h_acc = 2.0 * out["h"][2]
        qddot = np.concatenate([[h_acc.real, h_acc.imag], acc_abs[:1], np.diff(acc_abs)])
        return {"force": self._forces(out["h"], out["F"]), "xi_dot": np.r_[xi[1:], w],
                "qddot": qddot, "w": w, "p": p, "drift": np.array([drift.real, drift.imag]),
                "gamma": float(gamma), "magnitudes": mags}

    # ------------------------------------------------------------------ helpers
    def _check_branches(self, branches):
        sigma = np.asarray(branches, dtype=float).reshape(-1)
        if sigma.shape != (self.n,) or not np.all(np.abs(sigma) == 1.0):
            raise ValueError(f"branches: expected {self.n} values of +1 or -1, got "
                             f"{np.asarray(branches).tolist()}")
        return sigma

    @staticmethod
    def _wrap(q, q_ref):
        """Angles to (-pi, pi], or to the 2 pi multiple nearest ``q_ref``."""
        ref = 0.0 if q_ref is None else np.asarray(q_ref, dtype=float)[..., 2:]
        q = q.copy()
        q[..., 2:] += 2.0 * np.pi * np.round((ref - q[..., 2:]) / (2.0 * np.pi))
        return q

    def flat_output(self, q) -> np.ndarray:
        """``z(q)``: the CP of the last link, shape (..., 2), m."""
        q = np.asarray(q, dtype=float)
        th = np.cumsum(q[..., 2:], axis=-1)
        e = np.stack([np.cos(th), np.sin(th)], axis=-1)
        base = np.stack([q[..., 0] + self.carriage_offset, q[..., 1]], axis=-1)
        return base + np.einsum("i,...ij->...j", self.k, e)
