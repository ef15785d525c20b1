"""The paper's figures for one experiment, from its :class:`RunData` (no rclpy, no display).

:func:`draw_figures` writes PNGs into the experiment's output directory and returns their
paths. Two figure sets, chosen by the experiment's ``figures`` field:

``"pr"`` (P_a R_u set-point regulation, paper Figs. 9-11, and 12-14 with friction)
    ``joint_positions.png``    q1, q2 (solid) with the controller's references (dashed)
                               and the goal (dotted), Fig. 9 / 12;
    ``joint_velocities.png``   q1', q2', Fig. 10 / 13;
    ``acceleration_and_force.png``  PFL input a and applied force tau_a of the prism,
                               Fig. 11 / 14;
    ``residuals.png``          (fault experiments) momentum residuals and thresholds;

``"xyrr"`` ((XY)_a(RR)_u planning and tracking, paper Figs. 3-7)
    ``cp4_outputs.png``        z1 (solid), z2 (dashed) of CP4, planned and measured, Fig. 3;
    ``cartesian_motion.png``   paths of the base of link 3, of CP3 and of CP4, Fig. 4;
    ``stroboscopic.png``       links 3 and 4 at regular instants, Fig. 5;
    ``stroboscopic_rrrr.png``  the same motion for an (RR)_a(RR)_u arm whose first two
                               links reach (x, y) by 2R inverse kinematics, Fig. 6;
    ``output_errors.png``      e = z_d - z of CP4 (linear and log magnitude), Fig. 7;
    ``residuals.png``          (fault experiments) as above.

``residuals.png`` is drawn when a fault was injected or one was detected (a false alarm
shows there too), with zooms on the clusters of fault events. The (RR)_a(RR)_u arm of
Fig. 6 is chosen by :func:`choose_rr_arm` (equal links, base found so that the whole path
of (x, y) lies strictly inside the reachable annulus) and drawn on one elbow branch; the
title says what was chosen.

Figures are ``matplotlib.figure.Figure`` objects rendered by the Agg canvas (no pyplot, no
display, nothing global to close); each is cleared once written.

Every time plot shades the controller's phases (``/controller/status`` law and phase),
marks the starts of the contraction iterations, and, for a fault experiment, the fault
onset, its detection and isolation and the law switch. A figure whose data is missing
(no plan, no status, no supervisor state, ...) is skipped; with ``strict=False`` (the
default, what the runner uses) an unexpected error in one figure skips that figure only
(a warning says why), so the others and the summary are never lost.

Conventions (``RunData``): robot joint order, SI units, sim time in s. XYRR: ``q4`` is
relative to link 3 (absolute angle of link 4 = q3 + q4), (x, y) is the base of link 3,
link 3 is drawn up to CP3 = the joint of link 4 (l3 = k3), link 4 up to its centre of
percussion CP4 (k4, the paper's footnote 4).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

DPI = 120

#: Colours of the controller phases (shading); others get the fallback cycle.
PHASE_COLOURS = {
    "alignment": "#4c72b0", "transition": "#dd8452", "contraction": "#55a868",
    "realignment": "#8172b3", "hold": "#8c8c8c", "regulation": "#64b5cd",
    "tracking": "#55a868", "open_loop": "#ccb974", "idle": "#e0e0e0", "brake": "#c44e52",
    "singular_hold": "#c44e52",
}
_FALLBACK = ("#937860", "#da8bc3", "#ccb974", "#64b5cd", "#8c613c")
PHASE_ALPHA = 0.13

EVENT_STYLE = {  # fault events: colour, line style
    "onset": ("#d62728", "-"), "detection": ("#ff7f0e", "--"),
    "isolation": ("#9467bd", "-."), "switch": ("black", ":"),
}


# --------------------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------------------

def draw_figures(experiment, run, summary, out, strict: bool = False) -> list[Path]:
    """Draw the experiment's figure set into ``out``; return the PNGs written.

    Parameters
    ----------
    experiment : Experiment (``experiment["figures"]`` is ``"pr"`` or ``"xyrr"``)
    run : RunData
    summary : dict
        ``summary.json`` as computed so far (used for titles only; may be empty).
    out : path-like
        Output directory (created if needed).
    strict : bool
        Re-raise an error met while drawing a figure (tests) instead of skipping it.
    """
    out = Path(out)
    summary = summary or {}
    if run is None or run.states is None or len(run.states) == 0:
        return []
    try:
        kind = experiment["figures"]
    except (KeyError, TypeError):
        kind = getattr(getattr(run, "robot", None), "structure", "")
    if kind not in FIGURE_SETS:
        warnings.warn(f"experiment_figures: unknown figure set {kind!r}; nothing drawn")
        return []
    ctx = _Context(experiment, run, summary)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for filename, drawer in FIGURE_SETS[kind]:
        fig = None
        try:
            fig = drawer(ctx)
            if fig is None:
                continue
            path = out / filename
            fig.savefig(path, dpi=DPI)
            written.append(path)
        except Exception as error:  # noqa: BLE001 - one figure must not lose the others
            if strict:
                raise
            warnings.warn(f"experiment_figures: {filename} skipped: "
                          f"{type(error).__name__}: {error}")
        finally:
            if fig is not None:
                fig.clear()
    return written


# --------------------------------------------------------------------------------------
# shared context: phases, iterations, fault events
# --------------------------------------------------------------------------------------

def _get(experiment, key, default=None):
    try:
        return experiment[key]
    except (KeyError, TypeError, AttributeError):
        return default


class _Context:
    """What every figure needs, computed once."""

    def __init__(self, experiment, run, summary):
        self.experiment = experiment
        self.run = run
        self.summary = summary
        self.robot = run.robot
        self.name = _get(experiment, "name", "") or summary.get("experiment", "")
        self.paper = _get(experiment, "paper_figures", "") or summary.get("paper_figures", "")
        self.goal = np.asarray(_get(experiment, "goal.positions", []) or [], dtype=float)
        st = run.status
        self.has_status = st is not None and len(st) > 0
        self.phases = self._phases() if self.has_status else []
        self.iteration_starts = self._iteration_starts() if self.has_status else []
        self.events = self._fault_events()
        self.fault_experiment = bool(run.faults) or bool(_get(experiment, "faults.joints", []))

    # Phases of the controller, as shaded intervals.
    def _phases(self):
        st = self.run.status
        laws, phases = list(st["law"]), list(st["phase"])
        t = np.asarray(st.t, dtype=float)
        several_laws = len({law for law in laws if law not in ("", "idle")}) > 1
        out = []
        for k in range(len(t)):
            key = (laws[k], phases[k])
            if not out or out[-1]["key"] != key:
                if out:
                    out[-1]["end"] = float(t[k])
                out.append({"key": key, "start": float(t[k]), "end": float(t[k])})
        if out:
            out[-1]["end"] = float(t[-1])
        for iv in out:
            law, phase = iv["key"]
            phase = phase or law or "?"
            iv["phase"] = phase
            iv["label"] = f"{phase} ({law})" if several_laws and law else phase
        return out

    def _iteration_starts(self):
        st = self.run.status
        it = np.asarray(st["iteration"], dtype=float)
        if it.size < 2:
            return []
        k = np.flatnonzero(np.diff(it) > 0) + 1
        return [(float(st.t[j]), int(it[j])) for j in k]

    def _fault_events(self):
        """``[(time, kind, label)]``: onsets, detections, isolations, law switches."""
        events = []
        injected = self.summary.get("injected_faults") or []
        onsets = {}
        for f in injected:
            t = f.get("onset_time", f.get("at_time"))
            if t is not None and math.isfinite(float(t)):
                onsets.setdefault(round(float(t), 6), []).append(f.get("joint", "?"))
        if not onsets:
            for j, t in zip(_get(self.experiment, "faults.joints", []) or [],
                            _get(self.experiment, "faults.at_times", []) or []):
                onsets.setdefault(round(float(t), 6), []).append(j)
        for t, joints in onsets.items():
            events.append((t, "onset", f"injected onset {'+'.join(joints)}"))
        for kind, key, word in (("detection", "detection_time", "detected"),
                                ("isolation", "isolation_time", "isolated")):
            times = {}
            for f in self.run.faults or []:
                t = f.get(key)
                if t is not None and math.isfinite(float(t)):
                    times.setdefault(round(float(t), 6), []).append(
                        f"{f.get('joint', '?')}" + (f" ({f['kind']})" if kind == "detection"
                                                    and f.get("kind") else ""))
            for t, joints in times.items():
                events.append((t, kind, f"{word} {'+'.join(joints)}"))
        if self.has_status and (onsets or self.run.faults):
            laws = list(self.run.status["law"])
            t = self.run.status.t
            for k in range(1, len(laws)):
                if laws[k] != laws[k - 1] and laws[k - 1] not in ("", "idle"):
                    events.append((float(t[k]), "switch", f"law \u2192 {laws[k]}"))
        events.sort()
        return events

    def fault_windows(self, max_windows=2):
        """Zoom windows ``[(t0, t1)]`` around clusters of fault events (at most 2)."""
        if not self.events:
            return []
        clusters = []
        for t, _, _ in self.events:
            if clusters and t - clusters[-1][1] <= 0.5:
                clusters[-1][1] = t
            else:
                clusters.append([t, t])
        t_lo, t_hi = float(self.run.states.t[0]), float(self.run.states.t[-1])
        out = []
        for a, b in clusters[:max_windows]:
            pad = max(0.1, 0.5 * (b - a))
            out.append((max(a - pad, t_lo), min(b + pad, t_hi)))
        return out

    # Decorations -----------------------------------------------------------------------
    def shade(self, ax, t_min=None, t_max=None):
        """Shade the phases; return legend handles (one per label)."""
        handles, seen = [], {}
        fallback = iter(_FALLBACK * 10)
        for iv in self.phases:
            a, b = iv["start"], iv["end"]
            if t_max is not None and a > t_max or t_min is not None and b < t_min:
                continue
            colour = PHASE_COLOURS.get(iv["phase"])
            if iv["label"] in seen:
                colour = seen[iv["label"]]
            elif colour is None:
                colour = next(fallback)
            if iv["label"] not in seen:
                seen[iv["label"]] = colour
                handles.append(Patch(facecolor=colour, alpha=0.35, label=iv["label"]))
            if b > a:
                ax.axvspan(a, b, color=colour, alpha=PHASE_ALPHA, lw=0, zorder=0)
        return handles

    def mark_iterations(self, ax):
        if not self.iteration_starts:
            return []
        for t, _ in self.iteration_starts:
            ax.axvline(t, color="#2f6b3a", lw=0.6, alpha=0.6, zorder=1)
        n = len(self.iteration_starts)
        return [Line2D([], [], color="#2f6b3a", lw=0.8,
                       label=f"contraction iteration starts ({n})")]

    def mark_events(self, ax):
        handles, seen = [], set()
        for t, kind, label in self.events:
            colour, style = EVENT_STYLE[kind]
            ax.axvline(t, color=colour, ls=style, lw=1.3, zorder=3)
            if label not in seen:
                seen.add(label)
                handles.append(Line2D([], [], color=colour, ls=style, lw=1.3,
                                      label=f"{label} at {t:.3f} s"))
        return handles

    def decorate(self, axes, iterations=True):
        """Phases, iterations and fault events on each axis; return the legend handles."""
        handles = []
        for i, ax in enumerate(axes):
            h = self.shade(ax)
            h += self.mark_iterations(ax) if iterations else []
            h += self.mark_events(ax)
            if i == 0:
                handles = h
        return handles

    def title(self, what, paper, *details):
        """``what — experiment`` / detail lines / ``(cf. paper ...)``."""
        name = f" \u2014 {self.name}" if self.name else ""
        lines = [f"{what}{name}", *[d for d in details if d], f"(cf. paper {paper})"]
        return "\n".join(lines)


def _figure(rows=1, cols=1, size=(10.0, 6.5), sharex=True, **kw):
    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False, **kw)
    return fig, axes


def _phase_legend(fig, handles):
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3),
                   fontsize=8, frameon=False)


def _finite_rows(values):
    values = np.asarray(values, dtype=float)
    return np.isfinite(values).all(axis=tuple(range(1, values.ndim))) if values.ndim > 1 \
        else np.isfinite(values)


def _goal_levels(robot, i, goal, values):
    """The goal of joint i as drawn: for a hinge every goal + 2 pi k in the data's range
    (the laws regulate hinges modulo 2 pi), at least the one nearest the last value."""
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


def _effort_unit(robot, i):
    return "N" if robot.joint_types[i] != "hinge" else "N m"


def _unit(robot, i, derivative=0):
    base = "m" if robot.joint_types[i] != "hinge" else "rad"
    return base + ("", "/s", "/s\u00b2")[derivative]


# --------------------------------------------------------------------------------------
# PR figure set (Figs. 9-14)
# --------------------------------------------------------------------------------------

def _pr_paper(ctx, figs):
    friction = "friction" in (ctx.name or "") or ctx.paper.startswith("Figs. 12")
    if ctx.paper and ctx.paper.startswith("Figs."):
        return f"Fig. {figs[1] if friction else figs[0]}"
    if ctx.fault_experiment:
        return f"Fig. {figs[0]} (after an actuator fault, Sect. VIII)"
    return f"Fig. {figs[0]}"


def pr_joint_positions(ctx):
    run, robot = ctx.run, ctx.robot
    s = run.states
    n = min(robot.n, 2)
    fig, axes = _figure(n, 1)
    ref = run.status["reference_position"] if ctx.has_status else None
    for i in range(n):
        ax = axes[i, 0]
        name = robot.joint_names[i]
        ax.plot(s.t, s["position"][:, i], color="C0", lw=1.4, label=f"{name}")
        if ref is not None and np.isfinite(ref[:, i]).any():
            ax.plot(run.status.t, ref[:, i], color="C3", ls="--", lw=1.1,
                    label=f"{name}d (controller reference)")
        if ctx.goal.size > i:
            levels = _goal_levels(robot, i, ctx.goal[i], s["position"][:, i])
            for j, level in enumerate(levels):
                ax.axhline(level, color="k", ls=":", lw=0.9,
                           label=None if j else (f"goal {ctx.goal[i]:.4g}" + (
                               " (+ 2\u03c0k)" if robot.joint_types[i] == "hinge" else "")))
        ax.set_ylabel(f"{name} [{_unit(robot, i)}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time t [s]")
    handles = ctx.decorate(axes[:, 0])
    fig.suptitle(ctx.title("Set-point regulation: joint positions (\u2014) and references (--)",
                           _pr_paper(ctx, (9, 12))))
    _phase_legend(fig, handles)
    return fig


def pr_joint_velocities(ctx):
    run, robot = ctx.run, ctx.robot
    s = run.states
    n = min(robot.n, 2)
    fig, axes = _figure(n, 1)
    refv = run.status["reference_velocity"] if ctx.has_status else None
    for i in range(n):
        ax = axes[i, 0]
        name = robot.joint_names[i]
        ax.plot(s.t, s["velocity"][:, i], color="C0", lw=1.4, label=f"{name}'")
        if refv is not None and np.isfinite(refv[:, i]).any():
            ax.plot(run.status.t, refv[:, i], color="C3", ls="--", lw=1.0,
                    label=f"{name}d' (controller reference)")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(f"{name}' [{_unit(robot, i, 1)}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time t [s]")
    handles = ctx.decorate(axes[:, 0])
    fig.suptitle(ctx.title("Set-point regulation: joint velocities", _pr_paper(ctx, (10, 13))))
    _phase_legend(fig, handles)
    return fig


def pr_acceleration_and_force(ctx):
    run, robot = ctx.run, ctx.robot
    if not ctx.has_status:
        return None
    st, s = run.status, run.states
    acc = np.asarray(st["acceleration"], dtype=float)
    fig, axes = _figure(2, 1)
    ax = axes[0, 0]
    ax.plot(st.t, acc[:, 0], color="C2", lw=1.2, label=f"a (PFL input of {robot.joint_names[0]})")
    ax.set_ylabel(f"a [{_unit(robot, 0, 2)}]")
    if not np.isfinite(acc[:, 0]).any():
        ax.text(0.5, 0.5, "no acceleration command recorded", transform=ax.transAxes,
                ha="center", va="center")
    ax = axes[1, 0]
    unit = _effort_unit(robot, 0)
    ax.plot(s.t, s["effort"][:, 0], color="C1", lw=1.2,
            label=f"\u03c4_a applied on {robot.joint_names[0]}")
    for i in range(1, robot.n):
        if robot.actuated[i] and np.nanmax(np.abs(s["effort"][:, i])) > 0:
            ax.plot(s.t, s["effort"][:, i], color="C4", lw=0.9, alpha=0.8,
                    label=f"effort applied on {robot.joint_names[i]} "
                          f"[{_effort_unit(robot, i)}]")
    limit = robot.effort_limit[0]
    ax.set_ylabel(f"\u03c4_a [{unit}]")
    ax.set_xlabel("time t [s]")
    peak = np.nanmax(np.abs(s["effort"][:, 0])) if len(s) else 0.0
    ax.set_title(f"peak |\u03c4_a| = {peak:.3g} {unit} (limit {limit:.3g})", fontsize=9)
    peak_a = np.nanmax(np.abs(acc[:, 0])) if np.isfinite(acc[:, 0]).any() else 0.0
    axes[0, 0].set_title(f"peak |a| = {peak_a:.3g} {_unit(robot, 0, 2)}", fontsize=9)
    for a in axes[:, 0]:
        a.axhline(0.0, color="k", lw=0.6)
        a.grid(alpha=0.3)
        a.legend(loc="upper right", fontsize=8)
    handles = ctx.decorate(axes[:, 0])
    fig.suptitle(ctx.title("Set-point regulation: first joint acceleration a and force "
                           "\u03c4_a", _pr_paper(ctx, (11, 14))))
    _phase_legend(fig, handles)
    return fig


# --------------------------------------------------------------------------------------
# Residuals (fault experiments, either set)
# --------------------------------------------------------------------------------------

def residuals(ctx):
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
    injected = set(_get(ctx.experiment, "faults.joints", []) or [])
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
            ax.set_ylabel(f"r_{name} [{_effort_unit(robot, i)}]")
            ax.grid(alpha=0.3)
            h = ctx.shade(ax, *(window or (None, None)))
            h += ctx.mark_events(ax)
            if window is not None:
                ax.set_xlim(*window)
            if i == 0 and c == 0:
                handles = h
            if i == 0:
                ax.set_title("whole run" if window is None else
                             f"zoom: t in [{window[0]:.2f}, {window[1]:.2f}] s", fontsize=9)
                ax.legend(loc="upper right", fontsize=7)
            tag = ("injected fault" if name in injected else "") + \
                (" \u2014 detected" if name in detected else "")
            if name in detected and name not in injected:
                tag = "detected, but no fault injected"
            if not robot.actuated[i]:
                tag = (tag + "; " if tag else "") + "passive joint"
            if tag:
                ax.text(0.01, 0.95, tag.strip(" \u2014"), transform=ax.transAxes, fontsize=8,
                        color="C3", va="top")
        axes[-1, c].set_xlabel("time t [s]")
    if windows:
        # The legend must also name the events of the later windows.
        seen = {h.get_label() for h in handles}
        for c in range(1, cols):
            for h in ctx.mark_events(axes[0, c]):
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
    _phase_legend(fig, handles)
    return fig


# --------------------------------------------------------------------------------------
# XYRR figure set (Figs. 3-7)
# --------------------------------------------------------------------------------------

def xyrr_points(robot, q):
    """(base, CP3, CP4) of the XYRR robot, each (k, 2); q (k, 4), q4 relative to link 3."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    l3 = robot.link_length[2]
    k4 = robot.centre_of_percussion(3)
    th3, th4 = q[:, 2], q[:, 2] + q[:, 3]
    base = q[:, :2]
    cp3 = base + l3 * np.stack([np.cos(th3), np.sin(th3)], axis=1)
    cp4 = cp3 + k4 * np.stack([np.cos(th4), np.sin(th4)], axis=1)
    return base, cp3, cp4


