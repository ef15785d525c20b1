"""Fault experiments of either robot: generalized-momentum residuals (the paper's Sect. VIII)."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from uam_experiments.figures.context import FigureContext, experiment_value
from uam_experiments.figures.style import effort_unit, phase_legend
from uam_experiments.figures.time_axes import mark_events, shade_phases


def _joint_tag(name, injected, detected, actuated):
    tag = ("injected fault" if name in injected else "") + \
        (" \u2014 detected" if name in detected else "")
    if name in detected and name not in injected:
        tag = "detected, but no fault injected"
    if not actuated:
        tag = (tag + "; " if tag else "") + "passive joint"
    return tag.strip(" \u2014")


def residuals(ctx: FigureContext):
    """Residual and threshold per joint: the whole run and zooms on the fault events.

    Drawn for a fault experiment (injected or detected: a false alarm shows here too)
    whose supervisor state was recorded; residuals in the joint's effort unit.
    """
    run, robot = ctx.run, ctx.robot
    sv = run.supervisor
    if not ctx.fault_experiment or sv is None or len(sv) == 0 or "residuals" not in sv.columns:
        return None
    r = np.asarray(sv["residuals"], dtype=float)
    thr = np.asarray(sv["thresholds"], dtype=float) if "thresholds" in sv.columns else \
        np.full_like(r, np.nan)
    if not np.isfinite(r).any():
        return None
    windows = ctx.fault_windows()
    cols = 1 + len(windows)
    n = robot.n
    fig = Figure(figsize=(4.5 + 3.6 * cols, 1.9 * n + 2.2), layout="constrained")
    axes = fig.subplots(n, cols, squeeze=False, sharex="col")
    injected = set(experiment_value(ctx.experiment, "faults.joints", []) or [])
    detected = {f.get("joint") for f in run.faults or []}
    handles = []
    for c in range(cols):
        window = windows[c - 1] if c else None
        inside = np.ones(len(sv), bool) if window is None else \
            (sv.t >= window[0]) & (sv.t <= window[1])
        for i in range(n):
            ax = axes[i, c]
            name = robot.joint_names[i]
            t, ri, ti = sv.t[inside], r[inside, i], thr[inside, i]
            ax.plot(t, ri, color="C3" if name in injected else "C0", lw=1.1,
                    marker="." if window is not None else None, ms=3,
                    label="residual r (supervisor samples)")
            if np.isfinite(ti).any():
                ax.plot(t, ti, color="k", ls="--", lw=0.9, label="\u00b1 threshold")
                ax.plot(t, -ti, color="k", ls="--", lw=0.9)
            ax.axhline(0.0, color="k", lw=0.4)
            ax.set_ylabel(f"r_{name} [{effort_unit(robot, i)}]")
            ax.grid(alpha=0.3)
            h = shade_phases(ctx, ax, *(window or (None, None)))
            h += mark_events(ctx, ax)
            if window is not None:
                ax.set_xlim(*window)
            if i == 0 and c == 0:
                handles = h
            if i == 0:
                ax.set_title("whole run" if window is None else
                             f"zoom: t in [{window[0]:.2f}, {window[1]:.2f}] s", fontsize=9)
                ax.legend(loc="upper right", fontsize=7)
            tag = _joint_tag(name, injected, detected, robot.actuated[i])
            if tag:
                ax.text(0.01, 0.95, tag, transform=ax.transAxes, fontsize=8, color="C3",
                        va="top")
        axes[-1, c].set_xlabel("time t [s]")
    if windows:
        # The legend must also name the events of the later windows.
        seen = {h.get_label() for h in handles}
        for c in range(1, cols):
            for h in mark_events(ctx, axes[0, c]):
                if h.get_label() not in seen:
                    seen.add(h.get_label())
                    handles.append(h)
    delays = [f"{d['joint']} {1e3 * d['detection_delay_s']:.0f} ms"
              for d in ctx.summary.get("detected_faults", []) or []
              if isinstance(d.get("detection_delay_s"), (int, float))
              and math.isfinite(d["detection_delay_s"])]
    extra = f"detection delay after the injected onset: {', '.join(delays)}" if delays else ""
    fig.suptitle(ctx.title("Generalized-momentum residuals and detection thresholds per joint",
                           "Sect. VIII, fault-tolerant control", extra))
    phase_legend(fig, handles)
    return fig
