"""Linear tracking on the linearized system, eq. (18) (no rclpy).

After the dynamic compensator the robot is ``z_i^(6) = v_i`` (eq. 16). Eq. (18),

    v_i = z_d,i^(6) + sum_{j=0}^{5} f_{j,i} (z_d,i^(j) - z_i^(j)),

makes the error ``e_i = z_d,i - z_i`` obey
``e^(6) + f5 e^(5) + ... + f1 e' + f0 e = 0``, exponentially stable iff that polynomial
is Hurwitz. :class:`TrackingGains` holds the ``f_{j,i}``, built from poles or
coefficients, and refuses non-Hurwitz ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm  # imported here: a lazy first import costs ~200 ms in the loop

__all__ = ["TrackingGains", "tracking_input"]


@dataclass(frozen=True)
class TrackingGains:
    """Gains ``f_{j,i}`` of eq. (18).

    Attributes
    ----------
    f : tuple of 2 tuples of 6 floats
        ``f[i][j]`` multiplies ``e_i^(j)``, j = 0..5 (so ``f[i][5]`` is the s^5
        coefficient of the monic error polynomial of output i), units s^-(6-j).
    """

    f: tuple

    def __post_init__(self):
        try:
            f = tuple(tuple(float(c) for c in row) for row in self.f)
        except (TypeError, ValueError):
            raise ValueError(f"TrackingGains.f must be 2 x 6 numbers, got {self.f!r}") from None
        if len(f) != 2 or any(len(row) != 6 for row in f):
            raise ValueError("TrackingGains.f must be 2 rows of 6 coefficients (f0..f5)")
        for i, row in enumerate(f):
            if not all(math.isfinite(c) for c in row):
                raise ValueError(f"TrackingGains.f[{i}] must be finite, got {row}")
            roots = np.roots([1.0] + list(row[::-1]))
            if np.max(roots.real) >= 0.0:
                raise ValueError(
                    f"TrackingGains.f[{i}]: s^6 + f5 s^5 + ... + f0 is not Hurwitz "
                    f"(root with real part {np.max(roots.real):.3g} >= 0)")
        object.__setattr__(self, "f", f)

    @classmethod
    def from_poles(cls, poles, poles2=None) -> "TrackingGains":
        """Gains placing the error poles.

        Parameters
        ----------
        poles : float or array_like of 6 (complex allowed, in conjugate pairs)
            A positive float ``p`` means all six poles at ``-p``. Otherwise the six
            poles of output 1 (real parts < 0).
        poles2 : optional
            Same for output 2 (default: as output 1).
        """
        rows = []
        for spec in (poles, poles if poles2 is None else poles2):
            if np.isscalar(spec):
                p = float(spec)
                if not math.isfinite(p) or p <= 0.0:
                    raise ValueError(f"TrackingGains: a single pole value must be > 0 "
                                     f"(poles at -p), got {spec!r}")
                spec = [-p] * 6
            pts = np.asarray(spec, dtype=complex).reshape(-1)
            if pts.size != 6:
                raise ValueError(f"TrackingGains: need 6 poles per output, got {pts.size}")
            coeffs = np.poly(pts)
            if np.max(np.abs(coeffs.imag)) > 1e-9 * np.max(np.abs(coeffs)):
                raise ValueError("TrackingGains: complex poles must come in conjugate pairs")
            rows.append(tuple(float(c) for c in coeffs.real[1:][::-1]))
        return cls(tuple(rows))

    @classmethod
    def from_coefficients(cls, f1, f2=None) -> "TrackingGains":
        """Gains from ``(f0, ..., f5)`` per output (validated Hurwitz)."""
        return cls((tuple(f1), tuple(f1 if f2 is None else f2)))

    def closed_loop_matrix(self, i: int) -> np.ndarray:
        """Companion matrix ``A`` of output i's error: ``d/dt (e, ..., e^(5)) = A (...)``.

        Returns
        -------
        ndarray, shape (6, 6)
        """
        A = np.zeros((6, 6))
        A[:5, 1:] = np.eye(5)
        A[5, :] = -np.asarray(self.f[i])
        return A

    def transition(self, dt: float) -> np.ndarray:
        """``expm(A_i dt)`` for both outputs, shape (2, 6, 6): the exact error flow."""
        return np.stack([expm(self.closed_loop_matrix(i) * float(dt)) for i in range(2)])

    @property
    def poles(self) -> np.ndarray:
        """Roots of both error polynomials, shape (2, 6)."""
        return np.stack([np.roots([1.0] + list(row[::-1])) for row in self.f])


def tracking_input(gains: TrackingGains, zd, z) -> np.ndarray:
    """Eq. (18).

    Parameters
    ----------
    gains : TrackingGains
    zd : array_like, shape (7, 2)
        Desired ``z_d^(j)``, j = 0..6.
    z : array_like, shape (6, 2)
        Actual ``z^(j)``, j = 0..5.

    Returns
    -------
    ndarray, shape (2,)
        ``v`` (m/s^6).
    """
    zd = np.asarray(zd, dtype=float)
    z = np.asarray(z, dtype=float)
    f = np.asarray(gains.f)                    # (2, 6)
    return zd[6] + np.einsum("ij,ji->i", f, zd[:6] - z)