def _plan_times(ctx):
    plan = ctx.run.plan
    if plan is None or len(plan.get("t", [])) == 0:
        return None
    return plan["start_time"] + np.asarray(plan["t"], dtype=float)


def _motion_window(ctx):
    """(t0, t1) of the motion to draw: the start up to the plan's end (or the last motion)."""
    s = ctx.run.states
    t0 = float(s.t[0])
    tp = _plan_times(ctx)
    if tp is not None:
        return t0, float(min(tp[-1], s.t[-1]))
    speed = np.nanmax(np.abs(s["velocity"]), axis=1)
    moving = np.flatnonzero(speed > 1e-3)
    t1 = float(s.t[moving[-1]]) if moving.size else float(s.t[-1])
    return t0, max(t1, t0)


def _xyrr_paper(ctx, fig_no):
    extra = " (after an actuator fault, Sect. VIII)" if ctx.fault_experiment else ""
    return f"Fig. {fig_no}{extra}"


def xyrr_cp4_outputs(ctx):
    run, robot = ctx.run, ctx.robot
    s = run.states
    _, _, z = xyrr_points(robot, s["position"])
    fig, axes = _figure(1, 1, size=(10.0, 5.8))
    ax = axes[0, 0]
    tp = _plan_times(ctx)
    if tp is not None:
        _, _, zp = xyrr_points(robot, run.plan["position"])
        ax.plot(tp, zp[:, 0], color="0.55", lw=4.0, alpha=0.6, label="z_d1 planned")
        ax.plot(tp, zp[:, 1], color="0.55", lw=4.0, alpha=0.6, ls="--", label="z_d2 planned")
    ax.plot(s.t, z[:, 0], color="C0", lw=1.3, label="z1 measured")
    ax.plot(s.t, z[:, 1], color="C3", lw=1.3, ls="--", label="z2 measured")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("CP4 position z [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    handles = ctx.decorate([ax], iterations=False)
    note = "planned (thick grey) and measured" if tp is not None else \
        "no plan recorded: measured only"
    fig.suptitle(ctx.title("Linearizing outputs: CP4 coordinates z1 (\u2014), z2 (- -)",
                           _xyrr_paper(ctx, 3), note))
    _phase_legend(fig, handles)
    return fig


def xyrr_cartesian_motion(ctx):
    run, robot = ctx.run, ctx.robot
    s = run.states
    t0, t1 = _motion_window(ctx)
    inside = (s.t >= t0) & (s.t <= t1)
    q = s["position"][inside]
    q = q[_finite_rows(q)]
    if len(q) < 2:
        return None
    base, cp3, cp4 = xyrr_points(robot, q)
    fig, axes = _figure(1, 1, size=(9.0, 8.0))
    ax = axes[0, 0]
    ax.plot(base[:, 0], base[:, 1], color="C0", lw=1.5, label="base of link 3 (x, y)")
    ax.plot(cp3[:, 0], cp3[:, 1], color="C2", lw=1.2, label="CP3 (joint of link 4)")
    ax.plot(cp4[:, 0], cp4[:, 1], color="C3", lw=1.5, label="CP4 (linearizing output z)")
    tp = _plan_times(ctx)
    if tp is not None:
        _, _, zp = xyrr_points(robot, run.plan["position"])
        ax.plot(zp[:, 0], zp[:, 1], color="k", ls=":", lw=1.0, label="CP4 planned")
    for k, (marker, label) in ((0, ("o", "start")), (-1, ("s", "end"))):
        for pts, c in ((base, "C0"), (cp3, "C2"), (cp4, "C3")):
            ax.plot(*pts[k], marker=marker, color=c, ms=6, mfc="white" if k == 0 else c)
        ax.plot([base[k, 0], cp3[k, 0], cp4[k, 0]], [base[k, 1], cp3[k, 1], cp4[k, 1]],
                color="k", lw=2.2, alpha=0.8, solid_capstyle="round")
    ax.plot([], [], "ko-", mfc="white", label="links 3-4 at the start (o)")
    ax.plot([], [], "ks-", label="links 3-4 at the end (\u25a0)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.suptitle(ctx.title("Cartesian motion of the last two links", _xyrr_paper(ctx, 4),
                           f"t in [{t0:.1f}, {t1:.1f}] s; {_rotation_text(ctx)}"))
    return fig


