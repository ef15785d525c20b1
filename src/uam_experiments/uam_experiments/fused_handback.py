"""The hand-back of the offline compiled loop (:mod:`uam_experiments.fused_loop`): the
state its ticks left, written into the Python objects as their own ticks would have left
it, so that the run goes on in Python from there (:func:`hand_back`)."""

from __future__ import annotations

import bisect
import math

import numpy as np

from uam_control.controller.controller_core import Tick
from uam_control.laws.control_law import ControlOutput
from uam_control.supervisor.phase_machine import (_MIRRORED, Errors, Phase,
                                                  goal_reached_message, position_error)

from uam_experiments import fused_state as _state
from uam_experiments.fused_dfl import dfl_hand_back

__all__ = ["hand_back"]


def hand_back(*, core, faults, machine, k, geti, getf, filt_q, filt_v, last_out, last_state,
              held, recent, settle, stop_until, momentum, residual, inertia, coriolis, betas,
              ct_M, ct_h, st_filter, st_out, at, noise, rows, dM, dc, dbound, ddemand,
              det_last, checkable, checkable_since, history, waiting, dfl) -> list | None:
    """Give the Python objects the state the compiled loop left at the start of its tick
    (``geti("tick")``), as if they had run every tick from ``k`` on; returns the runner's
    delay line (oldest first), None if the loop ran no tick. ``geti`` and ``getf`` read
    the loop's scalars by name; the arrays are the loop's (fused_offline.run_fused; ``dfl``
    those of :func:`~uam_experiments.fused_dfl.dfl_arguments`). The
    plant's clock and the model calibration are the caller's."""
    ticks = geti("tick") - k
    t = getf("t_last")
    if ticks == 0:
        return None
    q, v, qf = (last_state[i].copy() for i in range(3))
    # ControllerCore.on_state and the law's output of the last tick
    pf = core.position_filter
    if pf.enabled:
        pf._t, pf._q, pf._v = getf("filt_t"), filt_q.copy(), filt_v.copy()
    core._state = (qf, v)
    core._next_tick = getf("next_tick")
    core.ticks += ticks
    law = core.law
    if geti("law_kind") == _state.LAW_STEERING:
        # IterativeSteering.update's state, and its output of the last tick
        est = law._estimator
        law._t_last, law._a_last = getf("st_t_last"), getf("st_a_last")
        law._w_accel_last = getf("st_wacc_last")
        est.x, est.z, est.wq = getf("st_x"), getf("st_z"), getf("st_wq")
        law.saturated_ticks, est.ok = geti("st_saturated"), bool(geti("st_ok"))
        law.peak_effort, law.peak_acceleration = getf("st_peak_f"), getf("st_peak_a")
        law._done_flag = geti("st_done") != 0
        if geti("st_maneuver") == _state.ST_COAST_REGION:
            law._tr.progress, law._tr.last_q2 = getf("st_progress"), getf("st_last_q2")
        elif geti("st_maneuver") == _state.ST_MEASURE:
            m = law._meas
            m.samples, m._t, m._e, m._w = (geti("st_m_samples"), getf("st_m_t"),
                                           getf("st_m_e"), getf("st_m_w"))
        for j, vf in enumerate((law._v1_filter, law._w_filter)):
            if vf.enabled:
                vf._t, vf.velocity, vf._p, vf.gain = (float(x) for x in st_filter[j, :4])
        out = st_out.copy()
        law_effort = out[0:2]
        note = law._note
        if geti("last_sat"):
            note = (note + "; " if note else "") + "effort saturated"
        output = ControlOutput(effort=law_effort, acceleration=out[2:3],
                               reference_position=out[3:5], reference_velocity=out[5:7],
                               phase=law._phase_name, iteration=law._k, done=law._done_flag,
                               note=note, extras={"maneuver": law._maneuver_name})
    elif geti("law_kind") == _state.LAW_DFL:
        output = dfl_hand_back(law, geti, getf, dfl[5], dfl[6], qf)
        law_effort = output.effort
    else:
        law._M[:], law._h[:] = ct_M, ct_h     # (the kernel's scratch, as it left them)
        done = geti("last_done") != 0
        law_effort = last_out[0].copy()
        output = ControlOutput(effort=law_effort, acceleration=last_out[1].copy(),
                               reference_position=last_out[2].copy(),
                               reference_velocity=last_out[3].copy(),
                               phase="hold" if done else "regulation", iteration=0,
                               done=done, note="effort saturated" if geti("last_sat") else "")
    effort = held.copy()
    sent = law_effort * core.effort_scale if core.effort_scale != 1.0 else law_effort
    core._last = Tick(t, effort, output, True, 0.0, bool((effort != sent).any()))
    if faults is not None:
        # FaultSupervision.on_state / _judge / on_command
        faults._newest_state = faults._prev_time = t
        faults._period = getf("sup_period")
        faults._times.append(t)
        faults.samples += ticks
        count, head, W = geti("recent_count"), geti("recent_head"), recent.shape[0]
        faults._recent.clear()
        for r in range(count):
            faults._recent.append(recent[(head - count + r) % W].copy())
        faults._newest_command = t
        bisect.insort(faults._command_times, t)
        faults._commands[t] = effort.copy()
        monitor = faults.monitor
        monitor._qdot_prev = v.copy()
        monitor._settle[:], monitor._stop_until[:] = settle, stop_until
        obs = monitor.observer
        obs.time, obs._dt_prev, obs._two_samples = getf("obs_time"), getf("obs_dt_prev"), True
        obs.momentum, obs.residual = momentum.copy(), residual.copy()
        obs.inertia, obs.coriolis = inertia.copy(), coriolis.copy()
        obs._betas[:] = betas
        obs.samples += ticks
        bounds = monitor.bounds
        at_me_q, at_me_v, at_ns_q, at_ns_v = at
        for what, calls, has, (qa, va) in (("model_error", "calls_me", "has_at_me",
                                            (at_me_q, at_me_v)),
                                           ("noise_std", "calls_ns", "has_at_ns",
                                            (at_ns_q, at_ns_v))):
            bounds._calls[what] = geti(calls)
            if geti(has):
                bounds._at[what] = (qa.copy(), va.copy())
        bounds._noise, bounds._rows = noise.copy(), rows.copy()
        bounds._dM, bounds._dc = dM.copy(), dc.copy()
        det = monitor.detector
        det._k = geti("det_k")
        det.bound, det.demand = dbound.copy(), ddemand.copy()
        det.noise_floor, det.thresholds = det_last[0].copy(), det_last[1].copy()
        det.residual, det.time = det_last[2].copy(), getf("det_t")
        hist_t, hist_r, hist_u, hist_c, hist_th = history
        count, head, H = geti("hist_count"), geti("hist_head"), hist_t.shape[0]
        order = (head - count + np.arange(count)) % H      # oldest first
        det._t.extend(hist_t[order].tolist())
        for kept, rows in ((det._r, hist_r), (det._u, hist_u), (det._c, hist_c),
                           (det._th, hist_th)):
            kept.extend(rows[order])      # (rows of a fresh array: the detector's own)
        for i, st in enumerate(det._joints):
            if not st.reported:
                st.checkable, st.checkable_since = bool(checkable[i]), float(checkable_since[i])
    # PhaseMachine.on_controller_status and on_state
    machine._last_time = t
    within = getf("within_since")
    machine._within_since = None if math.isnan(within) else within
    machine._law_done = geti("law_done") != 0
    steering = geti("law_kind") == _state.LAW_STEERING
    machine.iteration = law._k if steering else 0
    off = getf("off_since")
    machine._off_since = None if math.isnan(off) else off
    goal = machine.goal
    machine.errors = Errors(position_error(machine.robot, goal.position, q), -v)
    if geti("running") == 0:       # the goal was reached in the loop
        finished = getf("goal_time")
        machine.phase = Phase.DONE
        machine.message = goal_reached_message(finished, getf("finish_emax"),
                                               getf("finish_vmax"))
        machine.goal = None
        if finished != t:
            machine.errors = None
    elif steering:
        machine.phase = _MIRRORED.get(law._phase_name, machine.phase)
    elif geti("any_moving"):
        machine.phase = Phase.TRACKING
    size = waiting.shape[0]
    return [waiting[(geti("pending_head") + r) % size].copy()
            for r in range(geti("pending_count"))]
