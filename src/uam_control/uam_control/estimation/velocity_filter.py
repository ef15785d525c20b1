"""Kalman filter of one measured velocity with a predicted acceleration (no rclpy).

Iterative steering decides at the end of each maneuver from one sample of the passive
velocity, and divides by it (``T_k ~ e / q2'``). Near its goal that velocity is of the
order of a velocity sensor's noise (1e-4 rad/s), so single samples flip its sign and the
law leaves the contraction region for nothing. The law knows the acceleration it asked
for (and, through its model, the passive joint's), so it can predict the velocity from one
sample to the next and average the measurements around that prediction. Per joint, a
scalar Kalman filter::

    predict:  v- = v + dt a,        P- = P + (dt (rel |a| + floor))^2
    correct:  K = P- / (P- + s^2),  v = v- + K (v_m - v-),  P = (1 - K) P-

``a`` is the acceleration predicted over the interval (held command), ``s`` the std of the
measurement noise, and the acceleration is trusted to ``rel |a| + floor``: a model off by
10-20 % (``rel``) and what it leaves out at rest (``floor``). While the robot accelerates
the gain is about 1 (the measurement wins, nothing lags); near rest it falls to about
``dt floor / s`` (0.02 at 1 kHz for s = 1e-4, floor = 2e-3), which leaves about
``s sqrt(K / 2)`` of noise (1e-5), and an acceleration ``m`` the prediction misses
biases the estimate by about ``s m / floor``. ``s = 0`` passes the measurement through.
"""

from __future__ import annotations

import math

__all__ = ["VelocityFilter"]


class VelocityFilter:
    """Filter one joint's measured velocity with the acceleration predicted for it.

    Parameters
    ----------
    noise_std : float
        Std of the velocity measurement noise, m/s or rad/s; 0 disables the filter.
    relative_uncertainty : float
        Fraction of the predicted acceleration that may be wrong (model error).
    acceleration_floor : float
        Acceleration the prediction may miss at rest, m/s^2 or rad/s^2.

    Raises
    ------
    ValueError
        If a parameter is negative or not finite, naming it.
    """

    def __init__(self, noise_std: float, relative_uncertainty: float = 0.3,
                 acceleration_floor: float = 2e-3):
        for name, value in (("noise_std", noise_std),
                            ("relative_uncertainty", relative_uncertainty),
                            ("acceleration_floor", acceleration_floor)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        self.variance = float(noise_std) ** 2
        self.relative_uncertainty = float(relative_uncertainty)
        self.acceleration_floor = float(acceleration_floor)
        self.enabled = self.variance > 0.0
        self.reset()

    def reset(self) -> None:
        """Forget the estimate: the next sample starts it."""
        self._t = None
        self.velocity = math.nan
        self.gain = 1.0
        self._p = 0.0

    def __call__(self, t: float, measured: float, acceleration: float) -> float:
        """The velocity estimate at ``t`` (s) from the sample ``measured`` and the
        ``acceleration`` predicted since the previous sample (both finite)."""
        if not self.enabled:
            return measured
        if self._t is None or not t > self._t or t - self._t > 0.1:
            # (Re)start on the measurement: after a gap the prediction means nothing.
            self._t, self.velocity, self._p, self.gain = t, measured, self.variance, 1.0
            return measured
        dt = t - self._t
        predicted = self.velocity + dt * acceleration
        sigma_a = self.relative_uncertainty * abs(acceleration) + self.acceleration_floor
        p = self._p + (dt * sigma_a) ** 2
        gain = p / (p + self.variance)
        self.velocity = predicted + gain * (measured - predicted)
        self._p = (1.0 - gain) * p
        self._t, self.gain = t, gain
        return self.velocity

    @property
    def std(self) -> float:
        """Std of the estimate (m/s or rad/s): the filter's posterior sqrt(P)."""
        return math.sqrt(self._p)
