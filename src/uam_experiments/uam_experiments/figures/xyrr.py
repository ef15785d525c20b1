"""(XY)_a(RR)_u planning and tracking by dynamic feedback linearization: the paper's
Figs. 3-7.

Each drawer takes a :class:`~uam_experiments.figures.context.FigureContext` and returns a
``Figure``, or None when its data was not recorded. ``q4`` is relative to link 3; the
links are drawn from the base of link 3 (x, y) to CP3 and from CP3 to CP4
(:func:`~uam_control.models.xyrr_kinematics.link_points`); lengths in m, time in s.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.models.xyrr_kinematics import link_points
from uam_experiments.analysis import output_errors as cp4_output_errors
from uam_experiments.figures.context import FigureContext
from uam_experiments.figures.motion_window import finish_plane, motion_window, plan_times, \
    stroboscopic_frames
from uam_experiments.figures.style import finite_rows, new_figure, phase_legend, \
    time_colorbar, time_colours
from uam_experiments.figures.time_axes import decorate
from uam_experiments.rr_kinematics import choose_rr_arm, rr_forward_kinematics, \
    rr_inverse_kinematics


def _paper(ctx: FigureContext, fig_no):
    extra = " (after an actuator fault, Sect. VIII)" if ctx.fault_experiment else ""
    return f"Fig. {fig_no}{extra}"


def _rotation_text(ctx: FigureContext):
    q = ctx.run.states["position"]
    if len(q) < 2:
        return ""
    r3 = math.degrees(np.unwrap(q[:, 2])[-1] - q[0, 2])
    r4 = math.degrees(np.unwrap(q[:, 2] + q[:, 3])[-1] - (q[0, 2] + q[0, 3]))
    return f"link 3 turns {r3:+.0f}\u00b0, link 4 {r4:+.0f}\u00b0 (+: counterclockwise)"


def cp4_outputs(ctx: FigureContext):
    """z1, z2 of CP4, planned and measured, against time (Fig. 3)."""
    run, robot = ctx.run, ctx.robot
    s = run.states
    _, _, z = link_points(robot, s["position"])
    fig, axes = new_figure(1, 1, size=(10.0, 5.8))
    ax = axes[0, 0]
    tp = plan_times(ctx)
    if tp is not None:
        _, _, zp = link_points(robot, run.plan["position"])
        ax.plot(tp, zp[:, 0], color="0.55", lw=4.0, alpha=0.6, label="z_d1 planned")
        ax.plot(tp, zp[:, 1], color="0.55", lw=4.0, alpha=0.6, ls="--", label="z_d2 planned")
    ax.plot(s.t, z[:, 0], color="C0", lw=1.3, label="z1 measured")
    ax.plot(s.t, z[:, 1], color="C3", lw=1.3, ls="--", label="z2 measured")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("CP4 position z [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    handles = decorate(ctx, [ax], iterations=False)
    note = "planned (thick grey) and measured" if tp is not None else \
        "no plan recorded: measured only"
    fig.suptitle(ctx.title("Linearizing outputs: CP4 coordinates z1 (\u2014), z2 (- -)",
                           _paper(ctx, 3), note))
    phase_legend(fig, handles)
    return fig


def cartesian_motion(ctx: FigureContext):
    """Paths of the base of link 3, of CP3 and of CP4 in the plane (Fig. 4)."""
    run, robot = ctx.run, ctx.robot
    s = run.states
    t0, t1 = motion_window(ctx)
    inside = (s.t >= t0) & (s.t <= t1)
    q = s["position"][inside]
    q = q[finite_rows(q)]
    if len(q) < 2:
        return None
    base, cp3, cp4 = link_points(robot, q)
    fig, axes = new_figure(1, 1, size=(9.0, 8.0))
    ax = axes[0, 0]
    ax.plot(base[:, 0], base[:, 1], color="C0", lw=1.5, label="base of link 3 (x, y)")
    ax.plot(cp3[:, 0], cp3[:, 1], color="C2", lw=1.2, label="CP3 (joint of link 4)")
    ax.plot(cp4[:, 0], cp4[:, 1], color="C3", lw=1.5, label="CP4 (linearizing output z)")
    tp = plan_times(ctx)
    if tp is not None:
        _, _, zp = link_points(robot, run.plan["position"])
        ax.plot(zp[:, 0], zp[:, 1], color="k", ls=":", lw=1.0, label="CP4 planned")
    for k, (marker, label) in ((0, ("o", "start")), (-1, ("s", "end"))):
        for pts, c in ((base, "C0"), (cp3, "C2"), (cp4, "C3")):
            ax.plot(*pts[k], marker=marker, color=c, ms=6, mfc="white" if k == 0 else c)
        ax.plot([base[k, 0], cp3[k, 0], cp4[k, 0]], [base[k, 1], cp3[k, 1], cp4[k, 1]],
                color="k", lw=2.2, alpha=0.8, solid_capstyle="round")
    ax.plot([], [], "ko-", mfc="white", label="links 3-4 at the start (o)")
    ax.plot([], [], "ks-", label="links 3-4 at the end (\u25a0)")
    finish_plane(ax)
    fig.suptitle(ctx.title("Cartesian motion of the last two links", _paper(ctx, 4),
                           f"t in [{t0:.1f}, {t1:.1f}] s; {_rotation_text(ctx)}"))
    return fig


def stroboscopic(ctx: FigureContext):
    """Links 3 and 4 at regular instants, coloured by time (Fig. 5)."""
    run, robot = ctx.run, ctx.robot
    s = run.states
    t0, t1 = motion_window(ctx)
    q, tq, step = stroboscopic_frames(ctx)
    if len(q) < 2:
        return None
    base, cp3, cp4 = link_points(robot, q)
    fig, axes = new_figure(1, 1, size=(9.5, 8.0))
    ax = axes[0, 0]
    cmap, norm = time_colours(t0, t1)
    inside = (s.t >= t0) & (s.t <= t1)
    b_all, _, z_all = link_points(robot, s["position"][inside])
    ax.plot(b_all[:, 0], b_all[:, 1], color="0.6", lw=0.8, label="path of the base of link 3")
    ax.plot(z_all[:, 0], z_all[:, 1], color="0.6", lw=0.8, ls="--", label="path of CP4")
    for k in range(len(q)):
        c = cmap(norm(tq[k]))
        ax.plot([base[k, 0], cp3[k, 0]], [base[k, 1], cp3[k, 1]], color=c, lw=1.8)
        ax.plot([cp3[k, 0], cp4[k, 0]], [cp3[k, 1], cp4[k, 1]], color=c, lw=1.1)
        ax.plot(*base[k], "o", color=c, ms=3)
        ax.plot(*cp3[k], "o", color=c, ms=2.5, mfc="white")
    ax.plot([], [], color="k", lw=1.8, label="link 3 (base \u2192 CP3)")
    ax.plot([], [], color="k", lw=1.1, label="link 4 up to CP4 (k4)")
    time_colorbar(fig, ax, cmap, norm)
    finish_plane(ax)
    fig.suptitle(ctx.title("Stroboscopic motion of the last two links", _paper(ctx, 5),
                           f"every {step:g} s, t in [{t0:.1f}, {t1:.1f}] s; "
                           f"{_rotation_text(ctx)}"))
    return fig


def stroboscopic_rrrr(ctx: FigureContext):
    """The same motion by an (RR)_a(RR)_u arm whose first two links reach (x, y) (Fig. 6).

    The arm is chosen by :func:`~uam_experiments.rr_kinematics.choose_rr_arm` for the
    path of (x, y) and drawn on one elbow branch; the title says what was chosen, and
    the largest joint step along the whole path shows that the branch is continuous.
    """
    run, robot = ctx.run, ctx.robot
    s = run.states
    t0, t1 = motion_window(ctx)
    inside = (s.t >= t0) & (s.t <= t1)
    q_all = s["position"][inside]
    q_all = q_all[finite_rows(q_all)]
    if len(q_all) < 2:
        return None
    o, l1, l2 = choose_rr_arm(q_all[:, :2], min_reach=max(robot.link_length[2], 0.1))
    elbow = +1
    q, tq, step = stroboscopic_frames(ctx, frames=25)
    base, cp3, cp4 = link_points(robot, q)
    elbow_pt, _ = rr_forward_kinematics(o, l1, l2, rr_inverse_kinematics(base, o, l1, l2, elbow))
    th_all = rr_inverse_kinematics(q_all[:, :2], o, l1, l2, elbow)
    r = np.hypot(*(q_all[:, :2] - o).T)
    jump = float(np.max(np.abs(np.diff(th_all, axis=0)))) if len(th_all) > 1 else 0.0
    fig, axes = new_figure(1, 1, size=(9.5, 8.5))
    ax = axes[0, 0]
    cmap, norm = time_colours(t0, t1)
    for k in range(len(q)):
        c = cmap(norm(tq[k]))
        ax.plot([o[0], elbow_pt[k, 0], base[k, 0]], [o[1], elbow_pt[k, 1], base[k, 1]],
                color=c, lw=0.9, alpha=0.55)
        ax.plot([base[k, 0], cp3[k, 0]], [base[k, 1], cp3[k, 1]], color=c, lw=1.8)
        ax.plot([cp3[k, 0], cp4[k, 0]], [cp3[k, 1], cp4[k, 1]], color=c, lw=1.1)
        ax.plot(*elbow_pt[k], "o", color=c, ms=2.5)
        ax.plot(*base[k], "o", color=c, ms=3)
    ax.plot(*o, marker="^", color="k", ms=10, ls="none", label=f"base of joint 1 at "
                                                                f"({o[0]:.1f}, {o[1]:.1f}) m")
    ax.plot([], [], color="k", lw=0.9, alpha=0.55, label=f"actuated links 1, 2 "
                                                         f"(L1 = L2 = {l1:.1f} m)")
    ax.plot([], [], color="k", lw=1.8, label="passive link 3")
    ax.plot([], [], color="k", lw=1.1, label="passive link 4 up to CP4")
    time_colorbar(fig, ax, cmap, norm)
    finish_plane(ax)
    branch = "elbow angle q2 > 0 (ccw from link 1)" if elbow > 0 else \
        "elbow angle q2 < 0 (cw from link 1)"
    fig.suptitle(ctx.title(
        "Stroboscopic motion of the (RR)_a(RR)_u manipulator", _paper(ctx, 6),
        f"first two joints assumed rotational: (x, y) of the base of link 3 reached by 2R "
        f"inverse kinematics; every {step:g} s",
        f"chosen: joint 1 at ({o[0]:.1f}, {o[1]:.1f}) m, L1 = L2 = {l1:.1f} m "
        f"(distance to (x, y) in [{r.min():.2f}, {r.max():.2f}] m, reach {l1 + l2:.1f} m)",
        f"one elbow branch on the whole path: {branch}; largest joint step "
        f"{math.degrees(jump):.2f}\u00b0 per sample"),
        fontsize=10)
    return fig


def output_errors(ctx: FigureContext):
    """e = z_d - z of CP4 during the plan, linear and log magnitude (Fig. 7)."""
    return draw_output_errors(ctx, "CP4 output errors", _paper(ctx, 7))


def draw_output_errors(ctx: FigureContext, what: str, paper: str):
    """e = z_d - z of the flat output (the last link's CP) during the plan, linear and log
    magnitude; ``what`` and ``paper`` go into the title."""
    run = ctx.run
    if run.plan is None:
        return None
    errors = cp4_output_errors(run)
    if errors is None or len(errors[0]) == 0:
        return None
    t, e = errors
    t = t + run.plan["start_time"]
    fig, axes = new_figure(2, 1, size=(10.0, 7.0))
    ax = axes[0, 0]
    ax.plot(t, e[:, 0], color="C0", lw=1.3, label="e1 = z_d1 - z1")
    ax.plot(t, e[:, 1], color="C3", lw=1.3, ls="--", label="e2 = z_d2 - z2")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylabel("output error e [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax = axes[1, 0]
    floor = 1e-12  # an exact zero has no logarithm
    ax.semilogy(t, np.maximum(np.abs(e[:, 0]), floor), color="C0", lw=1.0, label="|e1|")
    ax.semilogy(t, np.maximum(np.abs(e[:, 1]), floor), color="C3", lw=1.0, ls="--",
                label="|e2|")
    ax.semilogy(t, np.maximum(np.hypot(e[:, 0], e[:, 1]), floor), color="k", lw=0.8,
                alpha=0.6, label="|e|")
    ax.set_ylabel("|e| [m] (log)")
    ax.set_xlabel("time t [s]")
    ax.grid(alpha=0.3, which="major")
    ax.grid(alpha=0.1, which="minor")
    ax.legend(loc="best", fontsize=8)
    handles = decorate(ctx, axes[:, 0], iterations=False)
    e0, e_end = float(np.hypot(*e[0])), float(np.hypot(*e[-1]))
    fig.suptitle(ctx.title(f"Trajectory tracking: {what} e1 (\u2014), e2 (- -)", paper,
                           f"e = z_d - z; |e| = {e0:.2e} m at the plan start, "
                           f"{e_end:.2e} m at its end (t = {t[-1]:.2f} s)"))
    phase_legend(fig, handles)
    return fig
