"""Kernels of the fault monitor's sample (see :mod:`uam_control.faults.fault_monitor`):
the efforts it believes the actuators deliver, the measured acceleration and the joints
at their end stops."""

from __future__ import annotations

from uam_control.kernels.jit import flags, kernel, vec

__all__ = ["expected_effort", "measured_acceleration", "end_stops"]


@kernel(lambda: [(vec(), vec(), vec(), vec(), vec(), vec())])
def expected_effort(tau_cmd, effort_limit, delivered_gain, stuck_effort, cmd, told):
    """Clip the command to the actuator bounds and apply the beliefs about the actuators.

    Parameters
    ----------
    tau_cmd : ndarray, shape (n,)
        The command, N or N m.
    effort_limit : ndarray, shape (n,)
        Bounds ``|tau| <= effort_limit`` (0 on passive joints).
    delivered_gain : ndarray, shape (n,)
        Believed delivered / commanded effort.
    stuck_effort : ndarray, shape (n,)
        Believed constant effort, NaN where the actuator is not believed stuck.
    cmd, told : ndarray, shape (n,)
        Written: the clipped command (a NaN stays NaN, as with ``np.minimum``) and what
        the actuators are believed to deliver for it.
    """
    for i in range(tau_cmd.shape[0]):
        v, limit = tau_cmd[i], effort_limit[i]
        if v < -limit:
            v = -limit
        if v > limit:
            v = limit
        cmd[i] = v
        stuck = stuck_effort[i]
        told[i] = delivered_gain[i] * v if stuck != stuck else stuck


@kernel(lambda: [(vec(), vec(), 1.0, vec())])
def measured_acceleration(qdot, qdot_prev, dt, out):
    """Mean acceleration over the interval: ``out = (qdot - qdot_prev) / dt``, shape (n,)."""
    for i in range(qdot.shape[0]):
        out[i] = (qdot[i] - qdot_prev[i]) / dt


@kernel(lambda: [(1.0, vec(), vec(), vec(), 1.0, vec(), vec(), flags())])
def end_stops(t, q, position_min, position_max, margin, settle, stop_until, unjudged):
    """Joints at an end stop, and whose residual still holds an end-stop force.

    Parameters
    ----------
    t : float
        Sample time, s.
    q, position_min, position_max : ndarray, shape (n,)
        Positions and their range (m or rad; +-inf where unbounded).
    margin : float
        m or rad: this close to an end is at the end stop.
    settle : ndarray, shape (n,)
        s for which a joint's residual is not judged after its end stop.
    stop_until : ndarray, shape (n,)
        s, updated in place: until when each joint is not judged.
    unjudged : ndarray of bool, shape (n,)
        Written: ``t <= stop_until``.
    """
    for i in range(q.shape[0]):
        if q[i] <= position_min[i] + margin or q[i] >= position_max[i] - margin:
            stop_until[i] = t + settle[i]
        unjudged[i] = t <= stop_until[i]
