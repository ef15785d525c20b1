"""Complementary filter of measured positions with measured velocities (no rclpy).

Encoders are noisy; a law that divides by small position errors (iterative steering:
T_k = (1 - eta1) e / q2') turns that noise into wild maneuvers near its goal. The
velocities integrate into a smooth position prediction that the measurement corrects
with bandwidth ``w``::

    p_k = qhat_{k-1} + dt (v_{k-1} + v_k) / 2          (trapezoidal prediction)
    qhat_k = p_k + (1 - exp(-w dt)) (q_k - p_k)

With exact measurements qhat = q to O(dt^3) per step (the prediction error), and white
position noise of std s leaves about ``s sqrt(a / (2 - a))``, ``a = 1 - exp(-w dt)``
(1.6e-5 for s = 1e-4, w = 50 rad/s at 1 kHz). ``w = 0`` (or inf) passes q through.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.kernels.filter_kernels import position_filter_step
from uam_control.kernels.jit import as_carray


class PositionFilter:
    """Filter positions ``q`` with velocities ``qdot``; arrays of shape (n,).

    Parameters
    ----------
    bandwidth : float
        w in rad/s; 0 or inf disables the filter.
    compiled : bool
        Run the step in the numba kernel
        :func:`~uam_control.kernels.filter_kernels.position_filter_step` (default);
        False: in its Python reference function (for tests).
    """

    def __init__(self, bandwidth: float, compiled: bool = True):
        self.bandwidth = float(bandwidth)
        self.enabled = 0.0 < self.bandwidth < math.inf
        self.compiled = bool(compiled)
        self._step = position_filter_step if compiled else position_filter_step.py_func
        self._t = None
        self._q = None
        self._v = None

    def reset(self) -> None:
        self._t = None

    def __call__(self, t: float, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        if not self.enabled:
            return q
        q = as_carray(q)
        qdot = as_carray(qdot)
        if self._t is None or not t > self._t or t - self._t > 0.1:
            self._t, self._q, self._v = t, q.copy(), qdot.copy()  # (re)start on the measurement
            return q
        dt = t - self._t
        if q.ndim != 1 or not q.shape == qdot.shape == self._q.shape == self._v.shape:
            # Not what the kernel is for (it indexes the shapes as one): numpy broadcasts.
            predicted = self._q + 0.5 * dt * (self._v + qdot)
            gain = 1.0 - math.exp(-self.bandwidth * dt)
            self._q = predicted + gain * (q - predicted)
            self._t, self._v = t, qdot.copy()
            return self._q.copy()
        out = np.empty(q.shape[0])
        self._step(q, qdot, self._q, self._v, float(dt), self.bandwidth, out)
        self._t = t
        return out
