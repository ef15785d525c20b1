"""Iterative steering in the offline compiled loop (:mod:`uam_experiments.fused_loop`):
when the loop can run the law's tick (:func:`steering_blocker`) and the arrays and scalars
it starts from (:func:`steering_arguments`); the tick itself is
:func:`uam_experiments.fused_laws.steering_tick`."""

from __future__ import annotations

import math

import numpy as np

from uam_control.laws.steering.records import Maneuver
from uam_control.laws.steering.records import Phase as Phase_

from uam_experiments import fused_state as _state

__all__ = ["steering_blocker", "steering_arguments"]


def steering_blocker(law, core) -> str:
    """Why the iterative steering law's tick cannot run in the loop now ("")."""
    if law._pfl_model is None:
        return "steering without its compiled kernels"
    man = law._maneuver
    if man is Maneuver.COAST_REGION:
        tr = law._tr
        if tr is None or tr.maneuver is not man or not (
                law._t_last - tr.start_time <= law._transition.coast_time_max):
            return "steering's coast past its time (the law asks whether on its final leg)"
    elif man is Maneuver.COAST_WINDOW or man is Maneuver.SPIN:
        if law._tr is None or law._tr.maneuver is not man:
            return f"steering's {law._maneuver_name} without its plan"
    elif man is Maneuver.MEASURE:
        if law._meas is None or law._meas.q2d != law.q2d:
            return "steering's measurement without its averages"
    elif man is not Maneuver.PD and ((man is not Maneuver.STEER and man is not Maneuver.PULSE)
                                     or law._cmd is None):
        return (f"steering in its {law._maneuver_name} maneuver (the loop runs its commands, "
                f"PD, coasts, spin-down and measurement)")
    if not law._started or law._t_last is None or core.robot.n != 2:
        return "steering not started"
    if law._estimator is None or law._estimator.k2 != law.k2:
        return "steering with a k2 estimate the law has not taken"
    return ""


def steering_arguments(law, setf, seti):
    """The loop's steering arrays ``(st_cmd, st_pfl, st_filter, st_out, st_pd)`` from
    ``law`` (an :class:`~uam_control.laws.steering.iterative_steering.IterativeSteering`,
    its scalars set by ``setf``, ``seti``); zeros of the loop's types for None."""
    st_cmd, st_pfl, st_filter, st_out = np.zeros(13), np.zeros(5), np.zeros((2, 7)), np.zeros(7)
    st_pd = np.zeros(_state.ST_PD_SIZE)
    if law is None:
        return st_cmd, st_pfl, st_filter, st_out, st_pd
    seti("law_kind", _state.LAW_STEERING)
    man = law._maneuver
    if man is Maneuver.PD:
        seti("st_maneuver", _state.ST_PD)
        seti("st_phase", _state.ST_HOLD if law._phase is Phase_.HOLD else
             _state.ST_REALIGNMENT if law._phase is Phase_.REALIGNMENT else
             _state.ST_OTHER_PHASE)
    elif man is Maneuver.COAST_REGION:
        seti("st_maneuver", _state.ST_COAST_REGION)
    elif man is Maneuver.COAST_WINDOW:
        seti("st_maneuver", _state.ST_COAST_WINDOW)
    elif man is Maneuver.SPIN:
        seti("st_maneuver", _state.ST_SPIN)
    elif man is Maneuver.MEASURE:
        seti("st_maneuver", _state.ST_MEASURE)
        m = law._meas
        setf("st_m_start", m.start), setf("st_m_duration", m.duration)
        setf("st_m_t", m._t), setf("st_m_e", m._e), setf("st_m_w", m._w)
        seti("st_m_samples", m.samples)
    else:
        seti("st_maneuver", _state.ST_COMMAND)
        st_cmd = law._cmd.params.copy()
    st_pfl = law._pfl_model.copy()
    al, tr, trp = law._align, law._tr, law._transition
    st_pd[:12] = (al.q1d, al.kp, al.kd, al.realign_kp, al.realign_kd, al.speed_limit,
                  al.align_tolerance, al.align_velocity_tolerance, al.realign_tolerance,
                  al.realign_velocity_tolerance, al.acceleration_limit, al.time_max)
    st_pd[12:17] = (law.q2d, law.hold_tolerance, law.hold_velocity_tolerance,
                    law.tolerance, law.velocity_tolerance)
    if man is Maneuver.COAST_REGION:
        st_pd[17:22] = (trp.sigma, tr.distance, tr.start_speed, tr.start_time,
                        trp.coast_time_max)
        setf("st_progress", tr.progress), setf("st_last_q2", tr.last_q2)
    elif man is Maneuver.COAST_WINDOW:
        goal = trp.goal
        st_pd[22:35] = (goal.S, goal.sigma, trp.alpha_window, trp.entry, trp.speed_nominal,
                        trp.coast_time_max, trp.speed_max, trp.travel_speed,
                        1.0 if trp.reverse_route else 0.0, trp.pulse_window, tr.need,
                        tr.target, tr.start_time)
    elif man is Maneuver.SPIN:
        st_pd[22:30] = (trp.q1d, trp.acceleration_limit, trp.excursion_limit, trp.kd,
                        tr.spin_exit, tr.spin_sign, tr.start_time, trp.coast_time_max)
    setf("st_pd_deadline", law._pd_deadline), setf("st_pd_t0", law._pd_t0)
    est = law._estimator
    setf("st_t_last", law._t_last), setf("st_a_last", law._a_last)
    setf("st_wacc_last", law._w_accel_last), setf("st_period", law.control_period)
    setf("st_k2", law.k2), setf("st_friction", est.passive_friction)
    setf("st_limit", law.effort_limit), setf("st_x", est.x), setf("st_z", est.z)
    setf("st_wq", est.wq), setf("st_peak_f", law.peak_effort)
    setf("st_peak_a", law.peak_acceleration)
    seti("st_filter", law._w_filter.enabled), seti("st_adapt", law.adapt_k2)
    seti("st_saturated", law.saturated_ticks), seti("st_ok", est.ok)
    seti("st_done", law._done_flag)
    for j, vf in enumerate((law._v1_filter, law._w_filter)):
        st_filter[j] = (math.nan if vf._t is None else vf._t, vf.velocity, vf._p, vf.gain,
                        vf.variance, vf.relative_uncertainty, vf.acceleration_floor)
    return st_cmd, st_pfl, st_filter, st_out, st_pd
