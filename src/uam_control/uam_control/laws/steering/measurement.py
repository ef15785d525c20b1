"""The measurement coast of iterative steering with noisy sensors (``velocity_noise``).

Near the goal the passive velocity is of the order of the sensors' noise and the next
iteration divides the error by it (eq. 21). Coasting (PD on q1, the paper's ``a = 0``),
the *projected* passive velocity is constant (the passive momentum is conserved, friction
aside) and the projected angle advances at that rate, so their averages over the coast
locate the passive state far better than one sample does, for a share of the error (q2'
times the coast) that the decision then sees.
"""

from __future__ import annotations

from uam_common.angles import wrap_angle

__all__ = ["PassiveMeasurement"]


class PassiveMeasurement:
    """Averages of the projected passive state ``(p2, pw)`` over one coast.

    Parameters
    ----------
    start : float
        Sim time the coast starts, s.
    duration : float
        Its length, s.
    q2d : float
        The passive goal, rad (errors are accumulated relative to it, modulo 2 pi).
    why : str
        The decision the coast defers (its note is carried on).
    """

    def __init__(self, start: float, duration: float, q2d: float, why: str):
        self.start, self.duration, self.q2d, self.why = start, duration, q2d, why
        self.samples = 0
        self._t = self._e = self._w = 0.0

    def add(self, t: float, p2: float, pw: float):
        """One sample at ``t`` (s) of the projected ``(p2, pw)`` (rad, rad/s).

        Returns
        -------
        (float, float) or None
            At the end of the coast, the averaged ``(p2, pw)`` at ``t``; else None.
        """
        self.samples += 1
        self._t += t
        self._e += wrap_angle(p2 - self.q2d)
        self._w += pw
        if t - self.start < self.duration - 1e-9:
            return None
        n = self.samples
        pw_mean = self._w / n
        return self.q2d + self._e / n + pw_mean * (t - self._t / n), pw_mean
