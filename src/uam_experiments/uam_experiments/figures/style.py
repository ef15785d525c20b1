"""Look of every figure: resolution, colours, canvases, legends, units, saving."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

#: Resolution of the PNGs, dots per inch (read when saving, so a test may lower it).
DPI = 120

#: Colours of the controller phases (shading); others get :data:`FALLBACK_COLOURS`.
PHASE_COLOURS = {
    "alignment": "#4c72b0", "transition": "#dd8452", "contraction": "#55a868",
    "realignment": "#8172b3", "hold": "#8c8c8c", "regulation": "#64b5cd",
    "tracking": "#55a868", "open_loop": "#ccb974", "idle": "#e0e0e0", "brake": "#c44e52",
    "singular_hold": "#c44e52",
}
FALLBACK_COLOURS = ("#937860", "#da8bc3", "#ccb974", "#64b5cd", "#8c613c")
PHASE_ALPHA = 0.13

#: Fault events: kind -> (colour, line style).
EVENT_STYLE = {
    "onset": ("#d62728", "-"), "detection": ("#ff7f0e", "--"),
    "isolation": ("#9467bd", "-."), "switch": ("black", ":"),
}

ITERATION_COLOUR = "#2f6b3a"


def new_figure(rows=1, cols=1, size=(10.0, 6.5), sharex=True, **kw):
    """A constrained-layout figure (Agg, no pyplot) and its axes, shape (rows, cols)."""
    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False, **kw)
    return fig, axes


def save(fig: Figure, path: Path) -> None:
    fig.savefig(path, dpi=DPI)


def phase_legend(fig, handles):
    """The legend of the shading and markers, below the axes."""
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3),
                   fontsize=8, frameon=False)


def finite_rows(values):
    """Mask, shape (k,), of the rows of ``values`` (k, ...) without NaN or inf."""
    values = np.asarray(values, dtype=float)
    return np.isfinite(values).all(axis=tuple(range(1, values.ndim))) if values.ndim > 1 \
        else np.isfinite(values)


def unit(robot, i, derivative=0):
    """Unit of joint i's position (0), velocity (1) or acceleration (2)."""
    base = "m" if robot.joint_types[i] != "hinge" else "rad"
    return base + ("", "/s", "/s\u00b2")[derivative]


def effort_unit(robot, i):
    return "N" if robot.joint_types[i] != "hinge" else "N m"


def time_colours(t0, t1):
    """Colour map and normalization colouring the instants t0..t1 (s)."""
    return colormaps["viridis"], Normalize(vmin=t0, vmax=max(t1, t0 + 1e-9))


def time_colorbar(fig, ax, cmap, norm):
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.8, label="time t [s]")
