"""The offline runner's lockstep loop, compiled whole (numba).

One call runs the ticks of :func:`uam_experiments.offline_runner.run_offline` in compiled
code: the plant (MuJoCo's C ``mj_step`` on the binding's own ``mjData``,
:mod:`uam_sim.native_step`), the controller core (position filter, the law's tick:
computed torque, iterative steering (:mod:`uam_experiments.fused_laws`) or DFL tracking
(:mod:`uam_experiments.fused_dfl`), the calibration's effort scale, the clip to the
limits), the supervisor's fault supervision (exact lockstep pairing, the spread margin of
the last commands, the momentum observer, the residual bounds with their refresh, the
detector's thresholds), the model calibration's samples and the goal check of the phase
machine, with the recording. It calls the kernels the Python objects call
(:mod:`uam_control.kernels`), on copies of their state, and does between them what
their Python code does, in the same order, so a run is the Python run to the bit.

It runs only while nothing happens that needs the Python objects: a tick the controller
holds, an invalid state, a residual above its threshold, a gap in the states, a goal's
timeout or a diverged plant end it with a reason
(:data:`uam_experiments.fused_offline.ABORT_REASONS`); the caller then runs it again up to
the start of that tick, where it returns 11 (also at a tick or sim time given beforehand:
an actuator fault's onset, a later goal), and hands the state back to the Python objects
(:func:`uam_experiments.fused_handback.hand_back`). A goal that is reached, and the run's
end, are handled here. With ``I_CAL_PAUSE`` set it returns 15 after each tick that ended
a calibration window (:mod:`uam_experiments.fused_calibration`), and goes on from the
next tick when called again.

State layout: the scalars are in ``F`` (float64) and ``I`` (int64) at the ``F_*`` and
``I_*`` indices below; the arrays are arguments of their own (robot order, SI units).

Assumed, and true of every robot file: the plant's dynamics do not depend on the sim
time. MuJoCo's own clock advances by a timestep per ``mj_step`` in the loop, where
:meth:`SimEngine.step <uam_sim.engine.SimEngine.step>` sets it to ``t0 + k dt`` after
each tick (the caller sets it so after the loop). After a run to the end, only the engine,
the model calibration and what the controller core does with it are brought up to date
(the runner returns at once); after a hand-back, every object.

Compiled by ``make build`` into numba's on-disk cache, keyed also on the sources of the
kernels it calls (:func:`_callee_digest`), and loaded (or compiled) once per process at
the first offline run that uses it, before its loop (``OfflineResult.kernel_compile_time``).
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from uam_control.kernels.bound_kernels import (model_error_bound, noise_row, noise_std,
                                               part_difference)
from uam_control.kernels.computed_torque_kernels import computed_torque
from uam_control.kernels.detector_kernels import detector_step
from uam_control.kernels.filter_kernels import position_filter_step
from uam_control.kernels.model_kernels import momentum_terms
from uam_control.kernels.monitor_kernels import end_stops, expected_effort, measured_acceleration
from uam_control.kernels.observer_kernels import momentum_step
from uam_control.kernels import (bound_kernels, computed_torque_kernels, detector_kernels,
                                 filter_kernels, jit, model_kernels, monitor_kernels,
                                 observer_kernels, steering_kernels)
from uam_sim import native_step

from uam_control.kernels import dfl_kernels
from uam_experiments import fused_dfl, fused_laws, fused_state
from uam_experiments.fused_dfl import dfl_hand_back_due, dfl_tick
from uam_experiments.fused_laws import due, steering_tick
from uam_experiments.fused_state import (FAULT_PARTIAL, FAULT_STUCK, FAULT_TORQUE_LOSS, FLOATS,
                                         INDEX, INTS, LAW_COMPUTED_TORQUE, LAW_DFL,
                                         LAW_STEERING, ST_COMMAND, numba, njit as _njit)

globals().update(INDEX)


def _mj_step():
    """``mj_step(const mjModel*, mjData*)`` as a C symbol numba links to (the addresses
    passed as 64-bit integers, the same registers as pointers on x86-64 and arm64), or
    None. A symbol by name, unlike a ctypes pointer, lets numba cache the loop on disk."""
    if numba is None or native_step.LIBRARY is None:
        return None
    try:
        import llvmlite.binding
        llvmlite.binding.load_library_permanently(native_step.LIBRARY)
    except (ImportError, RuntimeError):
        return None
    return numba.types.ExternalFunction("mj_step", numba.types.void(numba.types.int64,
                                                                     numba.types.int64))


MJ_STEP = _mj_step()

#: The modules whose code the compiled loop holds (see :func:`_callee_digest`).
_CALLEES = (bound_kernels, computed_torque_kernels, detector_kernels, dfl_kernels,
            filter_kernels, jit, model_kernels, monitor_kernels, observer_kernels,
            steering_kernels, native_step, fused_dfl, fused_laws, fused_state)

__all__ = ["fused_ct_run", "FLOATS", "INTS", "AVAILABLE"]   # (the layout: fused_state)

#: Whether the compiled loop can run (numba and MuJoCo's C library found).
AVAILABLE = MJ_STEP is not None

_PI = math.pi
_TWO_PI = 2.0 * math.pi


def _callee_digest() -> int:
    """A number that changes whenever the source of a module this loop calls does.

    numba's on-disk cache of a function is invalidated by its own file only, and a
    compiled caller holds the code of its callees: this number, a closure constant of
    the loop, is part of the cache's key (numba hashes a function's closure), so the
    loop is compiled again after any change of its callees, and loaded otherwise."""
    digest = hashlib.sha256()
    for module in _CALLEES:
        with open(module.__file__, "rb") as source:
            digest.update(source.read())
    return int(digest.hexdigest()[:15], 16)


def _build(digest: int):
    @_njit
    def fused_ct_run(m_addr, d_addr, qpos, qvel, ctrl, act_joint, plant_limit, F, I,
                     filt_q, filt_v, ct_ref, ct_gains, ct_params, ct_M, ct_h, eff_limit,
                     last_cmd, recent, mlimit, dgain, stuck, qdot_prev, obs_params, betas,
                     momentum, residual, inertia, coriolis, believed_p, pmin, pmax, settle,
                     stop_until, part_p, uncertainty, dM, dc, fric_unc, noise, rows, at_me_q,
                     at_me_v, at_ns_q, at_ns_v, bgain, det_gain, dbound, ddemand, goal_pos,
                     hinges, applied, limit_peak, rec_t, rec_q, rec_v, rec_e, flip_t, flip_done,
                     held, cal_p, int_tau, ev_t, ev_q, ev_v, ev_terms, ev_tau, noise_q,
                     noise_v, pending, last_out, det_last, checkable, checkable_since,
                     hist_t, hist_r, hist_u, hist_c, hist_th, last_state, st_cmd, st_pfl,
                     st_filter, st_out, commanded, plant_fault, plant_fraction, det_skip,
                     st_pd, dfl_p, dfl_P, dfl_M, dfl_grid_t, dfl_grid_th4, dfl_xi, dfl_out,
                     dfl_work, bound_work):
        """Run ticks until the run's end, a hand-back, a pause or an abort; returns 0 (the
        end), 11 (the hand-back: at the start of tick ``I[I_STOP_TICK]`` or of the first
        tick at or after ``F[F_STOP_TIME]``, every argument then holds the state the Python
        objects would have there), 15 (paused after a tick that ended a calibration
        window, with ``I[I_CAL_PAUSE]`` set: call again to go on) or the reason of an
        abort (:data:`~uam_experiments.fused_offline.ABORT_REASONS`).

        Every argument is read and updated in place (see the module docstring); on an abort
        the arrays hold the state of the aborted tick's start or later, which the caller
        discards.
        """
        if digest < 0:          # (never: it keys numba's cache to the callees' sources)
            return -1
        n = qpos.shape[0]
        steps = I[I_STEPS]
        # Scratch, allocated once per call (none in the loop).
        q = np.empty(n)
        v = np.empty(n)
        qt = np.empty(n)
        vt = np.empty(n)
        qf = np.empty(n)
        out_ct = np.empty((4, n))
        cmd = np.empty(n)
        told = np.empty(n)
        obs_out = np.empty((3, n))
        M = np.empty((n, n))
        c = np.empty(n)
        g = np.empty(n)
        ct = np.empty(n)
        Mp = np.empty((n, n))
        cp = np.empty(n)
        gp = np.empty(n)
        ctp = np.empty(n)
        qdd = np.empty(n)
        unjudged = np.empty(n, dtype=np.bool_)
        bound = np.empty(n)
        extra = np.empty(n)
        det_out = np.empty((4, n))
        tests = np.empty((2, n), dtype=np.bool_)
        shifted = np.empty(n)
        effort = np.empty(n)
        law_e = np.empty(n)
        cal_pb = np.empty((3, 2, n))
        W = recent.shape[0]
        # What a tick changes before the steering law's end-of-maneuver checks, kept at the
        # tick's start: where a check holds, it is put back and the loop hands back there.
        F_kept = np.empty_like(F)
        I_kept = np.empty_like(I)
        int_tau_kept = np.empty_like(int_tau)
        filt_q_kept = np.empty_like(filt_q)
        filt_v_kept = np.empty_like(filt_v)
        st_filter_kept = np.empty_like(st_filter)
        steering = I[I_LAW_KIND] == LAW_STEERING
        dfl = I[I_LAW_KIND] == LAW_DFL
        # (True, but not a literal: a literal argument would compile a kernel's other
        # specialization, one compile_all does not make)
        yes = n > 0
        nparts = part_p.shape[0]
        model = I[I_MODEL_KIND]     # (the closed form of the observer's and calibration's)
        while True:
            t = F[F_T0] + I[I_K_ENG] * F[F_DT]
            if not t <= F[F_END] + 1e-9:
                return 0
            if I[I_TICK] >= I[I_STOP_TICK] or t >= F[F_STOP_TIME]:
                I[I_REASON] = 11
                return 11
            if steering:
                if I[I_ST_MANEUVER] == ST_COMMAND and t - st_cmd[0] >= st_cmd[1] - 1e-9:
                    I[I_REASON] = 11    # the steering command ends: the law decides anew
                    I[I_STOP_WHY] = 1
                    return 11
                F_kept[:] = F
                I_kept[:] = I
                int_tau_kept[:] = int_tau
                filt_q_kept[:] = filt_q
                filt_v_kept[:] = filt_v
                st_filter_kept[:] = st_filter
            elif dfl:
                why = dfl_hand_back_due(F, I, dfl_p, dfl_out, t)
                if why != 0:
                    I[I_REASON] = 11
                    I[I_STOP_WHY] = why
                    return 11
            # The measured state: the plant's plus the sensor noise the caller drew (rows of
            # zeros without: the runner adds 0.0 then too)
            row = 0
            if I[I_NOISY] != 0:
                row = I[I_TICK] - I[I_NOISE_START]
                if row >= noise_q.shape[0]:     # (the noise drawn is used up: Python
                    I[I_REASON] = 11            # draws the next, the loop goes on later)
                    I[I_STOP_WHY] = 3
                    return 11
            for i in range(n):
                qt[i] = qpos[i]
                vt[i] = qvel[i]
                q[i] = qt[i] + noise_q[row, i]
                v[i] = vt[i] + noise_v[row, i]
            # ---- ControllerCore.on_state: ModelCalibration.update (the window's effort
            # integral, and at its samples the model's terms, taken by ModelCalibration.
            # take_samples after the run), the position filter, the tick's schedule
            window_ended = False
            if I[I_CALIB] != 0:
                tl = F[F_CAL_T_LAST]
                if not (tl < t <= tl + 10.0 * F[F_CAL_WINDOW]):
                    I[I_REASON] = 9
                    return 9
                for i in range(n):
                    int_tau[i] += held[i] * (t - tl)
                F[F_CAL_T_LAST] = t
                if not t - F[F_CAL_TIMES_LAST] < F[F_CAL_SP] - 1e-9:
                    cc = I[I_CAL_COUNT]
                    if cc >= ev_t.shape[0]:
                        I[I_REASON] = 8
                        return 8
                    # ModelCalibration._terms: p = M qdot and beta = C^T qdot - g of the model
                    # and of it with the masses, then the inertias, doubled; differences
                    for k in range(3):
                        momentum_terms(model, cal_p[k], q, v, Mp, cp, gp, ctp)
                        for i in range(n):   # ((M * qdot).sum(axis=1), as the reference)
                            pk = 0.0
                            for j in range(n):
                                pk += Mp[i, j] * v[j]
                            cal_pb[k, 0, i] = pk
                            cal_pb[k, 1, i] = ctp[i] - gp[i]
                    ev_t[cc] = t
                    for i in range(n):
                        ev_q[cc, i] = q[i]
                        ev_v[cc, i] = v[i]
                        ev_terms[cc, 0, i] = cal_pb[1, 0, i] - cal_pb[0, 0, i]
                        ev_terms[cc, 1, i] = cal_pb[2, 0, i] - cal_pb[0, 0, i]
                        ev_terms[cc, 2, i] = cal_pb[1, 1, i] - cal_pb[0, 1, i]
                        ev_terms[cc, 3, i] = cal_pb[2, 1, i] - cal_pb[0, 1, i]
                        ev_tau[cc, i] = int_tau[i]
                    I[I_CAL_COUNT] = cc + 1
                    F[F_CAL_TIMES_LAST] = t
                    if not t - F[F_CAL_T_A] < F[F_CAL_WINDOW] - 1e-9:
                        F[F_CAL_T_A] = t        # the window's row is formed: the next opens
                        window_ended = True
                        for i in range(n):
                            int_tau[i] = 0.0
            if I[I_FILT_ON] != 0:
                if not t > F[F_FILT_T] or t - F[F_FILT_T] > 0.1:
                    I[I_REASON] = 9
                    return 9
                position_filter_step(q, v, filt_q, filt_v, t - F[F_FILT_T], F[F_FILT_BW], qf)
                F[F_FILT_T] = t
            else:
                for i in range(n):
                    qf[i] = q[i]
            if t + 1e-9 < F[F_NEXT_TICK]:
                I[I_REASON] = 1
                return 1
            kk = int((t - F[F_ANCHOR]) / F[F_PERIOD] + 1e-6) + 1
            F[F_NEXT_TICK] = F[F_ANCHOR] + kk * F[F_PERIOD]
            if I[I_LAW_KIND] == LAW_COMPUTED_TORQUE:
                quintic = I[I_QUINTIC] != 0
                valid, saturated, done = computed_torque(  # (ComputedTorque._update_compiled)
                    out_ct, qf, v, ct_ref, t if quintic else 0.0, F[F_CT_START],
                    F[F_CT_DURATION], quintic, ct_gains, F[F_CT_TOL], F[F_CT_VTOL],
                    I[I_CT_KIND], ct_params, ct_M, ct_h)
                if not valid:
                    I[I_REASON] = 2
                    return 2
                for r in range(4):
                    for i in range(n):
                        last_out[r, i] = out_ct[r, i]
                for i in range(n):
                    law_e[i] = out_ct[0, i]
            elif dfl:
                reason, saturated = dfl_tick(F, I, dfl_p, dfl_P, dfl_M, dfl_grid_t,
                                             dfl_grid_th4, dfl_xi, dfl_out, dfl_work, t,
                                             qf, v, law_e)
                if reason:
                    I[I_REASON] = reason
                    return reason
                done = I[I_DFL_HOLD] != 0
            else:
                reason, saturated = steering_tick(F, I, st_cmd, st_pd, st_filter, st_out,
                                                  st_pfl, t, qf[0], qf[1], v[0], v[1])
                if reason == 12:
                    # The maneuver ends: back to the tick's start (the calibration sample
                    # it may have taken is forgotten with its count), and hand back there.
                    F[:] = F_kept
                    I[:] = I_kept
                    int_tau[:] = int_tau_kept
                    filt_q[:] = filt_q_kept
                    filt_v[:] = filt_v_kept
                    st_filter[:] = st_filter_kept
                    I[I_REASON] = 11
                    I[I_STOP_WHY] = 2
                    return 11
                if reason:
                    I[I_REASON] = reason
                    return reason
                done = I[I_ST_DONE] != 0
                for i in range(n):
                    law_e[i] = st_out[i]
            I[I_LAST_SAT] = 1 if saturated else 0
            if not done:
                I[I_ANY_MOVING] = 1
            if F[F_EFFORT_SCALE] != 1.0:    # (ControllerCore.effort_scale, from the calibration)
                for i in range(n):
                    law_e[i] = law_e[i] * F[F_EFFORT_SCALE]
            total = 0.0
            for i in range(n):
                total += law_e[i]
            if not math.isfinite(total):
                I[I_REASON] = 3
                return 3
            for i in range(n):      # np.minimum(np.maximum(effort, -limit), limit)
                e = law_e[i]
                lo = -eff_limit[i]
                e = e if (e >= lo or e != e) else lo
                hi = eff_limit[i]
                effort[i] = e if (e <= hi or e != e) else hi
            # ---- FaultSupervision.on_state (lockstep: the command held is the last tick's)
            if I[I_MONITOR] != 0:
                interval = t - F[F_SUP_PREV]
                if interval > 1.5 * F[F_SUP_PERIOD]:
                    I[I_REASON] = 5
                    return 5
                if interval < F[F_SUP_PERIOD]:
                    F[F_SUP_PERIOD] = interval
                head = I[I_RECENT_HEAD]
                for i in range(n):
                    recent[head, i] = last_cmd[i]
                I[I_RECENT_HEAD] = (head + 1) % W
                if I[I_RECENT_COUNT] < W:
                    I[I_RECENT_COUNT] += 1
                count = I[I_RECENT_COUNT]
                has_extra = F[F_PAIR_MARGIN] > 0.0 and count > 1
                if has_extra:
                    for i in range(n):
                        hi = -np.inf
                        lo = np.inf
                        for r in range(count):
                            x = recent[r, i]
                            if x > hi:
                                hi = x
                            if x < lo:
                                lo = x
                        extra[i] = F[F_PAIR_MARGIN] * (hi - lo) / F[F_BOUND_MARGIN]
                # ---- FaultMonitor.update
                expected_effort(last_cmd, mlimit, dgain, stuck, cmd, told)
                t_prev = F[F_OBS_TIME]
                dt = t - t_prev
                if not dt > 0.0:
                    I[I_REASON] = 9
                    return 9
                momentum_terms(model, believed_p, q, v, M, c, g, ct)
                momentum_step(dt, F[F_OBS_DT_PREV], I[I_TWO_SAMPLES] != 0 and I[I_QUADRATIC] != 0,
                              M, v, told, c, g, ct, obs_params, betas, momentum, residual, obs_out)
                for i in range(n):
                    momentum[i] = obs_out[0, i]
                    residual[i] = obs_out[1, i]
                    coriolis[i] = obs_out[2, i]
                    for j in range(n):
                        inertia[i, j] = M[i, j]
                I[I_TWO_SAMPLES] = 1
                F[F_OBS_DT_PREV] = dt
                F[F_OBS_TIME] = t
                measured = I[I_HAS_QDOT_PREV] != 0
                if measured:
                    measured_acceleration(v, qdot_prev, dt, qdd)
                for i in range(n):
                    qdot_prev[i] = v[i]
                I[I_HAS_QDOT_PREV] = 1
                end_stops(t, q, pmin, pmax, F[F_STOP_MARGIN], settle, stop_until, unjudged)
                # ResidualBounds.model_error: the parameters' shares, refreshed when due
                if nparts > 0:
                    if due(I, I_CALLS_ME, I_HAS_AT_ME, F, q, v, at_me_q, at_me_v):
                        for k in range(nparts):
                            momentum_terms(model, part_p[k], q, v, Mp, cp, gp, ctp)
                            part_difference(Mp, cp, gp, inertia, coriolis, k, dM, dc)
                model_error_bound(inertia, told, coriolis, v, fric_unc, uncertainty, dM, dc, qdd,
                                  measured, bound, bound_work)
                if has_extra:
                    for i in range(n):
                        bound[i] = bound[i] + extra[i]
                # ResidualBounds.noise_std, refreshed when due
                if due(I, I_CALLS_NS, I_HAS_AT_NS, F, q, v, at_ns_q, at_ns_v):
                    momentum_terms(model, believed_p, q, v, Mp, cp, gp, ctp)
                    if F[F_POS_NOISE] > 0.0:
                        for j in range(n):
                            for i in range(n):
                                shifted[i] = q[i]
                            shifted[j] += F[F_DQ]
                            momentum_terms(model, believed_p, shifted, v, M, c, g, ct)
                            noise_row(M, Mp, v, F[F_DQ], j, rows)
                    noise_std(Mp, rows, F[F_VEL_NOISE], F[F_POS_NOISE], bgain, dt, noise)
                # FaultDetector.update: thresholds and tests; any residual above ends the run
                dtd = t - F[F_DET_T] if I[I_DET_K] >= 0 else dt
                if not dtd > 0.0:
                    I[I_REASON] = 9
                    return 9
                I[I_DET_K] += 1
                detector_step(dtd, yes, det_gain, bound, told, residual, noise, yes,
                              F[F_FLOOR], F[F_SIGMAS], F[F_DET_MARGIN], dbound, ddemand, det_out,
                              tests)
                for i in range(n):
                    # (a reported joint, or one at its end stop: not judged)
                    if tests[1, i] and det_skip[i] == 0 and not unjudged[i]:
                        I[I_REASON] = 4
                        return 4
                # (what FaultDetector.update keeps: its filters, the last sample, the
                # history its reports are fitted on, when each joint became checkable)
                hh = I[I_HIST_HEAD]
                hist_t[hh] = t
                for i in range(n):
                    dbound[i] = det_out[0, i]
                    ddemand[i] = det_out[1, i]
                    det_last[0, i] = det_out[2, i]
                    det_last[1, i] = det_out[3, i]
                    det_last[2, i] = residual[i]
                    hist_r[hh, i] = residual[i]
                    hist_u[hh, i] = told[i]
                    hist_c[hh, i] = cmd[i]
                    hist_th[hh, i] = det_out[3, i]
                    if det_skip[i] != 0:
                        pass
                    elif unjudged[i]:
                        checkable[i] = 0
                    else:
                        if tests[0, i] and checkable[i] == 0:
                            checkable_since[i] = t
                        checkable[i] = 1 if tests[0, i] else 0
                I[I_HIST_HEAD] = (hh + 1) % hist_t.shape[0]
                if I[I_HIST_COUNT] < hist_t.shape[0]:
                    I[I_HIST_COUNT] += 1
                F[F_DET_T] = t
                F[F_SUP_PREV] = t
                for i in range(n):      # FaultSupervision.on_command: held over the next interval
                    last_cmd[i] = effort[i]
            # ---- PhaseMachine.on_controller_status, then on_state
            if I[I_GOAL_ON] != 0:
                I[I_LAW_DONE] = 1 if done else 0
                within = True
                emax = 0.0
                vmax = 0.0
                for i in range(n):
                    e = goal_pos[i] - q[i]
                    if hinges[i] != 0.0:
                        e = (e + _PI) % _TWO_PI - _PI
                    if not abs(e) <= F[F_PTOL]:
                        within = False
                    if not abs(-v[i]) <= F[F_VTOL]:
                        within = False
                    if abs(e) > emax or i == 0:
                        emax = abs(e)
                    if abs(v[i]) > vmax or i == 0:
                        vmax = abs(v[i])
                time_ok = I[I_TRACK] == 0 or t >= F[F_ACCEPTED] + F[F_GOAL_DURATION] - 1e-9
                finished = False
                if within and time_ok:
                    if F[F_WITHIN_SINCE] != F[F_WITHIN_SINCE]:
                        F[F_WITHIN_SINCE] = t
                    hold = F[F_SETTLE] if I[I_LAW_DONE] != 0 else F[F_LONG_SETTLE]
                    if t - F[F_WITHIN_SINCE] >= hold - 1e-9:
                        finished = True
                else:
                    F[F_WITHIN_SINCE] = np.nan
                if finished:
                    I[I_GOAL_ON] = 0
                    I[I_RUNNING] = 0
                    F[F_GOAL_TIME] = t
                    F[F_FINISH_EMAX] = emax
                    F[F_FINISH_VMAX] = vmax
                else:
                    # PhaseMachine._correction: a DFL motion of a regulate goal that ended
                    # off the goal is followed by another, planned by Python
                    if I[I_DFL_CORRECT] != 0 and I[I_LAW_DONE] != 0 and not within:
                        if F[F_OFF_SINCE] != F[F_OFF_SINCE]:
                            F[F_OFF_SINCE] = t
                        if (t - F[F_OFF_SINCE] >= F[F_CORRECTION_WAIT] - 1e-9
                                and I[I_CORRECTIONS_LEFT] != 0):
                            I[I_REASON] = 14
                            return 14
                    else:
                        F[F_OFF_SINCE] = np.nan
                    if t - F[F_ACCEPTED] > F[F_TIMEOUT]:
                        I[I_REASON] = 6
                        return 6
            # ---- the law's phase, the recording, the command to the plant, the steps
            d = 1 if done else 0
            # (computed torque's phase is its done flag; steering's does not change here)
            if I[I_LAW_KIND] == LAW_COMPUTED_TORQUE and d != I[I_LAST_DONE]:
                fc = I[I_FLIP_COUNT]
                if fc >= flip_t.shape[0]:
                    I[I_REASON] = 8
                    return 8
                flip_t[fc] = t
                flip_done[fc] = d
                I[I_FLIP_COUNT] = fc + 1
                I[I_LAST_DONE] = d
            if I[I_TICK] % I[I_RECORD_EVERY] == 0:
                rc = I[I_REC_COUNT]
                if rc >= rec_t.shape[0]:
                    I[I_REASON] = 8
                    return 8
                rec_t[rc] = t
                for i in range(n):
                    rec_q[rc, i] = qt[i]
                    rec_v[rc, i] = vt[i]
                    rec_e[rc, i] = applied[i]
                I[I_REC_COUNT] = rc + 1
            for i in range(n):
                held[i] = effort[i]     # (ControllerCore._last.effort)
                last_state[0, i] = q[i]
                last_state[1, i] = v[i]
                last_state[2, i] = qf[i]
            # The runner's delay line (``delay_steps``): the command reaches the plant once
            # ``delay`` newer ones wait behind it; until then the plant holds what it had.
            delay = pending.shape[0] - 1
            tail = (I[I_PENDING_HEAD] + I[I_PENDING_COUNT]) % pending.shape[0]
            for i in range(n):
                pending[tail, i] = effort[i]
            I[I_PENDING_COUNT] += 1
            if I[I_PENDING_COUNT] > delay:
                head = I[I_PENDING_HEAD]
                I[I_PENDING_HEAD] = (head + 1) % pending.shape[0]
                I[I_PENDING_COUNT] -= 1
                for i in range(n):      # SimEngine.set_command: np.clip to the plant's limits
                    e = pending[head, i]
                    lo = -plant_limit[i]
                    hi = plant_limit[i]
                    e = e if (e >= lo or e != e) else lo
                    e = e if (e <= hi or e != e) else hi
                    commanded[i] = e
                    # apply_faults, every fault acting (the loop hands back before one
                    # strikes): lost, a fraction, or held at what it applied before
                    kind = plant_fault[i]
                    if kind == FAULT_TORQUE_LOSS:
                        e = 0.0
                    elif kind == FAULT_PARTIAL:
                        e *= plant_fraction[i]
                    elif kind == FAULT_STUCK:
                        e = applied[i]
                    applied[i] = e
            for i in range(n):
                a = abs(applied[i])
                if a > limit_peak[i] or a != a:
                    limit_peak[i] = a
            for k in range(act_joint.shape[0]):
                ctrl[k] = applied[act_joint[k]]
            for s in range(steps):
                MJ_STEP(m_addr, d_addr)
            I[I_K_ENG] += steps
            total = 0.0
            for i in range(n):
                total += qpos[i]
            for i in range(n):
                total += qvel[i]
            if not math.isfinite(total):
                I[I_REASON] = 7
                return 7
            I[I_TICK] += 1
            F[F_T_LAST] = t
            if I[I_RUNNING] == 0 and t >= max(F[F_GOAL_TIME] + F[F_STOP_AFTER], F[F_RUN_UNTIL]):
                return 0
            if window_ended and I[I_CAL_PAUSE] != 0:
                I[I_REASON] = 15        # the calibration's window ended: Python follows it
                return 15
    return fused_ct_run


fused_ct_run = _build(_callee_digest())
