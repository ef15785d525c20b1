"""What a sweep's table says: success per category, time-to-goal percentiles, peak effort,
and the success over a 2-D grid of two axes (a figure)."""

from __future__ import annotations

import math

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["summarize", "summary_lines", "success_grid_figure"]


def _percentiles(values) -> dict:
    values = np.asarray([v for v in values if isinstance(v, float) and math.isfinite(v)])
    if not len(values):
        return {"p50": math.nan, "p90": math.nan, "max": math.nan}
    return {"p50": float(np.percentile(values, 50)), "p90": float(np.percentile(values, 90)),
            "max": float(values.max())}


def summarize(rows) -> dict:
    """``{"cases", "success_fraction", "errors", "by_category": {experiment: {category:
    {cases, success_fraction, errors, time_to_goal_s: {p50, p90, max}, peak_effort:
    {p50, p90, max}}}}}`` over ``rows`` (time to goal over the cases that succeeded)."""
    groups = {}
    for row in rows:
        groups.setdefault(row["experiment"], {}).setdefault(row["category"], []).append(row)
    out = {"cases": len(rows),
           "success_fraction": (sum(r["success"] for r in rows) / len(rows)) if rows
           else math.nan,
           "errors": sum(bool(r["error"]) for r in rows), "by_category": {}}
    for experiment, categories in groups.items():
        for category, members in categories.items():
            out["by_category"].setdefault(experiment, {})[category] = {
                "cases": len(members),
                "success_fraction": sum(r["success"] for r in members) / len(members),
                "errors": sum(bool(r["error"]) for r in members),
                "time_to_goal_s": _percentiles(r["goal_time_s"] for r in members
                                               if r["success"]),
                "peak_effort": _percentiles(r["peak_effort"] for r in members)}
    return out


def summary_lines(summary: dict) -> list[str]:
    """The summary as a text table."""
    lines = [f"{'experiment':16s} {'category':22s} {'cases':>5s} {'success':>7s} "
             f"{'errors':>6s} {'t_goal p50':>10s} {'p90':>8s} {'peak effort':>11s}"]
    for experiment, categories in summary["by_category"].items():
        for category, s in categories.items():
            lines.append(f"{experiment:16s} {category:22s} {s['cases']:5d} "
                         f"{s['success_fraction']:7.2f} {s['errors']:6d} "
                         f"{s['time_to_goal_s']['p50']:10.2f} {s['time_to_goal_s']['p90']:8.2f} "
                         f"{s['peak_effort']['max']:11.2f}")
    lines.append(f"all: {summary['cases']} cases, success {summary['success_fraction']:.2f}, "
                 f"{summary['errors']} errors")
    return lines


def _label(value) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def success_grid_figure(rows, x: str, y: str, path: str, title: str = "") -> dict:
    """Success fraction at every (x, y) of the rows that have both axes, as a colour grid
    (white: no case there); writes ``path`` (PNG) and returns ``{"x", "y", "fraction"}``
    (the fraction an array of shape (len(y), len(x)), nan where no case)."""
    have = [r for r in rows if r.get(x) is not None and r.get(y) is not None]
    xs = sorted({r[x] for r in have})
    ys = sorted({r[y] for r in have})
    total = np.zeros((len(ys), len(xs)))
    wins = np.zeros_like(total)
    for r in have:
        i, j = ys.index(r[y]), xs.index(r[x])
        total[i, j] += 1
        wins[i, j] += bool(r["success"])
    with np.errstate(invalid="ignore"):
        fraction = np.where(total > 0, wins / np.maximum(total, 1), np.nan)
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    mesh = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5,
                         np.ma.masked_invalid(fraction), cmap="RdYlGn", vmin=0.0, vmax=1.0)
    step_x, step_y = max(1, len(xs) // 10), max(1, len(ys) // 10)
    ax.set_xticks(range(0, len(xs), step_x), [_label(v) for v in xs[::step_x]])
    ax.set_yticks(range(0, len(ys), step_y), [_label(v) for v in ys[::step_y]])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title or f"success over {x} x {y} ({len(have)} cases)")
    fig.colorbar(mesh, ax=ax, label="success fraction")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return {"x": xs, "y": ys, "fraction": fraction}
