"""The DFL planning-and-tracking control law of the (XY)_a(RR)_u robot (no rclpy).

:class:`DFLTracking` is :class:`~.flat_tracking.FlatTracking` (see there for the
algorithm) with a second mode and a one-call constructor from the robot spec.

Open loop
---------
``mode="open_loop"`` applies a precomputed effort sequence, no feedback, and PFL with
``a = 0`` after T. ``open_loop_input="sampled"``: the plan's PFL effort at mid-period
``t + h/2`` (the literal "plan's tau sampled at 1 kHz"; on the paper's example it misses
the goal by ~1.6 rad because the open loop amplifies the O(h^2) hold error ~6e7-fold,
ERRATA 9). ``open_loop_input="zoh"`` (default): the hold-consistent sequence of
:func:`.zoh_feedforward.zoh_effort_sequence` (the tracking law's efforts on the
controller's model, computed once at construction, ~1 s for T = 10 s), which differs from
the sampled one by milli-newtons and reaches the goal to ~2e-5 on an exact plant. Ticks
must then fall on the grid ``start_time + k h``; off-grid ticks fall back to the sampled
effort (note says so).
"""

from __future__ import annotations

import numpy as np

from uam_control.models.xyrr_model import XYRRModel

from .flat_tracking import FlatTracking
from .modes import Mode, OpenLoopInput, Phase
from .plan import RestToRestPlan
from .plan_construction import plan_rest_to_rest
from .plan_search import plan_from_state
from .settings import DEFAULT_OPEN_LOOP_INPUT, DEFAULT_POLE, DEFAULT_XI_GOAL, DEFAULT_XI_START
from .tracking import TrackingGains
from .zoh_feedforward import zoh_effort_sequence

__all__ = ["DFLTracking"]


class DFLTracking(FlatTracking):
    """Rest-to-rest planning + tracking by dynamic feedback linearization (Sect. VI).

    Parameters
    ----------
    model, plan, gains
        As for :class:`~.flat_tracking.FlatTracking`; ``plan`` from
        :func:`.plan_rest_to_rest` or :func:`.plan_from_state`.
    mode : Mode or {"tracking", "open_loop"}
    open_loop_input : OpenLoopInput or {"zoh", "sampled"}
        Effort sequence of ``mode="open_loop"`` (see the module docstring).
    **kwargs
        ``period``, ``start_time``, ``hold_gains``, ``xi1_floor``, ``c34_min``,
        ``effort_limit``, ``name`` as for :class:`~.flat_tracking.FlatTracking`.
    """

    def __init__(self, model, plan: RestToRestPlan, gains: TrackingGains | None = None, *,
                 mode: Mode | str = Mode.TRACKING,
                 open_loop_input: OpenLoopInput | str = DEFAULT_OPEN_LOOP_INPUT, **kwargs):
        try:
            mode = Mode(mode)
        except ValueError:
            raise ValueError(f"DFLTracking.mode must be one of "
                             f"{tuple(m.value for m in Mode)}, got {mode!r}") from None
        try:
            open_loop_input = OpenLoopInput(open_loop_input)
        except ValueError:
            raise ValueError("DFLTracking.open_loop_input must be 'zoh' or 'sampled', "
                             f"got {open_loop_input!r}") from None
        self.mode = mode
        self.open_loop_input = open_loop_input
        self._open_loop = mode is Mode.OPEN_LOOP
        super().__init__(model, plan, gains, **kwargs)
        self._zoh = None
        if self._open_loop:
            # Bound per instance, so that a tracking tick runs FlatTracking's code alone.
            self._in_motion, self._after_motion = self._open_loop_tick, self._open_loop_end
            if open_loop_input is OpenLoopInput.ZOH:
                self._zoh = zoh_effort_sequence(model, plan, self.period, self.gains).tolist()

    @classmethod
    def from_spec(cls, spec, q_start, q_goal, duration, *, xi_start=DEFAULT_XI_START,
                  xi_goal=DEFAULT_XI_GOAL, poles=DEFAULT_POLE, qdot_start=None,
                  plan_options=None, **kwargs) -> "DFLTracking":
        """Build model, plan (checked against the spec's limits) and law in one call.

        Parameters
        ----------
        spec : RobotSpec
            The robot as the law must treat it (q3, q4 passive, e.g.
            ``spec.with_passive(["q3", "q4"])`` after their actuators failed).
        q_start, q_goal : array_like, shape (4,)
            Start (the measured position when switching mid-motion) and rest goal.
        duration : float
            T (s).
        xi_start, xi_goal : array_like, shape (4,), or None
            Compensator values at 0 and T. ``None``: chosen by the search of
            :func:`.plan_from_state` (from a moving state the rest-to-rest defaults,
            ERRATA 9's values for the paper's example, are rarely a good choice).
        poles : float or array_like
            Eq. (18) poles, see :meth:`TrackingGains.from_poles`.
        qdot_start : array_like, shape (4,), optional
            Measured joint velocities at ``q_start``. None: the rest-to-rest plan of
            :func:`.plan_rest_to_rest`. Given (moving or not): :func:`.plan_from_state`,
            whose plan starts at the measured ``(q, qdot)`` with the law's compensator
            start, so tracking starts at the first tick with no transient.
        plan_options : dict, optional
            More keywords for :func:`.plan_from_state` (``max_duration``,
            ``xi1_values``, ``signs``, ``samples``, ...).
        **kwargs
            For :class:`DFLTracking` (``mode``, ``period``, ``start_time``, ...).

        Raises
        ------
        PlanError
            If the plan is refused.
        """
        model = XYRRModel.from_spec(spec)
        limits = dict(position_min=spec.position_min, position_max=spec.position_max)
        if qdot_start is None and xi_start is not None and xi_goal is not None:
            plan = plan_rest_to_rest(model, q_start, q_goal, duration, xi_start, xi_goal,
                                     **limits)
        else:
            options = dict(plan_options or {})
            options.update(limits)
            qdot0 = np.zeros(4) if qdot_start is None else qdot_start
            plan = plan_from_state(model, q_start, qdot0, q_goal, duration, xi_start,
                                   xi_goal, **options)
        return cls(model, plan, TrackingGains.from_poles(poles), **kwargs)

    def reset(self) -> None:
        super().reset()
        if self._open_loop:
            self._phase = Phase.OPEN_LOOP

    def _open_loop_end(self, q, qd):
        """The open loop's tick at plan times >= T: PFL with a = 0."""
        tx, ty = self._pfl(q, qd, 0.0, 0.0)
        return self._output(tx, ty, (0.0, 0.0), self._goal, [0.0] * 4, Phase.HOLD, True)

    def _open_loop_tick(self, time, s, q, qd):
        """The open loop's tick at plan times in [0, T)."""
        note = ""
        sm = min(s + 0.5 * self.period, self.plan.duration)
        qp, qdp, _, a = self.plan.state_scalar(sm)
        tx = ty = None
        if self._zoh is not None:
            k = int(round(s / self.period))
            if abs(s - k * self.period) <= 1e-6 and 0 <= k < len(self._zoh):
                tx, ty = self._zoh[k]
            else:
                note = "tick off the open-loop grid: sampled plan effort"
        if tx is None:
            tx, ty = self._pfl(qp, qdp, a[0], a[1])
        q_ref, qd_ref = self.plan.reference_scalar(s, self.plan.flat_scalar(s))
        return self._output(tx, ty, a, q_ref, qd_ref, Phase.OPEN_LOOP, False, note)
