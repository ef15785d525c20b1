"""Which part of a run the motion figures draw, and the instants of a stroboscopic view."""

from __future__ import annotations

import math

import numpy as np

from uam_experiments.figures.context import FigureContext

__all__ = ["plan_times", "motion_window", "regular_instants", "sample", "finish_plane",
           "stroboscopic_frames"]


def plan_times(ctx: FigureContext):
    """Sim times (p,) of the plan's points, or None without a plan."""
    plan = ctx.run.plan
    if plan is None or len(plan.get("t", [])) == 0:
        return None
    return plan["start_time"] + np.asarray(plan["t"], dtype=float)


def motion_window(ctx: FigureContext):
    """(t0, t1) of the motion to draw: the start up to the plan's end (or the last motion)."""
    s = ctx.run.states
    t0 = float(s.t[0])
    tp = plan_times(ctx)
    if tp is not None:
        return t0, float(min(tp[-1], s.t[-1]))
    speed = np.nanmax(np.abs(s["velocity"]), axis=1)
    moving = np.flatnonzero(speed > 1e-3)
    t1 = float(s.t[moving[-1]]) if moving.size else float(s.t[-1])
    return t0, max(t1, t0)


def regular_instants(t0, t1, frames=40):
    """Regular instants t0..t1 (s) a round step apart (1, 2, 2.5, 5 x 10^k), about
    ``frames`` of them; returns (instants, step)."""
    span = max(t1 - t0, 1e-9)
    raw = span / frames
    steps = [1, 2, 2.5, 5]
    exp = 10 ** math.floor(math.log10(raw))
    step = min((m * exp for m in steps + [10]), key=lambda v: abs(v - raw))
    return np.arange(t0, t1 + 1e-9, step), step


def sample(t, values, instants):
    """The rows of ``values`` at the first sample times at or after ``instants``."""
    idx = np.clip(np.searchsorted(t, instants), 0, len(t) - 1)
    return values[idx], t[idx]


def finish_plane(ax):
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def stroboscopic_frames(ctx: FigureContext, frames: int = 40):
    """The recorded configurations at regular instants of the motion window.

    Returns
    -------
    q : ndarray, shape (k, n)
        Finite joint positions at the instants (robot order).
    tq : ndarray, shape (k,)
        Their sample times, s.
    step : float
        The instants' spacing, s.
    """
    s = ctx.run.states
    instants, step = regular_instants(*motion_window(ctx), frames=frames)
    q, tq = sample(s.t, s["position"], instants)
    ok = np.all(np.isfinite(q), axis=1)
    return q[ok], tq[ok], step
