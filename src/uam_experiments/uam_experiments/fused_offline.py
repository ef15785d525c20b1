"""The offline runner's compiled stretch: when it applies, the state it starts from, and
what it hands back (see :mod:`uam_experiments.fused_loop`).

:func:`fused_blocker` says why a run cannot go on in the compiled loop ("" when it can):
it runs computed torque with the PR and XYRR closed forms, iterative steering (but its
boundary approach and wait) and the XYRR DFL tracking law, in exact lockstep, with the
actuator faults acting as they do, at the state rate, with a quiet fault detector (sensor
noise, a command delay and the model calibration are in the loop).
:func:`run_fused` copies the Python objects' state into arrays, runs the compiled loop on
the plant's own ``mjData`` and returns what it recorded.

The hand-back: the loop stops at the start of the tick where Python must take over, and
:func:`_hand_back` writes into the Python objects (controller core, fault supervision
with the observer, bounds and detector history, phase machine, delay line) the state
their own ticks would have left; the run goes on in Python from that tick, and the runner
tries the loop again at the next tick. That tick is known beforehand for an actuator
fault's onset and a later goal (:func:`stop_time`); for an event the loop meets (a
residual above its threshold, the goal's timeout...) it runs again from its start up to
that tick (the plant put back by ``mj_setState``). The model calibration's estimate is
followed as in Python (:mod:`uam_experiments.fused_calibration`). The result is the
Python run's, to the bit, either way.
"""

from __future__ import annotations

import copy
import math
import time as _time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from uam_control.faults.fault_detection import HISTORY
from uam_control.faults.fault_monitor import END_STOP_MARGIN
from uam_control.faults.residual_bounds import _DQ, REFRESH_MOVE
from uam_control.kernels import computed_torque_kernels as ctk
from uam_control.laws.computed_torque.computed_torque import ComputedTorque
from uam_control.laws.steering.iterative_steering import IterativeSteering
from uam_control.supervisor.phase_machine import Phase, _hinges
from uam_sim.native_step import addresses

from uam_experiments import fused_loop as _loop
from uam_experiments import fused_state as _state
from uam_experiments.fused_dfl import (DFL_ABORT, HAND_BACK_WHY, dfl_arguments, dfl_blocker,
                                       runs_dfl)
from uam_experiments.fused_calibration import (PAUSED, REPLAN, CalibrationFollower,
                                               calibration_arguments)
from uam_experiments.fused_handback import hand_back
from uam_experiments.fused_models import closed_form, model_parameters
from uam_experiments.fused_steering import steering_arguments, steering_blocker

__all__ = ["FusedStretch", "fused_blocker", "runs_in_loop", "run_fused", "stop_time",
           "ABORT_REASONS"]

#: Why a compiled run stopped before the run's end (the loop's return value; 0: it did
#: not): the caller then goes on in Python from where it started.
ABORT_REASONS = {1: "the controller holds a tick (control rate below the state rate)",
                 2: "an invalid state", 3: "a non-finite effort",
                 4: "a residual above its threshold", 5: "a gap in the states",
                 6: "the goal's timeout", 7: "the plant diverged",
                 8: "the recording is full", 9: "a state not after the last",
                 11: "handed back to Python",
                 # (not returned: the loop puts the tick back and hands back, 11)
                 12: "the steering law decides its next maneuver",
                 DFL_ABORT: "the DFL law leaves its usual tick (it stops tracking, or its "
                            "kernel hands a tick to the reference)",
                 14: "the supervisor plans a DFL correction motion"}

#: The compiled loop takes over at this tick: the ticks before it start the observer,
#: the filter and the detector in Python (their first samples are special cases).
FUSED_START = 2

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION

#: Ticks of sensor noise drawn for a stretch at once (the loop hands back after them).
NOISE_TICKS = 20000

