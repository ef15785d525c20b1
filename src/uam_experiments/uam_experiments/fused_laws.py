"""The Python methods of the laws and of the fault supervision the offline compiled loop
(:mod:`uam_experiments.fused_loop`) runs, compiled: iterative steering's tick in the
maneuvers the loop takes (:func:`steering_tick`), its velocity filter, PD and angle wrap,
and the residual bounds' refresh test. Each does what its Python does, operation for
operation (the Python they copy is pinned by ``REPLICATED`` in
``tests/experiments/test_fused_offline.py``)."""

from __future__ import annotations

import math

import numpy as np

from uam_control.kernels.bound_kernels import moved
from uam_control.kernels.steering_kernels import command_tick, steering_effort
from uam_experiments.fused_state import INDEX, njit_part as _njit
from uam_experiments.fused_state import (ST_COAST_WINDOW, ST_COMMAND, ST_HOLD, ST_MEASURE,
                                         ST_PD, ST_REALIGNMENT, ST_SPIN)

globals().update(INDEX)

__all__ = ["steering_tick", "due"]


@_njit
def due(I, calls, has_at, F, q, v, at_q, at_v):
    """``ResidualBounds._due``: whether a cached part is evaluated again at ``(q, v)``
    (every ``refresh`` calls, the first time, or once the state moved); counts the call
    and keeps the state it is evaluated at (``I[calls]``, ``I[has_at]``, ``at_q``,
    ``at_v``)."""
    due = (I[calls] % I[I_REFRESH] == 0 or I[has_at] == 0
           or moved(q, v, at_q, at_v, F[F_MOVE_Q], F[F_MOVE_V]))
    I[calls] = 1 if due else I[calls] + 1
    if due:
        for i in range(q.shape[0]):
            at_q[i] = q[i]
            at_v[i] = v[i]
        I[has_at] = 1
    return due


@_njit
def _wrap_angle(x):
    """``uam_common.angles.wrap_angle``."""
    y = np.fmod(x + math.pi, 2.0 * math.pi)     # (exact, as math.fmod)
    if y <= 0.0:
        y += 2.0 * math.pi
    return y - math.pi


@_njit
def _pd_acceleration(p, q1, v1, realign):
    """``AlignmentPD.acceleration`` with ``p`` = ``st_pd``."""
    e = p[0] - q1
    if realign and -0.05 < e < 0.05:
        a = p[3] * e - p[4] * v1
    else:
        vr = p[1] / p[2] * e
        lim = p[5]
        if vr > lim:
            vr = lim
        elif vr < -lim:
            vr = -lim
        a = p[2] * (vr - v1)
    amax = p[10]
    if a > amax:
        return amax
    if a < -amax:
        return -amax
    return a


@_njit
def _aligned(p, q1, v1, realign):
    """``AlignmentPD.aligned``."""
    if realign:
        return abs(q1 - p[0]) < 0.25 * p[8] and abs(v1) < 0.25 * p[9]
    return abs(q1 - p[0]) < p[6] and abs(v1) < p[7]


@_njit
def _velocity_filter(st, j, t, measured, acceleration):
    """``VelocityFilter.__call__`` of filter ``j`` (its row of ``st``: the sample time,
    NaN before the first, the estimate, P, the gain, the noise variance, the relative
    uncertainty and the acceleration floor), operation for operation."""
    last = st[j, 0]
    if last != last or not t > last or t - last > 0.1:
        st[j, 0] = t
        st[j, 1] = measured
        st[j, 2] = st[j, 4]
        st[j, 3] = 1.0
        return measured
    dt = t - last
    predicted = st[j, 1] + dt * acceleration
    sigma_a = st[j, 5] * abs(acceleration) + st[j, 6]
    p = st[j, 2] + (dt * sigma_a) ** 2
    gain = p / (p + st[j, 4])
    st[j, 1] = predicted + gain * (measured - predicted)
    st[j, 2] = (1.0 - gain) * p
    st[j, 0] = t
    st[j, 3] = gain
    return st[j, 1]


