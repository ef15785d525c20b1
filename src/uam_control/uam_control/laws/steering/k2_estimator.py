"""Online estimate of k2 from the passive joint's response (``steering.adapt_k2``).

For the P_a R_u robot ``q2'' = sin(q2) q1'' / k2`` holds exactly (no gravity, no passive
friction), so over each interval between two decisions of the planner

    dq2' = g X + c Z + d W,   X = int sin(q2) a dt,  Z = int q2' dt,  W = int sin(q2) q1' dt

with the commanded acceleration ``a``, ``g = 1/k2``, ``c = -b2/J2`` (passive friction) and
``d`` the prism friction the PFL does not cancel, seen through the coupling. ``(g, c, d)``
is a regularised least-squares fit over the excited intervals without a saturated tick.
It absorbs the model's error on k2 and on the PFL gain (a mass or inertia off by 10 %
shifts k2 by up to 18 %: the contractions then miss q2d and the planner loops), and
friction does not bias it.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["K2Estimator"]


class K2Estimator:
    """Least-squares estimate of ``1/k2`` and the passive friction, interval by interval.

    The law adds to :attr:`x`, :attr:`z`, :attr:`wq` every tick (plain attributes: the
    1 kHz path makes no call here) and clears :attr:`ok` on a saturated tick;
    :meth:`close_interval` ends an interval at each decision.

    Parameters
    ----------
    k2_model : float
        The model's k2 (m): the prior, and the centre of the admissible range
        ``[0.5, 2] k2_model``.
    enabled : bool
        False: :meth:`close_interval` never changes the estimate.
    """

    def __init__(self, k2_model: float, enabled: bool):
        self.k2_model = float(k2_model)
        self.enabled = bool(enabled)
        self.reset()

    def reset(self):
        """Back to the prior: ``k2 = k2_model``, no friction, no interval."""
        self.k2 = self.k2_model
        # The prior (g0 = 1/k2_model, c = d = 0) counts as a weak measurement: prior std
        # 30 % of g0 and 0.05 1/s for c and d, against a measurement std of 1e-3 rad/s per
        # interval. It decides only the directions the intervals have not excited yet (one
        # alignment alone cannot tell a smaller 1/k2 from friction; the coasts can).
        g0 = 1.0 / self.k2_model
        weight = np.diag([(1e-3 / (0.3 * g0)) ** 2, (1e-3 / 0.05) ** 2, (1e-3 / 0.05) ** 2])
        self._A = weight.copy()
        self._b = weight @ np.array([g0, 0.0, 0.0])
        self.intervals = 0
        self.passive_friction = 0.0    # c = -b2/J2, 1/s
        self.x = 0.0                   # X = int sin(q2) a dt since the last decision
        self.z = 0.0                   # Z = int q2' dt
        self.wq = 0.0                  # W = int sin(q2) q1' dt
        self.ok = True                 # no saturated tick in the interval
        self._w0 = None                # q2' at the last decision

    def close_interval(self, w: float) -> str:
        """End the interval at a decision where ``q2' = w`` (rad/s).

        Returns
        -------
        str
            A note when :attr:`k2` moved by more than 0.1 %, else "".
        """
        x, z, wq, w0, ok = self.x, self.z, self.wq, self._w0, self.ok
        self.x = self.z = self.wq = 0.0
        self._w0, self.ok = w, True
        # Intervals with too little excitation carry no information on (g, c).
        if (not self.enabled or w0 is None or not ok
                or (abs(x) / self.k2_model < 0.01 and abs(z) < 0.05)):
            return ""
        phi = np.array([x, z, wq])
        self._A += np.outer(phi, phi)
        self._b += phi * (w - w0)
        self.intervals += 1
        try:
            g, c, _ = np.linalg.solve(self._A, self._b)
        except np.linalg.LinAlgError:
            return ""
        if not (math.isfinite(g) and g > 0.0):
            return ""
        self.passive_friction = float(c)
        k2 = min(max(1.0 / g, 0.5 * self.k2_model), 2.0 * self.k2_model)
        if abs(k2 - self.k2) <= 1e-3 * self.k2:
            return ""
        old, self.k2 = self.k2, k2
        return (f"k2 = {k2:.4g} m estimated from the passive response over "
                f"{self.intervals} interval(s) (was {old:.4g}, model {self.k2_model:.4g}; "
                f"passive damping {-c:.2g} 1/s)")
