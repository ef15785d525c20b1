"""Tell a state that continues the motion from one that was set (no rclpy).

``/sim/reset`` sets the simulator's state: the next ``/joint_states`` may be
anywhere, and its sim time may even go back (``reset_time``). A momentum
observer that took such a state as the continuation of the previous one would
see a momentum change no effort can explain and report it as an actuator fault
(with a robot at rest a position jump leaves the momentum at zero, but once the
time is set back every later state is dropped as "older" until sim time has
passed the old one, and the first state judged then is the new motion against
the old one). :class:`StateJumpDetector` is the kinematic test that tells the
two apart, with nothing but consecutive states: between ``t0`` and ``t1``
(``dt = t1 - t0``) any motion with accelerations bounded by ``A`` has::

    |q1 - q0 - qdot0 dt| <= A dt^2 / 2        |qdot1 - qdot0| <= A dt

``A`` (``max_acceleration``) is a bound on what the robot can do, not on what
it usually does: an actuator that fails cannot make the robot accelerate
faster than its effort limits allow, so no fault is ever taken for a reset. The
tolerances cover sensor noise. A sim time that goes back is a reset whatever
the positions; an equal stamp (a lockstep simulator re-publishing the state it
waits on) is one only if the state differs beyond the tolerances.

A reset that moves the robot by less than the tolerances (or sets only small
velocities) is not seen here; the simulator's ``/sim/reset_event`` says so too,
later, and the supervisor restarts then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uam_common.settings import setting

__all__ = ["StateJumpDetector", "ResetDetectionSettings"]


@dataclass(frozen=True)
class ResetDetectionSettings:
    """``reset_detection.*``: the bounds that tell a set state from a reached one.

    The defaults are about ten times what the shipped robots reach within their effort
    limits (pr: 100 N on about 1.8 kg; the paper's steering and DFL plans stay below
    60 m/s^2), and far above sensor noise of 1e-4.
    """

    max_acceleration: float = setting(
        "float", 500.0, "m/s^2 or rad/s^2",
        "a state whose change from the last one needs a larger acceleration than this was "
        "set (/sim/reset), not reached: the fault observer restarts there and a running "
        "goal is aborted", min=0.0)
    position_tolerance: float = setting(
        "float", 5e-3, "m or rad", "position change allowed beyond max_acceleration (sensor "
        "noise)", min=0.0)
    velocity_tolerance: float = setting(
        "float", 0.05, "m/s or rad/s", "velocity change allowed beyond max_acceleration "
        "(sensor noise)", min=0.0)
    settle: float = setting(
        "float", 0.05, "s", "sim time after a reset the fault observer does not judge (the "
        "command held across a reset answered the old state)", min=0.0, max=10.0)


class StateJumpDetector:
    """Whether each state continues the previous one.

    Parameters
    ----------
    settings : ResetDetectionSettings, optional
        ``max_acceleration`` (bound on any joint acceleration, m/s^2 or rad/s^2),
        ``position_tolerance`` (allowed extra position change, m or rad) and
        ``velocity_tolerance`` (allowed extra velocity change, m/s or rad/s) are read.

    Attributes
    ----------
    jumps : int
        States reported as not continuing the previous one.
    """

    def __init__(self, settings: ResetDetectionSettings | None = None):
        settings = settings or ResetDetectionSettings()
        for name in ("max_acceleration", "position_tolerance", "velocity_tolerance"):
            value = getattr(settings, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")
        self.max_acceleration = float(settings.max_acceleration)
        self.position_tolerance = float(settings.position_tolerance)
        self.velocity_tolerance = float(settings.velocity_tolerance)
        self.jumps = 0
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None

    def forget(self) -> None:
        """The next state starts afresh (nothing to compare it with)."""
        self._last = None

    def check(self, t: float, q, qdot) -> str | None:
        """Take the state at sim time ``t``; returns why it cannot follow the last one
        (a reset), or None when it can (or when there is nothing to compare with)."""
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        last, self._last = self._last, (float(t), q, qdot)
        if last is None:
            return None
        t0, q0, v0 = last
        dt = float(t) - t0
        if dt < 0.0:
            self.jumps += 1
            return f"sim time went back from {t0:.6f} s to {t:.6f} s"
        a = self.max_acceleration
        moved = np.abs(q - q0 - v0 * dt) - (0.5 * a * dt * dt + self.position_tolerance)
        sped = np.abs(qdot - v0) - (a * dt + self.velocity_tolerance)
        worst = max(float(moved.max()), float(sped.max()))
        if worst <= 0.0:
            return None
        self.jumps += 1
        i = int(np.argmax(np.maximum(moved, sped)))
        what = "position" if moved[i] >= sped[i] else "velocity"
        before, after = (q0[i], q[i]) if what == "position" else (v0[i], qdot[i])
        when = f"within {dt * 1e3:.3g} ms" if dt > 0.0 else "at the same time stamp"
        return (f"joint {i} {what} changed from {before:.6g} to {after:.6g} {when} "
                f"(no motion within {a:g} m/s^2 or rad/s^2 does that)")
