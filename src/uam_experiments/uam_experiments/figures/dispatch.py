"""From an experiment to its figure set: draw each figure, save it, skip what cannot be drawn."""

from __future__ import annotations

import warnings
from pathlib import Path

import uam_experiments.figures.chain as chain
import uam_experiments.figures.faults as faults
import uam_experiments.figures.gravity as gravity
import uam_experiments.figures.pr as pr
import uam_experiments.figures.style as style
import uam_experiments.figures.xyrr as xyrr
from uam_experiments.figures.context import FigureContext

#: Figure set name -> ((file name, drawer), ...), in drawing order.
FIGURE_SETS = {
    "pr": (("joint_positions.png", pr.joint_positions),
           ("joint_velocities.png", pr.joint_velocities),
           ("acceleration_and_force.png", pr.acceleration_and_force),
           ("residuals.png", faults.residuals)),
    "xyrr": (("cp4_outputs.png", xyrr.cp4_outputs),
             ("cartesian_motion.png", xyrr.cartesian_motion),
             ("stroboscopic.png", xyrr.stroboscopic),
             ("stroboscopic_rrrr.png", xyrr.stroboscopic_rrrr),
             ("output_errors.png", xyrr.output_errors),
             ("residuals.png", faults.residuals)),
    "gravity": (("joint_angles.png", gravity.joint_angles),
                ("torque.png", gravity.torque),
                ("energy.png", gravity.energy),
                ("end_effector_height.png", gravity.end_effector),
                ("residuals.png", faults.residuals)),
    "chain": (("flat_outputs.png", chain.flat_outputs),
              ("cartesian_motion.png", chain.cartesian_motion),
              ("stroboscopic.png", chain.stroboscopic),
              ("output_errors.png", chain.output_errors),
              ("residuals.png", faults.residuals)),
}
FIGURE_SETS["rr"] = FIGURE_SETS["gravity"]      # the set a gravity arm gets by default


def draw_figures(experiment, run, summary, out, strict: bool = False) -> list[Path]:
    """Draw the experiment's figure set into ``out``; return the PNGs written.

    Parameters
    ----------
    experiment : Experiment
        ``experiment["figures"]`` names the set (a key of :data:`FIGURE_SETS`); without
        it, the robot's structure does.
    run : RunData or None
        Nothing is drawn without states.
    summary : dict
        ``summary.json`` as computed so far (titles only; may be empty).
    out : path-like
        Output directory (created if needed).
    strict : bool
        Re-raise an error met while drawing a figure (tests) instead of skipping that
        figure with a warning.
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
    ctx = FigureContext(experiment, run, summary)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for filename, drawer in FIGURE_SETS[kind]:
        fig = None
        try:
            fig = drawer(ctx)
            if fig is None:
                continue
            path = out / filename
            style.save(fig, path)
            written.append(path)
        except Exception as error:  # noqa: BLE001 - one figure must not lose the others
            if strict:
                raise
            warnings.warn(f"experiment_figures: {filename} skipped: "
                          f"{type(error).__name__}: {error}")
        finally:
            if fig is not None:
                fig.clear()  # frees the artists at once (no pyplot keeps a reference)
    return written