def _rotation_text(ctx):
    q = ctx.run.states["position"]
    if len(q) < 2:
        return ""
    r3 = math.degrees(np.unwrap(q[:, 2])[-1] - q[0, 2])
    r4 = math.degrees(np.unwrap(q[:, 2] + q[:, 3])[-1] - (q[0, 2] + q[0, 3]))
    return f"link 3 turns {r3:+.0f}\u00b0, link 4 {r4:+.0f}\u00b0 (+: counterclockwise)"


def _instants(t0, t1, frames=40):
    """Regular instants from t0 to t1 with a round step giving about ``frames`` frames."""
    span = max(t1 - t0, 1e-9)
    raw = span / frames
    steps = [1, 2, 2.5, 5]
    exp = 10 ** math.floor(math.log10(raw))
    step = min((m * exp for m in steps + [10]), key=lambda v: abs(v - raw))
    return np.arange(t0, t1 + 1e-9, step), step


def _sample(t, values, instants):
    idx = np.clip(np.searchsorted(t, instants), 0, len(t) - 1)
    return values[idx], t[idx]


def xyrr_stroboscopic(ctx):
    run, robot = ctx.run, ctx.robot
    s = run.states
    t0, t1 = _motion_window(ctx)
    instants, step = _instants(t0, t1)
    q, tq = _sample(s.t, s["position"], instants)
    ok = _finite_rows(q)
    q, tq = q[ok], tq[ok]
    if len(q) < 2:
        return None
    base, cp3, cp4 = xyrr_points(robot, q)
    fig, axes = _figure(1, 1, size=(9.5, 8.0))
    ax = axes[0, 0]
    cmap = _cmap()
    norm = _norm(t0, t1)
    inside = (s.t >= t0) & (s.t <= t1)
    b_all, _, z_all = xyrr_points(robot, s["position"][inside])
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
    _colorbar(fig, ax, cmap, norm)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.suptitle(ctx.title("Stroboscopic motion of the last two links", _xyrr_paper(ctx, 5),
                           f"every {step:g} s, t in [{t0:.1f}, {t1:.1f}] s; "
                           f"{_rotation_text(ctx)}"))
    return fig


