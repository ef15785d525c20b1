"""P_a R_u set-point regulation by iterative steering: the paper's Figs. 9-11 (12-14 with
friction).

Each drawer takes a :class:`~uam_experiments.figures.context.FigureContext` and returns a
``Figure``, or None when its data was not recorded. Joint 1 is the actuated prism
(m, N), joint 2 the passive hinge (rad).
"""

from __future__ import annotations

import math

import numpy as np

from uam_experiments.figures.context import FigureContext
from uam_experiments.figures.style import effort_unit, new_figure, phase_legend, unit
from uam_experiments.figures.time_axes import decorate


def _paper(ctx: FigureContext, figs):
    """The paper figure cited: ``figs`` = (without friction, with friction)."""
    friction = "friction" in (ctx.name or "") or ctx.paper.startswith("Figs. 12")
    if ctx.paper and ctx.paper.startswith("Figs."):
        return f"Fig. {figs[1] if friction else figs[0]}"
    if ctx.fault_experiment:
        return f"Fig. {figs[0]} (after an actuator fault, Sect. VIII)"
    return f"Fig. {figs[0]}"


def goal_levels(robot, i, goal, values):
    """The goal of joint i as drawn (robot units).

    For a hinge every goal + 2 pi k within the range of ``values`` (the laws regulate
    hinges modulo 2 pi), and at least the one nearest the last finite value.
    """
    if robot.joint_types[i] != "hinge":
        return [float(goal)]
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return [float(goal)]
    two_pi = 2.0 * math.pi
    lo, hi = float(v.min()), float(v.max())
    ks = range(math.ceil((lo - goal) / two_pi), math.floor((hi - goal) / two_pi) + 1)
    levels = [goal + two_pi * k for k in ks]
    nearest = goal + two_pi * round((v[-1] - goal) / two_pi)
    if nearest not in levels:
        levels.append(nearest)
    return sorted(levels)


def joint_positions(ctx: FigureContext):
    """q1, q2 with the controller's references and the goal (Fig. 9 / 12)."""
    run, robot = ctx.run, ctx.robot
    s = run.states
    n = min(robot.n, 2)
    fig, axes = new_figure(n, 1)
    ref = run.status["reference_position"] if ctx.has_status else None
    for i in range(n):
        ax = axes[i, 0]
        name = robot.joint_names[i]
        ax.plot(s.t, s["position"][:, i], color="C0", lw=1.4, label=f"{name}")
        if ref is not None and np.isfinite(ref[:, i]).any():
            ax.plot(run.status.t, ref[:, i], color="C3", ls="--", lw=1.1,
                    label=f"{name}d (controller reference)")
        if ctx.goal.size > i:
            levels = goal_levels(robot, i, ctx.goal[i], s["position"][:, i])
            for j, level in enumerate(levels):
                ax.axhline(level, color="k", ls=":", lw=0.9,
                           label=None if j else (f"goal {ctx.goal[i]:.4g}" + (
                               " (+ 2\u03c0k)" if robot.joint_types[i] == "hinge" else "")))
        ax.set_ylabel(f"{name} [{unit(robot, i)}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time t [s]")
    handles = decorate(ctx, axes[:, 0])
    fig.suptitle(ctx.title("Set-point regulation: joint positions (\u2014) and references (--)",
                           _paper(ctx, (9, 12))))
    phase_legend(fig, handles)
    return fig


def joint_velocities(ctx: FigureContext):
    """q1', q2' with the controller's reference velocities (Fig. 10 / 13)."""
    run, robot = ctx.run, ctx.robot
    s = run.states
    n = min(robot.n, 2)
    fig, axes = new_figure(n, 1)
    refv = run.status["reference_velocity"] if ctx.has_status else None
    for i in range(n):
        ax = axes[i, 0]
        name = robot.joint_names[i]
        ax.plot(s.t, s["velocity"][:, i], color="C0", lw=1.4, label=f"{name}'")
        if refv is not None and np.isfinite(refv[:, i]).any():
            ax.plot(run.status.t, refv[:, i], color="C3", ls="--", lw=1.0,
                    label=f"{name}d' (controller reference)")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(f"{name}' [{unit(robot, i, 1)}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time t [s]")
    handles = decorate(ctx, axes[:, 0])
    fig.suptitle(ctx.title("Set-point regulation: joint velocities", _paper(ctx, (10, 13))))
    phase_legend(fig, handles)
    return fig


def acceleration_and_force(ctx: FigureContext):
    """The PFL input a of the prism and the force tau_a applied on it (Fig. 11 / 14)."""
    run, robot = ctx.run, ctx.robot
    if not ctx.has_status:
        return None
    st, s = run.status, run.states
    acc = np.asarray(st["acceleration"], dtype=float)
    fig, axes = new_figure(2, 1)
    ax = axes[0, 0]
    ax.plot(st.t, acc[:, 0], color="C2", lw=1.2, label=f"a (PFL input of {robot.joint_names[0]})")
    ax.set_ylabel(f"a [{unit(robot, 0, 2)}]")
    if not np.isfinite(acc[:, 0]).any():
        ax.text(0.5, 0.5, "no acceleration command recorded", transform=ax.transAxes,
                ha="center", va="center")
    ax = axes[1, 0]
    force_unit = effort_unit(robot, 0)
    ax.plot(s.t, s["effort"][:, 0], color="C1", lw=1.2,
            label=f"\u03c4_a applied on {robot.joint_names[0]}")
    for i in range(1, robot.n):
        if robot.actuated[i] and np.nanmax(np.abs(s["effort"][:, i])) > 0:
            ax.plot(s.t, s["effort"][:, i], color="C4", lw=0.9, alpha=0.8,
                    label=f"effort applied on {robot.joint_names[i]} "
                          f"[{effort_unit(robot, i)}]")
    limit = robot.effort_limit[0]
    ax.set_ylabel(f"\u03c4_a [{force_unit}]")
    ax.set_xlabel("time t [s]")
    peak = np.nanmax(np.abs(s["effort"][:, 0])) if len(s) else 0.0
    ax.set_title(f"peak |\u03c4_a| = {peak:.3g} {force_unit} (limit {limit:.3g})", fontsize=9)
    peak_a = np.nanmax(np.abs(acc[:, 0])) if np.isfinite(acc[:, 0]).any() else 0.0
    axes[0, 0].set_title(f"peak |a| = {peak_a:.3g} {unit(robot, 0, 2)}", fontsize=9)
    for a in axes[:, 0]:
        a.axhline(0.0, color="k", lw=0.6)
        a.grid(alpha=0.3)
        a.legend(loc="upper right", fontsize=8)
    handles = decorate(ctx, axes[:, 0])
    fig.suptitle(ctx.title("Set-point regulation: first joint acceleration a and force "
                           "\u03c4_a", _paper(ctx, (11, 14))))
    phase_legend(fig, handles)
    return fig
