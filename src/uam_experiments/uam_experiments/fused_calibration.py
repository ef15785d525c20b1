"""The controller's model calibration around the offline compiled loop
(:mod:`uam_experiments.fused_loop`).

The loop keeps the calibration's open window (the effort integral, the window's clock) and
takes its samples (the model's momentum terms); the windows' rows, the least squares and
what the controller does with the estimate stay Python
(:meth:`ModelCalibration.take_samples
<uam_control.estimation.model_calibration.ModelCalibration.take_samples>`,
:meth:`ControllerCore._follow_calibration
<uam_control.controller.controller_core.ControllerCore._follow_calibration>`).

:class:`CalibrationFollower` gives the calibration a stretch's samples. While no estimate
is applied it does so once, after the stretch (most runs: a true model is never
corrected), and says whether the controller would have followed one of the windows'
estimates meanwhile (scaled its efforts, or asked for a re-plan of a DFL law): the stretch
is then run again with the loop pausing at every window's end (``I_CAL_PAUSE``), where the
calibration takes that window and the controller follows it as at that tick in Python; a
scaled effort goes on in the loop (``F_EFFORT_SCALE``), a re-plan is handed back.
"""

from __future__ import annotations

import numpy as np

from uam_control.controller.controller_core import REBUILT_ON_CALIBRATION

from uam_experiments.fused_models import closed_form, model_parameters

__all__ = ["CalibrationFollower", "PAUSED", "REPLAN"]

#: The loop's return value when it paused after a tick that ended a calibration window.
PAUSED = 15
#: ``I_STOP_WHY`` of the hand-back where the controller asks for a re-plan.
REPLAN = 7


class _Phase:
    """What :meth:`ControllerCore._follow_calibration` reads of the law's output."""

    def __init__(self, phase: str):
        self.phase = phase


class CalibrationFollower:
    """The calibration's side of one compiled stretch (see the module docstring).

    Parameters
    ----------
    core : ControllerCore
        Its calibration, law request and law scales; ``core.calibration`` is not None.
    phase : str
        The law's output phase over the stretch (a DFL law is re-planned only while it
        tracks).
    pause : bool
        Pause at every window's end (else: once an estimate is applied).
    """

    def __init__(self, core, phase: str, pause: bool = False):
        self.core = core
        self.phase = _Phase(phase)
        calibration = core.calibration
        estimate = calibration.estimate()
        self.pause = pause or (estimate is not None and estimate.applied)
        # What a stretch run again (or given up) starts from.
        self._saved = (calibration.checkpoint(), core.effort_scale, core._rows_checked,
                       core._pending, core._pending_robot, core._replan_scales)
        self._taken = 0      # samples of the stretch the calibration has had

    def restore(self) -> None:
        """The calibration and the controller as they were before the stretch."""
        core = self.core
        (checkpoint, core.effort_scale, core._rows_checked, core._pending,
         core._pending_robot, core._replan_scales) = self._saved
        core.calibration.restore(checkpoint)
        self._taken = 0

    def _take(self, samples, count, t_last, int_tau, after_window=None) -> bool:
        t, q, v, terms, tau = samples
        a = self._taken
        self._taken = count
        return self.core.calibration.take_samples(
            t[a:count], q[a:count], v[a:count], terms[a:count], tau[a:count], t_last,
            int_tau, self.core._known, after_window=after_window)

    def window_ended(self, samples, count, t_last, int_tau) -> bool:
        """At a pause: the calibration takes the samples up to the window's end and the
        controller follows it; True if it asked for a re-plan (Python takes over)."""
        self._take(samples, count, t_last, int_tau)
        self.core._follow_calibration(self.phase)
        return self.core._pending is not None

    def stretch_ended(self, samples, count, t_last, int_tau) -> bool:
        """After the stretch: the calibration takes the rest of its samples; False if the
        controller would have followed a window's estimate meanwhile (the calibration and
        the controller are then as before the stretch: run it again, pausing)."""
        if self.pause:
            self._take(samples, count, t_last, int_tau)
            self.core._follow_calibration(self.phase)
            return True
        core = self.core
        checked = [core._rows_checked]

        def unchanged() -> bool:
            calibration = core.calibration
            if calibration.rows == checked[0]:
                return True
            checked[0] = calibration.rows
            return not _would_follow(core, calibration.estimate(), self.phase.phase)

        if not self._take(samples, count, t_last, int_tau, after_window=unchanged):
            self.restore()
            return False
        core._rows_checked = checked[0]
        return True


def _would_follow(core, estimate, phase: str) -> bool:
    """Whether :meth:`ControllerCore._follow_calibration` would change what the controller
    does with this estimate (its efforts' scale, or a re-plan it asks for)."""
    if estimate is None or not estimate.applied:
        return False
    built_mass, built_inertia = core._law_scales
    if core.request.law not in REBUILT_ON_CALIBRATION:
        return (estimate.common and built_mass == built_inertia
                and estimate.mass / built_mass != core.effort_scale)
    if phase != "tracking" or core._pending is not None or core._build is not None:
        return False
    ref_mass, ref_inertia = core._replan_scales or core._law_scales
    moved = max(abs(estimate.mass - ref_mass), abs(estimate.inertia - ref_inertia))
    return moved > max(core.calibration.settings.deadband,
                       3.0 * max(estimate.mass_std, estimate.inertia_std))


def calibration_arguments(core, setf, seti, left: int, n: int):
    """The loop's calibration arrays ``(cal_p, int_tau, ev_t, ev_q, ev_v, ev_terms,
    ev_tau)`` (the models' parameters, the open window's integral, room for the samples
    of ``left`` ticks); zeros of the loop's types without a calibration."""
    calibration = core.calibration
    events = 1
    cal_p, int_tau = np.zeros((3, 5)), np.zeros(n)
    if calibration is not None:
        t_a, t_last, times_last = calibration.window_clock()
        seti("calib", 1), setf("cal_t_a", t_a), setf("cal_t_last", t_last)
        setf("cal_times_last", times_last), setf("cal_window", calibration.settings.window)
        setf("cal_sp", calibration.settings.sample_period)
        seti("model_kind", closed_form(calibration._models))
        cal_p = model_parameters(calibration._models)
        int_tau = np.array(calibration._window["int_tau"], dtype=float)
        per_sample = max(1, int(calibration.settings.sample_period / core.period))
        events = left // per_sample + 4
    return (cal_p, int_tau, np.zeros(events), np.zeros((events, n)), np.zeros((events, n)),
            np.zeros((events, 4, n)), np.zeros((events, n)))