@_njit
def _window_coast_over(p, t, q2, w):
    """``TransitionPlanner.over`` of a coast to a pulse window (``p`` = ``st_pd``): the
    goal-frame state (``SteeringGoal.frame``), the velocity the transition aims for there
    (``desired_velocity``, ``approach_speed``), and the maneuver's ends."""
    gsig = p[23]
    phi = _wrap_angle(gsig * (q2 - p[22]))
    v = gsig * w
    a, entry, ctmax = p[24], p[25], p[27]
    dist = (entry - phi) % (2.0 * math.pi)
    x = 2.0 * dist / ctmax
    m = x if x > p[26] else p[26]                   # max(speed_nominal, x)
    cap = 0.8 * p[28]
    app = cap if cap < m else m                     # min(m, 0.8 speed_max)
    travel = p[29] if p[29] > app else app          # max(app, travel_speed)
    if p[30] == 0.0:
        target = app if -math.pi + a <= phi < entry else travel
    elif v < 0.0:
        target = app if -math.pi / 2 + a < phi < math.pi / 2 else -travel
    elif -math.pi / 2 <= phi < entry:
        target = app
    elif entry <= phi <= math.pi / 2 - a:
        target = -travel
    else:
        target = travel
    need, tg0 = p[32], p[33]
    return ((need != 0.0 and -need * math.sin(2.0 * phi) >= p[31])
            or abs(target - tg0) > 0.1 * abs(tg0) or t - p[34] > ctmax)


@_njit
def _spin_down(p, q1, q2, v1, w):
    """``TransitionPlanner.spin_down`` (``p`` = ``st_pd``): ``(a, q1' reference)``."""
    aw = abs(w) if abs(w) > 1e-3 else 1e-3
    x1 = 0.4 * p[23] / aw
    x2 = 0.25 * p[24] * aw
    kappa = x2 if x2 < x1 else x1                  # min(x1, x2)
    c, s_ = math.cos(q2), math.sin(q2)
    a = -kappa * s_ * w - 0.5 * v1 + p[25] * (kappa * c + 0.5 * (p[22] - q1) - v1)
    amax = p[23]
    if a > amax:
        a = amax
    elif a < -amax:
        a = -amax
    return a, kappa * c


