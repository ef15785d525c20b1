"""The paper's figures for one experiment, from its :class:`RunData` (no rclpy, no display).

:func:`draw_figures` writes PNGs into the experiment's output directory and returns their
paths. Four figure sets, chosen by the experiment's ``figures`` field:

``"pr"`` (P_a R_u set-point regulation, paper Figs. 9-11, and 12-14 with friction;
:mod:`.pr`)
    ``joint_positions.png``    q1, q2 (solid) with the controller's references (dashed)
                               and the goal (dotted), Fig. 9 / 12;
    ``joint_velocities.png``   q1', q2', Fig. 10 / 13;
    ``acceleration_and_force.png``  PFL input a and applied force tau_a of the prism,
                               Fig. 11 / 14;
    ``residuals.png``          (fault experiments) momentum residuals and thresholds;

``"xyrr"`` ((XY)_a(RR)_u planning and tracking, paper Figs. 3-7; :mod:`.xyrr`)
    ``cp4_outputs.png``        z1 (solid), z2 (dashed) of CP4, planned and measured, Fig. 3;
    ``cartesian_motion.png``   paths of the base of link 3, of CP3 and of CP4, Fig. 4;
    ``stroboscopic.png``       links 3 and 4 at regular instants, Fig. 5;
    ``stroboscopic_rrrr.png``  the same motion for an (RR)_a(RR)_u arm whose first two
                               links reach (x, y) by 2R inverse kinematics, Fig. 6;
    ``output_errors.png``      e = z_d - z of CP4 (linear and log magnitude), Fig. 7;
    ``residuals.png``          (fault experiments) as above.

``"chain"`` ((XY)_a(nR)_u CP-hinged chains, n = 1..3, with or without gravity;
:mod:`.chain`)
    ``flat_outputs.png``       z1, z2 of the last link's CP, planned and measured;
    ``cartesian_motion.png``   paths of the carriage, of every hinge and of z;
    ``stroboscopic.png``       the whole chain at regular instants;
    ``output_errors.png``      e = z_d - z (linear and log magnitude);
    ``residuals.png``          (fault experiments) as above.

``"gravity"`` (Pendubot, Acrobot; :mod:`.gravity`): joint angles, torque, energy, end
effector height, residuals.

``residuals.png`` (:mod:`.faults`) is drawn when a fault was injected or one was detected
(a false alarm shows there too), with zooms on the clusters of fault events.

Figures are ``matplotlib.figure.Figure`` objects rendered by the Agg canvas (no pyplot, no
display, nothing global to close); each is cleared once written.

Every time plot shades the controller's phases (``/controller/status`` law and phase),
marks the starts of the contraction iterations, and, for a fault experiment, the fault
onset, its detection and isolation and the law switch (:mod:`.time_axes`, from what
:class:`~.context.FigureContext` prepares). A figure whose data is missing (no plan, no
status, no supervisor state, ...) is skipped; with ``strict=False`` (the default, what the
runner uses) an unexpected error in one figure skips that figure only (a warning says
why), so the others and the summary are never lost.

Modules, each importing only those listed before it: :mod:`.style` (resolution, colours,
units), :mod:`.context`, :mod:`.time_axes`, :mod:`.motion_window`, the sets :mod:`.pr`,
:mod:`.xyrr`, :mod:`.chain`, :mod:`.gravity`, :mod:`.faults`, and :mod:`.dispatch` (the sets by name, :func:`draw_figures`).

Conventions (``RunData``): robot joint order, SI units, sim time in s.
"""

from uam_experiments.figures.dispatch import FIGURE_SETS, draw_figures

__all__ = ["FIGURE_SETS", "draw_figures"]