def _cmap():
    from matplotlib import colormaps
    return colormaps["viridis"]


def _norm(t0, t1):
    from matplotlib.colors import Normalize
    return Normalize(vmin=t0, vmax=max(t1, t0 + 1e-9))


def _colorbar(fig, ax, cmap, norm):
    from matplotlib.cm import ScalarMappable
    sm = ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, shrink=0.8, label="time t [s]")


def choose_rr_arm(points, margin_out=0.92, margin_in=0.35, min_reach=1.0):
    """Base and link lengths of a 2R arm reaching every point of ``points`` (k, 2).

    Equal links L1 = L2 = L reach the disc of radius 2 L. The base O is searched on a grid
    around the path for the smallest r_max = max |p - O| with r_min >= ``margin_in`` *
    max(r_max, ``min_reach``) (the elbow never folds; a path that hardly moves still gets
    an arm of a visible size), then 2 L = r_max / ``margin_out`` (never stretched): the
    whole path stays strictly inside the workspace, so one elbow branch is continuous.
    Returns ``(O (2,), L1, L2)``.
    """
    p = np.asarray(points, dtype=float)
    p = p[np.isfinite(p).all(axis=1)]
    lo, hi = p.min(axis=0), p.max(axis=0)
    size = max(float(np.max(hi - lo)), 0.1)
    if len(p) > 2000:
        p = p[np.linspace(0, len(p) - 1, 2000).astype(int)]
    best = None
    for step_scale in (1.0, 2.0):
        gx = np.linspace(lo[0] - step_scale * size, hi[0] + step_scale * size, 61)
        gy = np.linspace(lo[1] - step_scale * size, hi[1] + step_scale * size, 61)
        for ox in gx:
            d = np.hypot(p[None, :, 0] - ox, p[None, :, 1] - gy[:, None])  # (61, k)
            r_min, r_max = d.min(axis=1), np.maximum(d.max(axis=1), min_reach)
            ok = (r_min > 0.0) & (r_min >= margin_in * r_max)
            if not ok.any():
                continue
            j = int(np.argmin(np.where(ok, r_max, np.inf)))
            if best is None or r_max[j] < best[0]:
                best = (float(r_max[j]), float(ox), float(gy[j]))
        if best is not None:
            break
    if best is None:  # degenerate path (a point): any base at a distance will do
        best = (size + 1.0, float(lo[0] - size - 1.0), float(lo[1]))
    r_max, ox, oy = best
    # Round the base to 0.1 m (a readable title), keep the constraints.
    o = np.round(np.array([ox, oy]), 1)
    d = np.hypot(*(p - o).T)
    if d.min() <= 0.0 or d.min() < margin_in * max(d.max(), min_reach):
        o = np.array([ox, oy])
        d = np.hypot(*(p - o).T)
    length = math.ceil(10.0 * max(d.max(), min_reach) / (2.0 * margin_out)) / 10.0
    return o, length, length