@dataclass
class FusedStretch:
    """What the compiled loop did (arrays robot order, SI, sim time)."""

    reason: int                      # 0: ran to the run's end; else fused_loop.ABORT_REASONS
    ticks: int = 0
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    effort: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    phase_flips: list = field(default_factory=list)     # (t, done) where the phase changed
    finished: tuple | None = None    # (t, |e| max, |v| max) if the goal was reached
    limit_peak: np.ndarray = field(default_factory=lambda: np.zeros(0))
    last_tick: int = 0               # the runner's k after the stretch
    compile_time: float = 0.0        # s compiling (or loading) the loop, before it ran
    #: after a hand-back (``reason`` 11): the runner's delay line then (oldest first)
    pending: list | None = None
    why: str = ""                    # what the hand-back was for


def fused_blocker(*, engine, core, faults, machine, steps, running) -> str:
    """Why the run cannot go on in the compiled loop now ("" when it can)."""
    if not _loop.AVAILABLE:
        return "numba or MuJoCo's C library is missing"
    law = core.law
    name = core.request.law
    if not runs_in_loop(core):
        return (f"law {name} (the compiled loop runs computed torque, iterative steering and "
                f"DFL tracking)")
    if isinstance(law, ComputedTorque):
        if not law.compiled or law._kind not in (ctk.PR, ctk.XYRR) or not (
                law.reference is None or law._quintic):
            return ("computed torque without a closed form (PR, XYRR) or with a general "
                    "reference")
    else:
        why = dfl_blocker(law, core) if runs_dfl(law, name) else steering_blocker(law, core)
        if why:
            return why
    if engine._brake is not None:
        return "the simulator's brake"
    acting = [f for f in engine._faults if f.active(engine.time, engine._tol)]
    if len({f.joint for f in acting}) != len(acting) or any(
            f.kind not in _state.FAULT_CODES for f in acting):
        return "two actuator faults on one joint"
    if (core._build is not None or core._pending is not None or core._last is None
            or (core.gain != 1.0).any()):
        return "a law being built, or a derated actuator"
    if not math.isfinite(core._next_tick) or abs(core.period - engine._dt * steps) > 1e-12:
        return "a control rate other than the state rate"
    calibration = core.calibration
    kinds = set()
    if calibration is not None:
        kinds.add(closed_form(calibration._models))
        if calibration.window_clock() is None or None in kinds:
            return "a model calibration without an open window, or not of a closed form"

    if not running or machine.goal is None or machine.active_law != name \
            or machine.phase == Phase.DONE or machine.sequence != core.request.sequence:
        return f"no {name} goal running"
    if faults is not None:
        monitor = faults.monitor
        det = monitor.detector
        if not (faults.exact and faults.command_lag == 0 and not faults.pair_by_arrival
                and faults._running and not faults._states and not faults.stalls
                and faults._recent and faults._prev_time is not None
                and faults._period is not None and len(faults._times) == 1
                and faults._times[0] in faults._commands and not faults._group):
            return "fault supervision not in a steady exact pairing"
        if not monitor.compiled or det._k < 0 or any(
                not st.reported and (st.count or st.detected >= 0 or st.alarm)
                for st in det._joints):
            return "a fault detector that is not quiet (but for the joints it reported)"
        obs = monitor.observer
        models = [obs.model] + [model for _, model in monitor.bounds._parts]
        kinds.add(closed_form(models))
        if None in kinds or monitor.bounds.model is not obs.model:
            return "an observer model other than a closed form (PR, XYRR)"
        if len(kinds) > 1:
            return "an observer and a model calibration of two structures"
        if obs.time is None or getattr(monitor, "_qdot_prev", None) is None:
            return "an observer not yet started"
    return ""


def runs_in_loop(core) -> bool:
    """Whether the loop runs the controller's law at all (computed torque, iterative
    steering, DFL tracking): False holds for as long as that law object is in force."""
    law, name = core.law, core.request.law
    return ((isinstance(law, ComputedTorque) and name == "computed_torque")
            or (type(law) is IterativeSteering and name == "iterative_steering")
            or runs_dfl(law, name))


