"""Kernel of the complementary position filter's step (see
:mod:`uam_control.estimation.position_filter`)."""

from __future__ import annotations

import math

from uam_control.kernels.jit import kernel, vec

__all__ = ["position_filter_step"]


@kernel(lambda: [(vec(), vec(), vec(), vec(), 1.0, 1.0, vec())])
def position_filter_step(q, qdot, q_state, v_state, dt, bandwidth, out):
    """One step: predict with the velocities, correct with the measurement.

    ``p = qhat + dt (v_prev + qdot) / 2``, ``qhat = p + (1 - exp(-w dt)) (q - p)``.

    Parameters
    ----------
    q, qdot : ndarray, shape (n,)
        Measured positions and velocities (m or rad, m/s or rad/s).
    q_state, v_state : ndarray, shape (n,)
        The last estimate and velocities; updated in place to this step's.
    dt : float
        s since the last step (> 0).
    bandwidth : float
        ``w``, rad/s.
    out : ndarray, shape (n,)
        Written: the estimate (a copy of the new ``q_state``).
    """
    gain = 1.0 - math.exp(-bandwidth * dt)
    for i in range(q.shape[0]):
        predicted = q_state[i] + 0.5 * dt * (v_state[i] + qdot[i])
        estimate = predicted + gain * (q[i] - predicted)
        q_state[i] = estimate
        v_state[i] = qdot[i]
        out[i] = estimate
