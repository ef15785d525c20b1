"""Gravity arms (Pendubot, Acrobot) swinging up to the upright and balancing (issue 16).

Each drawer takes a :class:`~uam_experiments.figures.context.FigureContext` and returns a
``Figure``. Angles in rad (q = 0 hangs, (pi, 0) is upright, q2 relative to link 1),
torques in N m, energy in J, heights in m above the mount.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.models.closed_form import closed_form_model
from uam_experiments.figures.context import FigureContext
from uam_experiments.figures.style import new_figure, phase_legend
from uam_experiments.figures.time_axes import decorate
from uam_experiments.leaderboard_score import HEIGHT_FRACTION, end_effector_height

_PAPER = "Table I, rows 3-4 (R_u R_a, R_a R_u under gravity); RealAI Gym leaderboard task"


def _score_line(ctx: FigureContext) -> str:
    board = ctx.summary.get("leaderboard") or {}
    if not board:
        return ""
    c = board["criteria"]
    return (f"swing-up time {c['swingup_time']:.3f} s, Real AI Score v2 "
            f"{board['score_v2']:.3f} (v1 {board['score_v1']:.3f})")


def _finish(ctx: FigureContext, fig, ax, ylabel: str, what: str, legend="lower right"):
    """Label, grid and legend of a one-axis figure, phases shaded, titled; returns it."""
    ax.set_ylabel(ylabel)
    ax.set_xlabel("time t [s]")
    ax.grid(alpha=0.3)
    ax.legend(loc=legend, fontsize=8)
    handles = decorate(ctx, [ax])
    fig.suptitle(ctx.title(f"Swing-up and balance: {what}", _PAPER, _score_line(ctx)))
    phase_legend(fig, handles)
    return fig


def joint_angles(ctx: FigureContext):
    """q1, q2 (unwrapped) with the upright levels pi + 2 pi k and 2 pi k."""
    s, robot = ctx.run.states, ctx.robot
    fig, axes = new_figure(2, 1)
    for i, goal in enumerate((math.pi, 0.0)):
        ax = axes[i, 0]
        q = np.unwrap(s["position"][:, i])
        ax.plot(s.t, q, color="C0", lw=1.3, label=robot.joint_names[i])
        lo, hi = float(np.min(q)), float(np.max(q))
        upright = "\u03c0" if goal else "0"
        for k in range(math.floor((lo - goal) / (2 * math.pi)),
                       math.ceil((hi - goal) / (2 * math.pi)) + 1):
            ax.axhline(goal + 2 * math.pi * k, color="k", ls=":", lw=0.9,
                       label=None if k else f"upright {robot.joint_names[i]} = {upright} "
                                            "(+ 2\u03c0k)")
        passive = "" if robot.actuated[i] else " (passive)"
        ax.set_ylabel(f"{robot.joint_names[i]}{passive} [rad]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time t [s]")
    handles = decorate(ctx, axes[:, 0])
    fig.suptitle(ctx.title("Swing-up and balance: joint angles", _PAPER, _score_line(ctx)))
    phase_legend(fig, handles)
    return fig


def torque(ctx: FigureContext):
    """The applied torque of the one motor, with its limit."""
    s, robot = ctx.run.states, ctx.robot
    j = int(np.flatnonzero(robot.actuated)[0]) if any(robot.actuated) else 0
    fig, axes = new_figure(1, 1)
    ax = axes[0, 0]
    ax.plot(s.t, s["effort"][:, j], color="C1", lw=1.1,
            label=f"\u03c4 applied on {robot.joint_names[j]}")
    for i in range(robot.n):
        if i != j and robot.actuated[i] and np.nanmax(np.abs(s["effort"][:, i])) > 0:
            ax.plot(s.t, s["effort"][:, i], color="C4", lw=0.9,
                    label=f"\u03c4 applied on {robot.joint_names[i]}")
    limit = float(robot.effort_limit[j])
    for sign in (1, -1):
        ax.axhline(sign * limit, color="r", ls="--", lw=0.8,
                   label=None if sign < 0 else f"limit \u00b1{limit:g} N m")
    peak = float(np.nanmax(np.abs(s["effort"][:, j]))) if len(s) else 0.0
    ax.set_title(f"peak |\u03c4| = {peak:.3g} N m", fontsize=9)
    return _finish(ctx, fig, ax, "\u03c4 [N m]", "motor torque", legend="upper right")


def energy(ctx: FigureContext):
    """Total mechanical energy against the upright's (the swing-up's target)."""
    s, robot = ctx.run.states, ctx.robot
    model = closed_form_model(robot)
    E = np.array([model.energy(q, v) for q, v in zip(s["position"], s["velocity"])])
    E_up = model.potential_energy([math.pi, 0.0])
    fig, axes = new_figure(1, 1)
    ax = axes[0, 0]
    ax.plot(s.t, E, color="C2", lw=1.2, label="E = T + V (robot file's model)")
    ax.axhline(E_up, color="k", ls=":", lw=0.9, label=f"upright at rest: {E_up:.3f} J")
    return _finish(ctx, fig, ax, "E [J]", "mechanical energy")


def end_effector(ctx: FigureContext):
    """End-effector height above the mount, with the leaderboard's success threshold."""
    s, robot = ctx.run.states, ctx.robot
    l1, l2 = (float(v) for v in robot.link_length[:2])
    y = end_effector_height(s["position"], l1, l2)
    threshold = HEIGHT_FRACTION * (l1 + l2)
    fig, axes = new_figure(1, 1)
    ax = axes[0, 0]
    ax.plot(s.t, y, color="C0", lw=1.2, label="end-effector height")
    ax.axhline(threshold, color="r", ls="--", lw=0.9,
               label=f"success threshold {HEIGHT_FRACTION:g} (l1 + l2) = {threshold:.3g} m")
    ax.axhline(l1 + l2, color="k", ls=":", lw=0.8, label="upright")
    board = ctx.summary.get("leaderboard") or {}
    if board and board["criteria"]["success"]:
        ax.axvline(board.get("start_s", 0.0) + board["criteria"]["swingup_time"], color="C3",
                   lw=0.9,
                   label="swing-up time (above for good)")
    return _finish(ctx, fig, ax, "height [m]", "end-effector height")
