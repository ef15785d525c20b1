"""An independent P_a R_u plant for the control tests (not a test module).

The full dynamics are written here directly from ERRATA.md ("P_a R_u robot"), not taken
from ``uam_control.models.pr_model``, so the closed-loop tests compare the controller
against independent truth:

    (m1+m2) q1'' - m2 d2 s2 q2'' - m2 d2 c2 q2'^2 + b1 q1' = tau
    -m2 d2 s2 q1'' + J2 q2'' + b2 q2' = 0

:func:`run` closes the loop like the simulator does: the law is called every ``dt``
(1 kHz), its effort is held constant (zero-order hold) over the period, and the plant is
integrated with classical RK4 on ``substep`` (1e-4 s by default;
tests/test_steering_regulation.py checks it against ``solve_ivp``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import testing

M1, M2, I2, D2 = 1.0, 1.0, 1.0, 0.5          # the paper's robot (Sect. VII-A)


def accelerations(q2, v1, w, tau, b1=0.0, b2=0.0, m1=M1, m2=M2, i2=I2, d2=D2):
    """``(q1'', q2'')`` of the full dynamics for a prism force ``tau``."""
    s, c = math.sin(q2), math.cos(q2)
    h = m2 * d2
    J2 = i2 + m2 * d2 * d2
    M11 = m1 + m2
    M12 = -h * s
    f1 = tau + h * c * w * w - b1 * v1
    f2 = -b2 * w
    det = M11 * J2 - M12 * M12
    return (J2 * f1 - M12 * f2) / det, (M11 * f2 - M12 * f1) / det


def rhs(t, x, tau, b1=0.0, b2=0.0):
    """State derivative for ``solve_ivp``: ``x = (q1, q2, q1', q2')``."""
    a1, a2 = accelerations(x[1], x[2], x[3], tau, b1, b2)
    return [x[2], x[3], a1, a2]


def rk4_hold(x, tau, dt, substep, b1=0.0, b2=0.0):
    """Advance ``x = [q1, q2, v1, w]`` by ``dt`` with the effort held at ``tau``."""
    q1, q2, v1, w = x
    n = max(1, int(round(dt / substep)))
    h = dt / n
    acc = accelerations
    for _ in range(n):
        a1, b1_ = acc(q2, v1, w, tau, b1, b2)
        v1b, wb = v1 + 0.5 * h * a1, w + 0.5 * h * b1_
        a2, b2_ = acc(q2 + 0.5 * h * w, v1b, wb, tau, b1, b2)
        v1c, wc = v1 + 0.5 * h * a2, w + 0.5 * h * b2_
        a3, b3_ = acc(q2 + 0.5 * h * wb, v1c, wc, tau, b1, b2)
        v1d, wd = v1 + h * a3, w + h * b3_
        a4, b4_ = acc(q2 + h * wc, v1d, wd, tau, b1, b2)
        q1 += h / 6.0 * (v1 + 2.0 * v1b + 2.0 * v1c + v1d)
        q2 += h / 6.0 * (w + 2.0 * wb + 2.0 * wc + wd)
        v1 += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        w += h / 6.0 * (b1_ + 2.0 * b2_ + 2.0 * b3_ + b4_)
    return [q1, q2, v1, w]


@dataclass
class Run:
    """What a closed-loop run produced."""

    t: float = 0.0
    x: list = field(default_factory=list)          # final (q1, q2, q1', q2')
    done_time: float | None = None                 # first time done stayed true to the end
    peak_effort: float = 0.0
    peak_acceleration: float = 0.0
    nonfinite: int = 0                             # ticks with a NaN/inf effort
    over_limit: int = 0                            # ticks with |tau| above the limit
    phases: list = field(default_factory=list)     # phase sequence (changes only)
    notes: set = field(default_factory=set)
    efforts: list = field(default_factory=list)    # every tick's effort (if recorded)


def run(law, q0, qdot0, duration, friction=(0.0, 0.0), dt=1e-3, substep=1e-4,
        effort_limit=None, stop_after_done=None, record_efforts=False) -> Run:
    """Close the loop for ``duration`` s (or until ``done`` has held ``stop_after_done`` s)."""
    b1, b2 = friction
    x = [float(q0[0]), float(q0[1]), float(qdot0[0]), float(qdot0[1])]
    out_run = Run()
    n = int(round(duration / dt))
    done_since = None
    for i in range(n + 1):
        t = i * dt
        out = law.update(t, np.array(x[:2]), np.array(x[2:]))
        tau = float(out.effort[0])
        if not (math.isfinite(tau) and all(math.isfinite(float(e)) for e in out.effort)):
            out_run.nonfinite += 1
            tau = 0.0
        if effort_limit is not None and abs(tau) > effort_limit * (1.0 + 1e-12):
            out_run.over_limit += 1
        out_run.peak_effort = max(out_run.peak_effort, abs(tau))
        if out.acceleration.size:
            out_run.peak_acceleration = max(out_run.peak_acceleration,
                                            abs(float(out.acceleration[0])))
        if not out_run.phases or out_run.phases[-1] != out.phase:
            out_run.phases.append(out.phase)
        if out.note:
            out_run.notes.add(out.note)
        if record_efforts:
            out_run.efforts.append(tau)
        if out.done:
            if done_since is None:
                done_since = t
            if stop_after_done is not None and t - done_since >= stop_after_done:
                break
        else:
            done_since = None
        if i < n:
            x = rk4_hold(x, tau, dt, substep, b1, b2)
    out_run.t = t
    out_run.x = x
    out_run.done_time = done_since
    return out_run


angle_error = testing.angle_error
