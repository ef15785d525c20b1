"""The DFL tracking law of the (XY)_a(RR)_u robot in the offline compiled loop
(:mod:`uam_experiments.fused_loop`): its tick while it tracks its plan and in its hold at
the goal after T (:func:`dfl_tick`), the tick-start checks that hand back to Python
(:func:`dfl_hand_back_due`), when the loop can run it (:func:`dfl_blocker`), the arrays it
starts from (:func:`dfl_arguments`) and the law's state it hands back
(:func:`dfl_hand_back`).

The loop's tick is :meth:`FlatTracking.update <uam_control.laws.dfl.flat_tracking.
FlatTracking.update>` on its usual path: the compensator state predicted at the last
tick, the kernel :func:`~uam_control.kernels.dfl_kernels.dfl_track` (the one the law
calls), the tracking-error limit and the count of clipped efforts; in the hold, the PD of
the base and the PFL (4) by :func:`~uam_control.kernels.dfl_kernels.pfl_xy`. Whatever
the law does otherwise is left to its Python: the plan's end (the hold's first tick sets
its target), a tick off the period (re-propagation), an ``xi1`` reset, a singular or
non-finite state and a lost plan.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.kernels.dfl_kernels import clip_xy, dfl_track, dfl_workspace, pfl_xy
from uam_control.laws.control_law import ControlOutput
from uam_control.laws.dfl.flat_tracking import FlatTracking
from uam_control.laws.dfl.modes import Phase

from uam_experiments.fused_state import INDEX, LAW_DFL, njit_part as _njit

globals().update(INDEX)

__all__ = ["dfl_tick", "dfl_hand_back_due", "dfl_blocker", "dfl_arguments", "dfl_hand_back",
           "DFL_ABORT", "HAND_BACK_WHY"]

#: The loop's return value when the law leaves its usual path within a tick (it stops
#: tracking, or its kernel hands the tick to the reference): Python takes that tick.
DFL_ABORT = 13

#: ``I_STOP_WHY`` of :func:`dfl_hand_back_due`'s hand-backs.
HAND_BACK_WHY = {4: "the DFL plan ends (the hold at the goal starts)",
                 5: "a DFL tick off the control period",
                 6: "the DFL compensator's xi1 is reset (eq. 17)"}


@_njit
def dfl_hand_back_due(F, I, p, out, t):
    """Why the tick at ``t`` must be Python's (:data:`HAND_BACK_WHY`), 0 if it need not:
    all known at the tick's start (``p``: the kernel's parameters; ``out``: its output
    of the last tick, whose ``[24:28]`` is this tick's compensator state)."""
    if I[I_DFL_HOLD] != 0:
        return 0
    if t - F[F_DFL_T0] >= p[17] - 1e-9:
        return 4
    if not abs(t - F[F_DFL_T_PRED]) <= 1e-9:
        return 5
    if not p[15] * out[24] >= F[F_DFL_XI1_FLOOR]:
        return 6
    return 0


@_njit
def dfl_tick(F, I, p, P, M, grid_t, grid_th4, xi_last, out, work, t, q, v, law_e):
    """One tick of the law at ``t`` from the filtered positions ``q`` and velocities
    ``v`` (4,): the effort into ``law_e`` (4,), the kernel's output into ``out`` (45,)
    (in the hold: the effort at ``[28:32]``, the base acceleration at ``[32:34]``), the
    compensator state used into ``xi_last`` (4,); ``work``: the kernel's scratch
    (:func:`~uam_control.kernels.dfl_kernels.dfl_workspace`). Returns ``(reason, clipped)``:
    :data:`DFL_ABORT` if Python must take this tick, else 0."""
    if I[I_DFL_HOLD] != 0:
        # FlatTracking._hold at the goal, then _output's clip
        kp, kd = F[F_DFL_KP], F[F_DFL_KD]
        ax = kp * (F[F_DFL_GX] - q[0]) - kd * v[0]
        ay = kp * (F[F_DFL_GY] - q[1]) - kd * v[1]
        tx, ty, _ = pfl_xy(p, q[2], q[3], v[0], v[1], v[2], v[3], ax, ay)
        if not (math.isfinite(tx) and math.isfinite(ty)):
            return DFL_ABORT, False
        tx, ty, clipped = clip_xy(tx, ty, p[18], p[19])
        out[28], out[29], out[30], out[31] = tx, ty, 0.0, 0.0
        out[32], out[33] = ax, ay
    else:
        # FlatTracking._track with the compensator state predicted at the last tick
        x0, x1, x2, x3 = out[24], out[25], out[26], out[27]
        if p[16] * math.cos(q[3]) < F[F_DFL_C34_MIN]:
            return DFL_ABORT, False
        err, status, clipped = dfl_track(out, p, P, M, q[0], q[1], q[2], q[3], v[0], v[1],
                                         v[2], v[3], x0, x1, x2, x3, t - F[F_DFL_T0],
                                         grid_t, grid_th4, work)
        limit = F[F_DFL_ERR_LIMIT]
        if status != 0 or (limit > 0.0 and err > F[F_DFL_FIRST_ERR] + limit):
            return DFL_ABORT, False
        xi_last[0], xi_last[1], xi_last[2], xi_last[3] = x0, x1, x2, x3
        F[F_DFL_T_PRED] = t + p[14]
    if clipped:
        I[I_DFL_CLIPPED] += 1
    for i in range(4):
        law_e[i] = out[28 + i]
    return 0, clipped