def rr_inverse_kinematics(points, base, l1, l2, elbow=+1):
    """Joint angles (k, 2) of a planar 2R arm at ``base`` reaching ``points``.

    ``elbow`` = +1 or -1 picks the branch (sign of the elbow angle); kept for all points,
    which gives a continuous solution as long as the path stays inside the workspace.
    """
    p = np.asarray(points, dtype=float) - np.asarray(base, dtype=float)
    r2 = np.sum(p * p, axis=1)
    c2 = np.clip((r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    th2 = elbow * np.arccos(c2)
    th1 = np.arctan2(p[:, 1], p[:, 0]) - np.arctan2(l2 * np.sin(th2), l1 + l2 * np.cos(th2))
    return np.stack([np.unwrap(th1), th2], axis=1)


def xyrr_stroboscopic_rrrr(ctx):
    run, robot = ctx.run, ctx.robot
    s = run.states
    t0, t1 = _motion_window(ctx)
    inside = (s.t >= t0) & (s.t <= t1)
    q_all = s["position"][inside]
    q_all = q_all[_finite_rows(q_all)]
    if len(q_all) < 2:
        return None
    o, l1, l2 = choose_rr_arm(q_all[:, :2], min_reach=max(robot.link_length[2], 0.1))
    elbow = +1
    instants, step = _instants(t0, t1, frames=25)
    q, tq = _sample(s.t, s["position"], instants)
    ok = _finite_rows(q)
    q, tq = q[ok], tq[ok]
    base, cp3, cp4 = xyrr_points(robot, q)
    th = rr_inverse_kinematics(base, o, l1, l2, elbow)
    elbow_pt = o + l1 * np.stack([np.cos(th[:, 0]), np.sin(th[:, 0])], axis=1)
    # Check: continuity of the branch and reach along the whole path.
    th_all = rr_inverse_kinematics(q_all[:, :2], o, l1, l2, elbow)
    r = np.hypot(*(q_all[:, :2] - o).T)
    jump = float(np.max(np.abs(np.diff(th_all, axis=0)))) if len(th_all) > 1 else 0.0
    fig, axes = _figure(1, 1, size=(9.5, 8.5))
    ax = axes[0, 0]
    cmap, norm = _cmap(), _norm(t0, t1)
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
    _colorbar(fig, ax, cmap, norm)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    branch = "elbow angle q2 > 0 (ccw from link 1)" if elbow > 0 else \
        "elbow angle q2 < 0 (cw from link 1)"
    fig.suptitle(ctx.title(
        "Stroboscopic motion of the (RR)_a(RR)_u manipulator", _xyrr_paper(ctx, 6),
        f"first two joints assumed rotational: (x, y) of the base of link 3 reached by 2R "
        f"inverse kinematics; every {step:g} s",
        f"chosen: joint 1 at ({o[0]:.1f}, {o[1]:.1f}) m, L1 = L2 = {l1:.1f} m "
        f"(distance to (x, y) in [{r.min():.2f}, {r.max():.2f}] m, reach {l1 + l2:.1f} m)",
        f"one elbow branch on the whole path: {branch}; largest joint step "
        f"{math.degrees(jump):.2f}\u00b0 per sample"),
        fontsize=10)
    return fig


def xyrr_output_errors(ctx):
    from uam_experiments.analysis import output_errors
    run = ctx.run
    if run.plan is None:
        return None
    errors = output_errors(run)
    if errors is None or len(errors[0]) == 0:
        return None
    t, e = errors
    t = t + run.plan["start_time"]
    fig, axes = _figure(2, 1, size=(10.0, 7.0))
    ax = axes[0, 0]
    ax.plot(t, e[:, 0], color="C0", lw=1.3, label="e1 = z_d1 - z1")
    ax.plot(t, e[:, 1], color="C3", lw=1.3, ls="--", label="e2 = z_d2 - z2")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylabel("output error e [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax = axes[1, 0]
    floor = 1e-12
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
    handles = ctx.decorate(axes[:, 0], iterations=False)
    e0, e_end = float(np.hypot(*e[0])), float(np.hypot(*e[-1]))
    fig.suptitle(ctx.title("Trajectory tracking: CP4 output errors e1 (\u2014), e2 (- -)",
                           _xyrr_paper(ctx, 7),
                           f"e = z_d - z; |e| = {e0:.2e} m at the plan start, "
                           f"{e_end:.2e} m at its end (t = {t[-1]:.2f} s)"))
    _phase_legend(fig, handles)
    return fig


FIGURE_SETS = {
    "pr": (("joint_positions.png", pr_joint_positions),
           ("joint_velocities.png", pr_joint_velocities),
           ("acceleration_and_force.png", pr_acceleration_and_force),
           ("residuals.png", residuals)),
    "xyrr": (("cp4_outputs.png", xyrr_cp4_outputs),
             ("cartesian_motion.png", xyrr_cartesian_motion),
             ("stroboscopic.png", xyrr_stroboscopic),
             ("stroboscopic_rrrr.png", xyrr_stroboscopic_rrrr),
             ("output_errors.png", xyrr_output_errors),
             ("residuals.png", residuals)),
}
