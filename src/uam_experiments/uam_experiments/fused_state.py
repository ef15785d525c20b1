"""The offline compiled loop's state layout (:mod:`uam_experiments.fused_loop`): the names
of its float and int scalars (``F``, ``I``; ``F_<NAME>`` / ``I_<NAME>`` are their indices,
module globals of the modules that compile against them: :data:`INDEX`), the codes of its
laws, steering maneuvers and plant faults, and the numba options its functions compile
with."""

from __future__ import annotations

try:  # numba is optional: without it the offline runner runs every tick in Python
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None

__all__ = ["FLOATS", "INTS", "INDEX", "njit", "njit_part", "numba"]

#: numba.njit with the kernels' options (the Python function itself without numba: the
#: loop is then not available and never called)
njit = (numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
        if numba is not None else (lambda function: function))
#: The same, without numba's on-disk cache, for the functions compiled only into the loop
#: (fused_laws, fused_dfl): numba keys a cached function on its own file, so a cached
#: part would keep a changed kernel's old code (and the old F_/I_ indices) when the loop,
#: keyed on all its callees' sources, compiles again; the loop's cache holds their code.
njit_part = (numba.njit(cache=False, nogil=True, fastmath=False, error_model="numpy")
             if numba is not None else (lambda function: function))

#: Names of the float scalars in ``F``, in order (``F_<NAME>`` is the index).
FLOATS = ("t0", "dt", "end", "period", "anchor", "next_tick", "filt_bw", "filt_t",
          "ct_start", "ct_duration", "ct_tol", "ct_vtol", "sup_period", "sup_prev",
          "pair_margin", "bound_margin", "obs_time", "obs_dt_prev", "stop_margin",
          "pos_noise", "vel_noise", "dq", "move_q", "move_v", "det_t", "floor", "sigmas",
          "det_margin", "ptol", "vtol", "accepted", "goal_duration", "timeout",
          "within_since", "settle", "long_settle", "stop_after", "run_until", "goal_time",
          "finish_emax", "finish_vmax", "cal_t_a", "cal_t_last", "cal_times_last",
          "cal_window", "cal_sp", "stop_time", "t_last", "st_t_last", "st_a_last",
          "st_wacc_last", "st_period", "st_k2", "st_friction", "st_limit", "st_x", "st_z",
          "st_wq", "st_peak_f", "st_peak_a", "st_pd_deadline", "st_pd_t0", "st_progress",
          "st_last_q2", "st_m_start", "st_m_duration", "st_m_t", "st_m_e", "st_m_w",
          "dfl_t0", "dfl_t_pred", "dfl_first_err", "dfl_err_limit", "dfl_xi1_floor",
          "dfl_c34_min", "dfl_kp", "dfl_kd", "dfl_gx", "dfl_gy", "off_since",
          "correction_wait", "effort_scale")
#: Names of the int scalars in ``I``, in order.
INTS = ("steps", "k_eng", "tick", "filt_on", "quintic", "ct_kind", "monitor", "recent_count",
        "recent_head", "has_qdot_prev", "two_samples", "quadratic", "refresh", "calls_me",
        "has_at_me", "calls_ns", "has_at_ns", "det_k", "goal_on", "track", "law_done",
        "running", "record_every", "rec_count", "flip_count", "last_done", "reason",
        "calib", "cal_count", "noisy", "noise_start", "pending_head",
        "pending_count", "stop_tick", "hist_head", "hist_count", "last_sat", "any_moving",
        "law_kind", "st_filter", "st_adapt", "st_saturated", "st_ok", "st_done", "stop_why",
        "st_maneuver", "st_phase", "st_m_samples", "model_kind", "dfl_hold", "dfl_clipped",
        "dfl_correct", "corrections_left", "cal_pause")
#: ``{"F_<NAME>": index, "I_<NAME>": index}``; ``globals().update(INDEX)`` in a module
#: whose compiled functions index ``F`` and ``I`` (numba freezes them as constants).
INDEX = {**{f"F_{name.upper()}": i for i, name in enumerate(FLOATS)},
         **{f"I_{name.upper()}": i for i, name in enumerate(INTS)}}
globals().update(INDEX)

#: The plant's actuator faults, per joint (``plant_fault``): none or one of
#: :data:`uam_sim.actuator_faults.FAULT_KINDS`.
FAULT_NONE, FAULT_TORQUE_LOSS, FAULT_PARTIAL, FAULT_STUCK = 0, 1, 2, 3
FAULT_CODES = {"torque_loss": FAULT_TORQUE_LOSS, "partial": FAULT_PARTIAL, "stuck": FAULT_STUCK}

#: ``I[I_MODEL_KIND]``: the closed form of the observer's and calibration's models (the
#: kinds of :mod:`uam_control.kernels.model_kernels`).
MODEL_PR, MODEL_XYRR = 1, 2
#: ``I[I_LAW_KIND]``: the law the loop runs.
LAW_COMPUTED_TORQUE, LAW_STEERING, LAW_DFL = 0, 1, 2
#: ``I[I_ST_MANEUVER]``: the steering maneuver (a command (20): STEER or PULSE; the PD of
#: alignment, re-alignment and hold; the coast into the contraction region; the
#: measurement coast of noisy sensors), and
#: ``I[I_ST_PHASE]`` for the PD.
ST_COMMAND, ST_PD, ST_COAST_REGION, ST_MEASURE, ST_COAST_WINDOW, ST_SPIN = range(6)
ST_OTHER_PHASE, ST_HOLD, ST_REALIGNMENT = 0, 1, 2
#: ``st_pd``: AlignmentPD's (q1d, kp, kd, realign_kp, realign_kd, speed_limit,
#: align_tolerance, align_velocity_tolerance, realign_tolerance,
#: realign_velocity_tolerance, acceleration_limit, time_max), then q2d, the hold band
#: (position, velocity), the goal tolerances (position, velocity), and the coast's sigma,
#: distance, start speed, start time and coast_time_max; from 22 the coast to a pulse
#: window's: the goal frame's S and sigma, the planner's alpha_window, entry,
#: speed_nominal, coast_time_max, speed_max, travel_speed, reverse_route (1.0 or 0.0),
#: pulse_window, and the maneuver's need, target and start time; or the spin-down's: the
#: goal's q1d, the planner's acceleration_limit, excursion_limit, kd, the maneuver's
#: spin_exit, spin_sign and start time, and coast_time_max.
ST_PD_SIZE = 35