def runs_dfl(law, name) -> bool:
    """Whether ``law`` is the DFL tracking law the loop runs (not the open loop)."""
    return (isinstance(law, FlatTracking) and name == "dfl_tracking"
            and not getattr(law, "_open_loop", False))


def dfl_blocker(law, core) -> str:
    """Why the DFL law's tick cannot run in the loop now ("" when it can)."""
    if law._kernel_params is None or core.robot.n != 4:
        return "DFL without its compiled kernel"
    if law._phase is Phase.HOLD:
        return "" if law._hold_target is not None else "DFL before its hold"
    if law._phase is not Phase.TRACKING or law._t_pred is None or law._first_error is None:
        return "DFL not yet tracking, or stopped for good (singular hold, lost plan)"
    return ""


def dfl_arguments(law, setf, seti):
    """The loop's DFL arrays ``(p, P, M, grid_t, grid_th4, xi_last, out, work)`` from ``law``
    (its scalars set by ``setf``, ``seti``); zeros of the loop's types for None."""
    if law is None:
        P = np.zeros((1, 14))
        return (np.zeros(20), P, np.zeros((26, 12)), np.zeros(0), np.zeros(0), np.zeros(4),
                np.zeros(45), dfl_workspace(P))
    seti("law_kind", LAW_DFL)
    hold = law._phase is Phase.HOLD
    seti("dfl_hold", hold), seti("dfl_clipped", law.stats["clipped"])
    setf("dfl_t0", law._t0), setf("dfl_c34_min", law.c34_min)
    setf("dfl_xi1_floor", law.xi1_floor), setf("dfl_err_limit", law.tracking_error_limit)
    setf("dfl_kp", law.kp), setf("dfl_kd", law.kd)
    out, xi_last = np.zeros(45), np.zeros(4)
    if hold:
        setf("dfl_gx", law._hold_target[0]), setf("dfl_gy", law._hold_target[1])
    else:
        setf("dfl_first_err", law._first_error), setf("dfl_t_pred", law._t_pred)
        out[24:28] = law._xi_pred
    grid_t, grid_th4 = law._anchor_grid()
    # (the kernel's scratch is the law's own: it holds what the law's last tick left)
    return (law._kernel_params.copy(), np.array(law.plan._P, dtype=float, order="C"),
            law._M.copy(), grid_t.copy(), grid_th4.copy(), xi_last, out, law._work)


def dfl_hand_back(law, geti, getf, xi_last, out, q) -> ControlOutput:
    """Write the loop's ticks into ``law`` (as :meth:`FlatTracking._tracked` leaves it)
    and return its output of the last tick (``q``: the positions it was given)."""
    law.stats["clipped"] = geti("dfl_clipped")
    note = "effort clipped to limits" if geti("last_sat") else ""
    if geti("dfl_hold"):
        return ControlOutput(effort=out[28:32].copy(), acceleration=out[32:34].copy(),
                             reference_position=np.array(law._goal),
                             reference_velocity=np.zeros(4), phase=Phase.HOLD._value_,
                             done=True, note=note, extras={})
    out = out.copy()
    law._xi, law._t_last = xi_last.tolist(), getf("t_last")
    law._E_last, law._EE_end = out[0:12], out[12:24]
    law._t_pred, law._xi_pred = getf("dfl_t_pred"), out[24:28].tolist()
    v1, v2, psi = out[42:45].tolist()
    extras = {"xi": law._xi, "z_error": out[0:12].reshape(6, 2), "v": (v1, v2),
              "c34": math.cos(q[3]), "psi": psi}
    return ControlOutput(effort=out[28:32], acceleration=out[32:34],
                         reference_position=out[34:38], reference_velocity=out[38:42],
                         phase=Phase.TRACKING._value_, done=False, note=note, extras=extras)
