"""Planning and tracking on the (XY)_a (nR)_u CP-hinged chains (Table I's DFL family).

The figures of :mod:`.xyrr` for any number of passive links, with or without gravity:
the flat output z (the centre of percussion of the last link, planned and measured), the
paths of every hinge and of z in the plane, a stroboscopic view of the whole chain, and
the output errors. Each drawer takes a
:class:`~uam_experiments.figures.context.FigureContext` and returns a ``Figure`` or None
when its data was not recorded; lengths in m, time in s.
"""

from __future__ import annotations

import numpy as np

from uam_control.models.chain_kinematics import chain_points
from uam_experiments.figures.context import FigureContext
from uam_experiments.figures.motion_window import finish_plane, motion_window, plan_times, \
    stroboscopic_frames
from uam_experiments.figures.style import finite_rows, new_figure, phase_legend, \
    time_colorbar, time_colours
from uam_experiments.figures.time_axes import decorate
from uam_experiments.figures.xyrr import draw_output_errors

__all__ = ["flat_outputs", "cartesian_motion", "stroboscopic", "output_errors"]


def _label(ctx: FigureContext) -> str:
    """E.g. ``(XY)_a (3R)_u, gravity (0, -9.81) m/s^2``."""
    robot = ctx.robot
    hinges = sum(kind == "hinge" for kind in robot.joint_types)
    plane = (f"gravity ({robot.gravity[0]:g}, {robot.gravity[1]:g}) m/s\u00b2"
             if np.any(robot.gravity) else "horizontal plane")
    return f"(XY)_a ({hinges}R)_u, {plane}"


def flat_outputs(ctx: FigureContext):
    """z1, z2 of the last link's CP, planned and measured, against time."""
    run, robot = ctx.run, ctx.robot
    s = run.states
    z = chain_points(robot, s["position"])[:, -1]
    fig, axes = new_figure(1, 1, size=(10.0, 5.8))
    ax = axes[0, 0]
    tp = plan_times(ctx)
    if tp is not None:
        zp = chain_points(robot, run.plan["position"])[:, -1]
        ax.plot(tp, zp[:, 0], color="0.55", lw=4.0, alpha=0.6, label="z_d1 planned")
        ax.plot(tp, zp[:, 1], color="0.55", lw=4.0, alpha=0.6, ls="--", label="z_d2 planned")
    ax.plot(s.t, z[:, 0], color="C0", lw=1.3, label="z1 measured")
    ax.plot(s.t, z[:, 1], color="C3", lw=1.3, ls="--", label="z2 measured")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("CP of the last link, z [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    handles = decorate(ctx, [ax], iterations=False)
    fig.suptitle(ctx.title("Linearizing outputs: the last link's CP, z1 (\u2014), z2 (- -)",
                           _label(ctx)))
    phase_legend(fig, handles)
    return fig


def cartesian_motion(ctx: FigureContext):
    """Paths of the carriage point, of every hinge and of z in the plane."""
    run, robot = ctx.run, ctx.robot
    s = run.states
    t0, t1 = motion_window(ctx)
    inside = (s.t >= t0) & (s.t <= t1)
    q = s["position"][inside]
    q = q[finite_rows(q)]
    if len(q) < 2:
        return None
    pts = chain_points(robot, q)
    fig, axes = new_figure(1, 1, size=(9.0, 8.0))
    ax = axes[0, 0]
    last = pts.shape[1] - 1
    hinges = [name for name, kind in zip(robot.joint_names, robot.joint_types)
              if kind == "hinge"]
    for j in range(pts.shape[1]):
        label = ("carriage (x, y)" if j == 0 else
                 "z: CP of the last link" if j == last else
                 f"joint {hinges[j]} (CP of link {hinges[j - 1]})")
        ax.plot(pts[:, j, 0], pts[:, j, 1], color=f"C{j}", lw=1.5 if j in (0, last) else 1.0,
                label=label)
    tp = plan_times(ctx)
    if tp is not None:
        zp = chain_points(robot, run.plan["position"])[:, -1]
        ax.plot(zp[:, 0], zp[:, 1], color="k", ls=":", lw=1.0, label="z planned")
    for k, marker in ((0, "o"), (-1, "s")):
        ax.plot(pts[k, :, 0], pts[k, :, 1], color="k", lw=2.2, alpha=0.8, marker=marker,
                mfc="white" if k == 0 else "k")
    ax.plot([], [], "ko-", mfc="white", label="chain at the start (o)")
    ax.plot([], [], "ks-", label="chain at the end (\u25a0)")
    finish_plane(ax)
    fig.suptitle(ctx.title("Cartesian motion of the passive chain", _label(ctx),
                           f"t in [{t0:.1f}, {t1:.1f}] s"))
    return fig


def stroboscopic(ctx: FigureContext):
    """The chain at regular instants, coloured by time."""
    run, robot = ctx.run, ctx.robot
    s = run.states
    t0, t1 = motion_window(ctx)
    q, tq, step = stroboscopic_frames(ctx)
    if len(q) < 2:
        return None
    pts = chain_points(robot, q)
    inside = (s.t >= t0) & (s.t <= t1)
    path = chain_points(robot, s["position"][inside])
    fig, axes = new_figure(1, 1, size=(9.5, 8.0))
    ax = axes[0, 0]
    cmap, norm = time_colours(t0, t1)
    ax.plot(path[:, 0, 0], path[:, 0, 1], color="0.6", lw=0.8, label="path of the carriage")
    ax.plot(path[:, -1, 0], path[:, -1, 1], color="0.6", lw=0.8, ls="--", label="path of z")
    for k in range(len(q)):
        c = cmap(norm(tq[k]))
        ax.plot(pts[k, :, 0], pts[k, :, 1], color=c, lw=1.4)
        ax.plot(pts[k, :-1, 0], pts[k, :-1, 1], "o", color=c, ms=2.5, mfc="white")
    time_colorbar(fig, ax, cmap, norm)
    finish_plane(ax)
    fig.suptitle(ctx.title("Stroboscopic motion of the passive chain", _label(ctx),
                           f"every {step:g} s, t in [{t0:.1f}, {t1:.1f}] s; links drawn from "
                           f"hinge to hinge, the last one up to its CP"))
    return fig


def output_errors(ctx: FigureContext):
    """e = z_d - z during the plan, linear and log magnitude."""
    return draw_output_errors(ctx, "output errors", _label(ctx))