@_njit
def steering_tick(F, I, st_cmd, st_pd, st_filter, st_out, st_pfl, t, q1, q2, v1, w):
    """``IterativeSteering.update`` in a maneuver the loop takes (a command (20), the PD,
    the coasts into the region and to a pulse window, the spin-down, the measurement
    coast), from the filtered state ``(q1, q2)`` and the measured
    ``(q1', q2')``: writes the law's output vector ``st_out`` and its state in ``F``,
    ``I``, ``st_filter``; returns ``(0, saturated)``, or ``(reason, False)`` where Python
    must take the tick (2: an invalid state, 9: time going back, 12: the maneuver ends and
    the law decides anew)."""
    if not (math.isfinite(t) and math.isfinite(q1) and math.isfinite(q2)
            and math.isfinite(v1) and math.isfinite(w)):
        return 2, False
    if t < F[F_ST_T_LAST] - 1e-9:
        return 9, False
    F[F_ST_T_LAST] = t
    if I[I_ST_FILTER] != 0:
        v1 = _velocity_filter(st_filter, 0, t, v1, F[F_ST_A_LAST])
        w = _velocity_filter(st_filter, 1, t, w, F[F_ST_WACC_LAST])
    man = I[I_ST_MANEUVER]
    if man == ST_COMMAND:
        a, r1, rv1, r2, rv2 = command_tick(t, F[F_ST_PERIOD], st_cmd)
    else:
        # The end-of-maneuver checks: where one holds the law decides anew
        # (IterativeSteering._decide), in Python, from this tick's start
        q1d, q2d = st_pd[0], st_pd[12]
        realign = False
        if man == ST_PD:
            ph = I[I_ST_PHASE]
            realign = ph == ST_REALIGNMENT
            if ph == ST_HOLD:
                sk = math.sin(q2) / F[F_ST_K2]
                p2 = q2 + sk * (q1d - q1)
                pw = w - sk * v1
                if (abs(_wrap_angle(p2 - q2d)) > st_pd[13]
                        or abs(pw) > st_pd[14]):
                    return 12, False
                tol = st_pd[15]
                vtol = st_pd[16]
                I[I_ST_DONE] = 1 if (abs(q1 - q1d) < tol
                                     and abs(_wrap_angle(q2 - q2d)) < tol
                                     and abs(v1) < vtol and abs(w) < vtol) else 0
            elif (_aligned(st_pd, q1, v1, realign) or t > F[F_ST_PD_DEADLINE]
                  or (t - F[F_ST_PD_T0] > st_pd[11]
                      and not (abs(q1 - q1d) > st_pd[8]
                               or abs(v1) > st_pd[9]))):
                return 12, False
        elif man == ST_MEASURE:
            # PassiveMeasurement.add of the projected passive state; at the coast's end
            # the law decides on the averages
            sk = math.sin(q2) / F[F_ST_K2]
            p2 = q2 + sk * (q1d - q1)
            pw = w - sk * v1
            if not t - F[F_ST_M_START] < F[F_ST_M_DURATION] - 1e-9:
                return 12, False
            I[I_ST_M_SAMPLES] += 1
            F[F_ST_M_T] += t
            F[F_ST_M_E] += _wrap_angle(p2 - q2d)
            F[F_ST_M_W] += pw
        elif man == ST_COAST_WINDOW:
            if _window_coast_over(st_pd, t, q2, w):
                return 12, False
        elif man == ST_SPIN:
            # TransitionPlanner.over of a spin-down, on the projected passive state
            sk = math.sin(q2) / F[F_ST_K2]
            pw = w - sk * v1
            if (abs(pw) <= st_pd[26] or pw * st_pd[27] <= 0.0
                    or abs(q1 - st_pd[22]) > st_pd[24] or t - st_pd[28] > st_pd[29]):
                return 12, False
        else:       # ST_COAST_REGION
            F[F_ST_PROGRESS] += st_pd[17] * _wrap_angle(q2 - F[F_ST_LAST_Q2])
            F[F_ST_LAST_Q2] = q2
            sw = st_pd[17] * w
            if (F[F_ST_PROGRESS] >= st_pd[18] or sw <= 0.0 or sw < 0.7 * st_pd[19]
                    or t - st_pd[20] > st_pd[21]):
                return 12, False
        r1 = q1d
        if man == ST_SPIN:
            a, rv1 = _spin_down(st_pd, q1, q2, v1, w)
        else:
            a = _pd_acceleration(st_pd, q1, v1, realign)
            rv1 = 0.0
        if man == ST_PD and I[I_ST_PHASE] == ST_HOLD:
            r2 = q2d
            rv2 = 0.0
        else:
            r2 = np.nan
            rv2 = np.nan
    h = 0.5 * F[F_ST_PERIOD]
    f, w_accel, sm, saturated = steering_effort(
        st_out, q2, v1, w, a, r1, r2, rv1, rv2, h, F[F_ST_K2], F[F_ST_FRICTION],
        F[F_ST_LIMIT], st_pfl)
    F[F_ST_A_LAST] = a
    F[F_ST_WACC_LAST] = w_accel
    if I[I_ST_ADAPT] != 0:
        dtc = F[F_ST_PERIOD]
        F[F_ST_X] += sm * a * dtc
        F[F_ST_Z] += w * dtc
        F[F_ST_WQ] += sm * v1 * dtc
    if saturated:
        I[I_ST_SATURATED] += 1
        I[I_ST_OK] = 0
    if f > F[F_ST_PEAK_F] or -f > F[F_ST_PEAK_F]:
        F[F_ST_PEAK_F] = abs(f)
    if a > F[F_ST_PEAK_A] or -a > F[F_ST_PEAK_A]:
        F[F_ST_PEAK_A] = abs(a)
    return 0, saturated
