"""Open-loop effort sequences for a zero-order-hold actuator (no rclpy).

Why this exists (ERRATA 9)
--------------------------
Along the paper's plan the passive links behave like an inverted pendulum balanced by the
base (xi1 > 0: CP4 accelerates outward along link 4); without feedback a perturbation
grows about e^(1.8 t), i.e. ~6e7 over 10 s. Holding the plan's continuous effort
``tau(t)`` for 1 ms periods perturbs the motion by O(h^2) per unit time, whatever
sample is held (start, midpoint, period mean): the goal is missed by ~1.6 rad. The
sequence here is instead *consistent with the hold*: it is the effort the tracking law
applies when it runs on the controller's own model, simulated with the hold. On a plant
equal to the model it reproduces the tracking run (goal within ~2e-5); its difference
from the sampled plan effort is small (milli-newtons), which is the measure of the
sensitivity.
"""

from __future__ import annotations

import math

import numpy as np

from .flat_tracking import FlatTracking

__all__ = ["zoh_effort_sequence", "integrate_held_effort"]


def integrate_held_effort(model, state, tx, ty, h, substeps=2):
    """Integrate the model over ``h`` with the effort held (classical RK4 substeps).

    Parameters
    ----------
    model : XYRRModel
    state : sequence of 8 floats
        ``(x, y, q3, q4, xd, yd, q3d, q4d)`` (joint coordinates).
    tx, ty : float
        Held base efforts (N).
    h : float
        Hold period (s).
    substeps : int
        RK4 steps per period.

    Returns
    -------
    list of 8 floats
        The state after ``h``.
    """
    acc = model.acceleration_xyrr
    dt = h / substeps
    x, y, a, b, xd, yd, ad, bd = (float(v) for v in state)
    for _ in range(substeps):
        k1 = acc(a, b, xd, yd, ad, bd, tx, ty)
        v2 = (xd + 0.5 * dt * k1[0], yd + 0.5 * dt * k1[1], ad + 0.5 * dt * k1[2],
              bd + 0.5 * dt * k1[3])
        k2 = acc(a + 0.5 * dt * ad, b + 0.5 * dt * bd, *v2, tx, ty)
        v3 = (xd + 0.5 * dt * k2[0], yd + 0.5 * dt * k2[1], ad + 0.5 * dt * k2[2],
              bd + 0.5 * dt * k2[3])
        k3 = acc(a + 0.5 * dt * v2[2], b + 0.5 * dt * v2[3], *v3, tx, ty)
        v4 = (xd + dt * k3[0], yd + dt * k3[1], ad + dt * k3[2], bd + dt * k3[3])
        k4 = acc(a + dt * v3[2], b + dt * v3[3], *v4, tx, ty)
        w = dt / 6.0
        x += w * (xd + 2.0 * v2[0] + 2.0 * v3[0] + v4[0])
        y += w * (yd + 2.0 * v2[1] + 2.0 * v3[1] + v4[1])
        a += w * (ad + 2.0 * v2[2] + 2.0 * v3[2] + v4[2])
        b += w * (bd + 2.0 * v2[3] + 2.0 * v3[3] + v4[3])
        xd += w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        yd += w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        ad += w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        bd += w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
    return [x, y, a, b, xd, yd, ad, bd]


def zoh_effort_sequence(model, plan, period=1e-3, gains=None, substeps=2):
    """The hold-consistent open-loop efforts of a plan.

    Parameters
    ----------
    model : XYRRModel
        Used both by the (simulated) tracking law and as the simulated plant.
    plan : RestToRestPlan
    period : float
        Hold period h (s).
    gains : TrackingGains, optional
        Gains of the simulated tracking law (default: all poles at ``-dfl.pole``).
    substeps : int
        RK4 steps per period of the simulated plant (2 suffices: the result changes by
        < 1e-6 m at T from 1 to 8 substeps on the paper's example).

    Returns
    -------
    ndarray, shape (N, 2)
        ``(tau_x, tau_y)`` (N) to hold over ``[k h, (k+1) h)``, k = 0..N-1,
        ``N = ceil(T/h)``.
    """
    law = FlatTracking(model, plan, gains, period=period)
    n = int(math.ceil(plan.duration / period - 1e-9))
    state = [float(v) for v in plan.q_start] + [float(v) for v in plan.qdot_start]
    out = np.empty((n, 2))
    for k in range(n):
        res = law.update(k * period, state[:4], state[4:])
        tx, ty = float(res.effort[0]), float(res.effort[1])
        out[k] = tx, ty
        state = integrate_held_effort(model, state, tx, ty, period, substeps)
    return out