def stop_time(engine, schedule, steps) -> tuple[float, str]:
    """``(sim time s, why)`` from which the compiled loop hands back to Python: the tick
    whose steps an actuator fault strikes in (:meth:`ActuatorFault.active`, one tick
    early), or at which a later goal of ``schedule`` (``(sim time, goal)``, sorted) is
    sent; ``(inf, "")`` if none."""
    times = [(f.onset - engine._tol - steps * engine._dt,
              f"the {f.kind} fault of {f.joint_name or 'joint ' + str(f.joint)} strikes")
             for f in engine._faults if not f.active(engine.time, engine._tol)]
    if schedule:
        times.append((schedule[0][0] - 1e-9, "a later goal is sent"))
    return min(times, default=(math.inf, ""), key=lambda e: e[0])


def run_fused(*, engine, core, faults, machine, steps, k, record_every, end_time, goal_time,
              stop_after_goal, run_until, last_phase_done, limit_peak, rng, position_noise,
              velocity_noise, pending, delay_steps, stop=(math.inf, ""),
              stop_tick=None, pause=False) -> FusedStretch:
    """Run the compiled loop from the runner's tick ``k``; returns what it did.

    ``rng`` is the runner's generator of the sensor noise (std ``position_noise``,
    ``velocity_noise``; 0: none): the loop's noise is drawn from a copy of it, in the
    runner's order (per tick the positions', then the velocities'), so ``rng`` is left as
    it was. ``pending`` is the runner's delay line of ``delay_steps`` commands (oldest
    first). On an abort (``reason`` > 0) nothing of it is kept: the plant is as it was."""
    fl = _loop
    robot_n = engine._qpos.shape[0]
    n = robot_n
    F = np.zeros(len(fl.FLOATS))
    I = np.zeros(len(fl.INTS), dtype=np.int64)

    def setf(name, value):
        F[fl.FLOATS.index(name)] = value

    def seti(name, value):
        I[fl.INTS.index(name)] = int(value)

    setf("t0", engine._t0), setf("dt", engine._dt), setf("end", end_time)
    seti("steps", steps), seti("k_eng", engine._k), seti("tick", k)
    setf("period", core.period), setf("anchor", core._anchor)
    setf("next_tick", core._next_tick)
    pf = core.position_filter
    filt_q, filt_v = np.zeros(n), np.zeros(n)
    if pf.enabled:
        if pf._t is None:
            return FusedStretch(reason=9)
        seti("filt_on", 1), setf("filt_bw", pf.bandwidth), setf("filt_t", pf._t)
        filt_q, filt_v = pf._q.astype(float).copy(), pf._v.astype(float).copy()
    law = core.law
    steering = type(law) is IterativeSteering
    dfl_law = law if runs_dfl(law, core.request.law) else None
    dfl = dfl_arguments(dfl_law, setf, seti)
    st_cmd, st_pfl, st_filter, st_out, st_pd = steering_arguments(law if steering else None,
                                                                  setf, seti)
    if steering:
        # (the phase the runner sees is the law's own: no flip of the loop's two names)
        last_phase_done = law._done_flag
    if steering or dfl_law is not None:
        ct_ref, ct_gains, ct_params = np.zeros((3, n)), np.zeros((2, n)), np.zeros(5)
        ct_M, ct_h = np.zeros((n, n)), np.zeros(n)
        setf("ct_duration", 1.0)
    else:
        seti("law_kind", _state.LAW_COMPUTED_TORQUE)
        seti("quintic", law._quintic), seti("ct_kind", law._kind)
        if law._quintic:
            setf("ct_start", float(law.reference.start_time))
            setf("ct_duration", law.reference.T)
        else:
            setf("ct_start", 0.0), setf("ct_duration", 1.0)
        setf("ct_tol", law.tolerance), setf("ct_vtol", law.velocity_tolerance)
        ct_ref, ct_gains = law._ref.copy(), law._gains.copy()
        ct_params, ct_M, ct_h = law._params.copy(), law._M.copy(), law._h.copy()
    eff_limit = np.asarray(core.effective.effort_limit, dtype=float).copy()

    # Fault supervision (zeros of the right shapes when the observer is off)
    parts = 0
    if faults is not None:
        monitor, det = faults.monitor, faults.monitor.detector
        obs, bounds = monitor.observer, monitor.bounds
        parts = len(bounds._parts)
        seti("monitor", 1)
        setf("sup_period", faults._period), setf("sup_prev", faults._prev_time)
        setf("pair_margin", faults.pairing_margin)
        setf("bound_margin", det.settings.bound_margin)
        last_cmd = np.asarray(faults._commands[faults._times[0]], dtype=float).copy()
        W = faults._recent.maxlen
        recent = np.zeros((W, n))
        for i, row in enumerate(faults._recent):
            recent[i] = row
        seti("recent_count", len(faults._recent)), seti("recent_head", len(faults._recent) % W)
        mlimit, dgain = monitor.effort_limit.copy(), monitor.delivered_gain.astype(float).copy()
        stuck = monitor.stuck_effort.astype(float).copy()
        qdot_prev = np.asarray(monitor._qdot_prev, dtype=float).copy()
        seti("has_qdot_prev", 1)
        setf("obs_time", obs.time), setf("obs_dt_prev", obs._dt_prev)
        seti("two_samples", obs._two_samples), seti("quadratic", obs.quadratic)
        obs_params, betas = obs._params.copy(), obs._betas.copy()
        momentum, residual = obs.momentum.astype(float).copy(), obs.residual.astype(float).copy()
        inertia, coriolis = np.array(obs.inertia, dtype=float), np.array(obs.coriolis, float)
        seti("model_kind", closed_form([obs.model]))
        believed_p = model_parameters([obs.model])[0]
        pmin, pmax = monitor.position_min.copy(), monitor.position_max.copy()
        settle, stop_until = monitor._settle.astype(float).copy(), monitor._stop_until.copy()
        setf("stop_margin", END_STOP_MARGIN)
        part_p = (model_parameters([model for _, model in bounds._parts]) if parts
                  else np.zeros((0, believed_p.shape[0])))
        uncertainty = bounds._uncertainty.astype(float).copy()
        dM, dc = bounds._dM.copy(), bounds._dc.copy()
        fric_unc = bounds.friction_uncertainty.copy()
        noise, rows = np.asarray(bounds._noise, dtype=float).copy(), bounds._rows.copy()
        setf("pos_noise", bounds.position_noise), setf("vel_noise", bounds.velocity_noise)
        setf("dq", _DQ), setf("move_q", REFRESH_MOVE[0]), setf("move_v", REFRESH_MOVE[1])
        seti("refresh", bounds.refresh)
        at_me_q, at_me_v, at_ns_q, at_ns_v = (np.zeros(n) for _ in range(4))
        for what, (qa, va), calls, has in (("model_error", (at_me_q, at_me_v), "calls_me",
                                            "has_at_me"),
                                           ("noise_std", (at_ns_q, at_ns_v), "calls_ns",
                                            "has_at_ns")):
            seti(calls, bounds._calls[what])
            at = bounds._at[what]
            if at is not None:
                qa[:], va[:] = at
                seti(has, 1)
        bgain = bounds.gain.copy()
        seti("det_k", det._k), setf("det_t", det._t[-1])
        det_gain = det.gain.copy()
        dbound, ddemand = det.bound.astype(float).copy(), det.demand.astype(float).copy()
        setf("floor", det.settings.threshold_floor), setf("sigmas", det.settings.noise_sigmas)
        setf("det_margin", det.settings.bound_margin)
    else:
        last_cmd, recent = np.zeros(n), np.zeros((2, n))
        mlimit, dgain, stuck, qdot_prev = (np.zeros(n) for _ in range(4))
        obs_params, betas = np.zeros((2, n)), np.zeros((2, n))
        momentum, residual, coriolis = np.zeros(n), np.zeros(n), np.zeros(n)
        inertia, believed_p = np.zeros((n, n)), np.zeros(5)
        pmin, pmax, settle, stop_until = (np.zeros(n) for _ in range(4))
        part_p, uncertainty = np.zeros((0, 5)), np.zeros(0)
        dM, dc = np.zeros((0, n, n)), np.zeros((0, n))
        fric_unc, noise, rows = np.zeros(n), np.zeros(n), np.zeros((n, n))
        at_me_q, at_me_v, at_ns_q, at_ns_v, bgain = (np.zeros(n) for _ in range(5))
        det_gain, dbound, ddemand = np.zeros(n), np.zeros(n), np.zeros(n)
        seti("refresh", 1)

    g = machine.goal
    seti("goal_on", 1), seti("track", g.kind == "track")
    setf("ptol", g.position_tolerance), setf("vtol", g.velocity_tolerance)
    setf("accepted", g.accepted_at), setf("goal_duration", g.duration), setf("timeout", g.timeout)
    setf("within_since", math.nan if machine._within_since is None else machine._within_since)
    setf("off_since", math.nan if machine._off_since is None else machine._off_since)
    r = machine.regulate
    seti("dfl_correct", g.kind == "regulate" and machine.active_law == "dfl_tracking")
    seti("corrections_left", machine._corrections < r.regulate_dfl_corrections)
    setf("correction_wait", r.regulate_dfl_correction_wait)
    seti("law_done", machine._law_done)
    setf("settle", machine.goal_settings.settle_time)
    setf("long_settle", machine.goal_settings.long_settle_time)
    goal_pos = np.asarray(g.position, dtype=float).copy()
    hinges = np.zeros(n)
    hinges[_hinges(tuple(engine._spec.joint_types))] = 1.0
    setf("stop_after", stop_after_goal), setf("run_until", run_until)
    setf("goal_time", goal_time), seti("running", 1)
    setf("stop_time", stop[0]), seti("stop_tick", 2**62 if stop_tick is None else stop_tick)
    setf("t_last", math.nan)
    seti("record_every", record_every), seti("last_done", last_phase_done)

    left = int(math.floor((end_time + 1e-9 - (engine._t0 + engine._k * engine._dt))
                          / (steps * engine._dt))) + 2
    rec_rows = max(left // record_every + 2, 2)
    rec_t, rec_q = np.zeros(rec_rows), np.zeros((rec_rows, n))
    rec_v, rec_e = np.zeros((rec_rows, n)), np.zeros((rec_rows, n))
    flip_t, flip_done = np.zeros(4096), np.zeros(4096, dtype=np.int64)
    applied = engine._applied.astype(float).copy()
    peak = np.asarray(limit_peak, dtype=float).copy()
    plant_limit = np.asarray(engine._limit, dtype=float).copy()
    act_joint = np.asarray(engine._act_joint, dtype=np.int64).copy()
    held = np.asarray(core._last.effort, dtype=float).copy()
    commanded = engine._command.astype(float).copy()
    plant_fault, plant_fraction = np.zeros(n, dtype=np.int64), np.zeros(n)
    for f in engine._faults:
        if f.active(engine.time, engine._tol):     # (one that strikes later: a hand-back)
            plant_fault[f.joint], plant_fraction[f.joint] = _state.FAULT_CODES[f.kind], f.fraction
    cal_p, int_tau, ev_t, ev_q, ev_v, ev_terms, ev_tau = calibration_arguments(
        core, setf, seti, left, n)
    follower = None
    if core.calibration is not None:
        phase = "hold" if dfl_law is not None and I[fl.INTS.index("dfl_hold")] else "tracking"
        follower = CalibrationFollower(core, phase, pause)
        seti("cal_pause", follower.pause)
    setf("effort_scale", core.effort_scale)

    noise_q, noise_v = np.zeros((1, n)), np.zeros((1, n))
    if position_noise > 0 or velocity_noise > 0:
        draws = copy.deepcopy(rng)
        seti("noisy", 1), seti("noise_start", k)
        # The runner draws rng.normal(0.0, std, n) per tick, positions' first: numpy forms
        # each as 0.0 + std * z from the same stream of standard normals, drawn here at once.
        parts = [std for std in (position_noise, velocity_noise) if std > 0]
        # (at most NOISE_TICKS ahead: the loop hands back where they are used up)
        drawn = min(left, NOISE_TICKS)
        z = draws.standard_normal((drawn, len(parts) * n))
        noise_q, noise_v = np.zeros((drawn, n)), np.zeros((drawn, n))
        column = 0
        for std, out in ((position_noise, noise_q), (velocity_noise, noise_v)):
            if std > 0:
                out[:] = 0.0 + std * z[:, column:column + n]
                column += n

    waiting = np.zeros((delay_steps + 1, n))
    for i, effort in enumerate(pending):
        waiting[i] = effort
    seti("pending_count", len(pending))

    # What the hand-back gives the Python objects: the law's last output, the detector's
    # last sample and history, the last measured (and filtered) state.
    last_out, det_last, last_state = np.zeros((4, n)), np.zeros((3, n)), np.zeros((3, n))
    checkable, checkable_since = np.zeros(n, dtype=np.int64), np.full(n, math.nan)
    hist_t, hist_r, hist_u, hist_c, hist_th = (np.zeros(HISTORY), np.zeros((HISTORY, n)),
                                               np.zeros((HISTORY, n)), np.zeros((HISTORY, n)),
                                               np.zeros((HISTORY, n)))
    det_skip = np.zeros(n, dtype=np.int64)
    if faults is not None:
        for i, st in enumerate(faults.monitor.detector._joints):
            checkable[i], checkable_since[i] = st.checkable, st.checkable_since
            det_skip[i] = st.reported

    m, d = engine._model, engine._data
    saved = np.empty(mujoco.mj_stateSize(m, _STATE))
    mujoco.mj_getState(m, d, saved, _STATE)
    m_addr, d_addr = addresses(m, d)
    arguments = (
        m_addr, d_addr, d.qpos, d.qvel, d.ctrl, act_joint, plant_limit, F, I,
        filt_q, filt_v, ct_ref, ct_gains, ct_params, ct_M, ct_h, eff_limit,
        last_cmd, recent, mlimit, dgain, stuck, qdot_prev, obs_params, betas,
        momentum, residual, inertia, coriolis, believed_p, pmin, pmax, settle,
        stop_until, part_p, uncertainty, dM, dc, fric_unc, noise, rows, at_me_q,
        at_me_v, at_ns_q, at_ns_v, bgain, det_gain, dbound, ddemand, goal_pos,
        hinges, applied, peak, rec_t, rec_q, rec_v, rec_e, flip_t, flip_done,
        held, cal_p, int_tau, ev_t, ev_q, ev_v, ev_terms, ev_tau, noise_q, noise_v, waiting,
        last_out, det_last, checkable, checkable_since, hist_t, hist_r, hist_u, hist_c,
        hist_th, last_state, st_cmd, st_pfl, st_filter, st_out, commanded, plant_fault,
        plant_fraction, det_skip, st_pd, *dfl,
        # (the bounds' own scratch: it holds what their last evaluation left)
        faults.monitor.bounds._work if faults is not None else np.zeros((n + 2, n)))
    compile_time = _compile(arguments)
    samples = (ev_t, ev_q, ev_v, ev_terms, ev_tau)

    def calibration_now():
        return (samples, int(I[fl.INTS.index("cal_count")]),
                float(F[fl.FLOATS.index("cal_t_last")]), int_tau)

    reason = fl.fused_ct_run(*arguments)
    while reason == PAUSED:
        # A calibration window ended in the tick just run: the calibration takes it and the
        # controller follows its estimate, as at that tick in Python; the loop goes on
        # from the next tick with the efforts' scale, or hands a re-plan to Python there.
        if follower.window_ended(*calibration_now()):
            I[fl.INTS.index("reason")], I[fl.INTS.index("stop_why")] = 11, REPLAN
            reason = 11
            break
        F[fl.FLOATS.index("effort_scale")] = core.effort_scale
        reason = fl.fused_ct_run(*arguments)
    abort_tick = int(I[fl.INTS.index("tick")])
    again = dict(engine=engine, core=core, faults=faults, machine=machine, steps=steps, k=k,
                 record_every=record_every, end_time=end_time, goal_time=goal_time,
                 stop_after_goal=stop_after_goal, run_until=run_until,
                 last_phase_done=last_phase_done, limit_peak=limit_peak, rng=rng,
                 position_noise=position_noise, velocity_noise=velocity_noise,
                 pending=pending, delay_steps=delay_steps, stop=stop)
    if (1 <= reason <= 9 or reason in (DFL_ABORT, 14)) and stop_tick is None \
            and abort_tick > k:
        # Run again up to the start of the tick that aborted, and hand back there: the
        # Python objects then take that tick as if they had run every one before it.
        mujoco.mj_setState(m, d, saved, _STATE)
        if follower is not None:
            follower.restore()
        stretch = run_fused(**again, stop_tick=abort_tick, pause=follower is not None
                            and follower.pause)
        stretch.compile_time += compile_time
        if stretch.reason == 11 and stretch.last_tick == abort_tick:
            stretch.why = ABORT_REASONS[int(reason)]
        return stretch
    if reason in (0, 11) and follower is not None \
            and not follower.stretch_ended(*calibration_now()):
        # The controller followed an estimate meanwhile: again, pausing at every window.
        mujoco.mj_setState(m, d, saved, _STATE)
        stretch = run_fused(**again, stop_tick=stop_tick, pause=True)
        stretch.compile_time += compile_time
        return stretch
    if reason not in (0, 11):
        mujoco.mj_setState(m, d, saved, _STATE)
        if follower is not None:
            follower.restore()
        return FusedStretch(reason=int(reason), compile_time=compile_time)

    def geti(name):
        return int(I[fl.INTS.index(name)])

    def getf(name):
        return float(F[fl.FLOATS.index(name)])

    # The plant's clock and applied effort as SimEngine.step and set_command leave them.
    engine._k = geti("k_eng")
    d.time = engine._t0 + engine._k * engine._dt
    engine._command[:] = commanded
    engine._applied[:] = applied
    rc, fc = geti("rec_count"), geti("flip_count")
    handed = None
    if reason == 11:
        handed = hand_back(core=core, faults=faults, machine=machine, k=k, geti=geti,
                           getf=getf, filt_q=filt_q, filt_v=filt_v, last_out=last_out,
                           last_state=last_state, held=held, recent=recent, settle=settle,
                           stop_until=stop_until, momentum=momentum, residual=residual,
                           inertia=inertia, coriolis=coriolis, betas=betas, ct_M=ct_M,
                           ct_h=ct_h, st_filter=st_filter, st_out=st_out,
                           at=(at_me_q, at_me_v, at_ns_q, at_ns_v), noise=noise, rows=rows,
                           dM=dM, dc=dc, dbound=dbound, ddemand=ddemand, det_last=det_last,
                           checkable=checkable, checkable_since=checkable_since,
                           history=(hist_t, hist_r, hist_u, hist_c, hist_th), waiting=waiting,
                           dfl=dfl)
    finished = None
    if geti("running") == 0:
        finished = (getf("goal_time"), getf("finish_emax"), getf("finish_vmax"))
    return FusedStretch(
        reason=int(reason), ticks=geti("tick") - k, t=rec_t[:rc].copy(), position=rec_q[:rc].copy(),
        velocity=rec_v[:rc].copy(), effort=rec_e[:rc].copy(),
        phase_flips=[(float(flip_t[i]), bool(flip_done[i])) for i in range(fc)],
        finished=finished, limit_peak=peak, last_tick=geti("tick"),
        compile_time=compile_time, pending=handed,
        why="" if reason == 0 else {1: "the steering command ends",
                                    2: ABORT_REASONS[12],
                                    3: "the sensor noise drawn is used up",
                                    REPLAN: "the model calibration asks for a re-plan",
                                    **HAND_BACK_WHY}.get(
                                        geti("stop_why"), stop[1]))


def _compile(arguments) -> float:
    """Compile the loop for the types of ``arguments`` (or load it from the cache), if
    this process has not; returns the s it took, 0 if nothing was to do."""
    import numba
    # (numba.typeof of every argument costs a millisecond: once per kind of arguments)
    key = tuple((a.dtype.char, a.ndim, a.flags.c_contiguous) if isinstance(a, np.ndarray)
                else type(a) for a in arguments)
    if key in _COMPILED:
        return 0.0
    signature = tuple(numba.typeof(a) for a in arguments)
    started = _time.perf_counter()
    if signature not in _loop.fused_ct_run.overloads:
        _loop.fused_ct_run.compile(signature)
    _COMPILED.add(key)
    return _time.perf_counter() - started


#: The kinds of arguments (:func:`_compile`) the loop has been compiled for in this process.
_COMPILED: set = set()
