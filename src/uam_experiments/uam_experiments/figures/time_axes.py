"""Decorations of a time axis: controller phases, contraction iterations, fault events.

Each function draws on a matplotlib ``Axes`` whose x axis is sim time (s) and returns the
legend handles of what it drew, one per label.
"""

from __future__ import annotations

from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from uam_experiments.figures.context import FigureContext
from uam_experiments.figures.style import EVENT_STYLE, FALLBACK_COLOURS, ITERATION_COLOUR, \
    PHASE_ALPHA, PHASE_COLOURS


def shade_phases(ctx: FigureContext, ax, t_min=None, t_max=None):
    """Shade the controller phases overlapping [t_min, t_max] (s); one colour per label."""
    handles, seen = [], {}
    fallback = iter(FALLBACK_COLOURS * 10)
    for iv in ctx.phases:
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


def mark_iterations(ctx: FigureContext, ax):
    if not ctx.iteration_starts:
        return []
    for t, _ in ctx.iteration_starts:
        ax.axvline(t, color=ITERATION_COLOUR, lw=0.6, alpha=0.6, zorder=1)
    n = len(ctx.iteration_starts)
    return [Line2D([], [], color=ITERATION_COLOUR, lw=0.8,
                   label=f"contraction iteration starts ({n})")]


def mark_events(ctx: FigureContext, ax):
    handles, seen = [], set()
    for t, kind, label in ctx.events:
        colour, style = EVENT_STYLE[kind]
        ax.axvline(t, color=colour, ls=style, lw=1.3, zorder=3)
        if label not in seen:
            seen.add(label)
            handles.append(Line2D([], [], color=colour, ls=style, lw=1.3,
                                  label=f"{label} at {t:.3f} s"))
    return handles


def decorate(ctx: FigureContext, axes, iterations=True):
    """Phases, iterations and fault events on each axis; the legend handles of the first."""
    handles = []
    for i, ax in enumerate(axes):
        h = shade_phases(ctx, ax)
        h += mark_iterations(ctx, ax) if iterations else []
        h += mark_events(ctx, ax)
        if i == 0:
            handles = h
    return handles
