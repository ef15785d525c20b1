"""Offline runner: an experiment in one process, no ROS, as fast as the CPU allows.

The same pieces as the ROS stack, wired directly: the MuJoCo
:class:`~uam_sim.engine.SimEngine` (the plant), the controller's
:class:`~uam_control.controller.controller_core.ControllerCore` with the laws of
:mod:`uam_control.laws.registry`, and the supervisor's core (the
:class:`~uam_control.supervisor.phase_machine.PhaseMachine`, goal validation and the
generalized-momentum :class:`~uam_control.faults.fault_supervision.FaultSupervision`).
Every state is answered by the controller before the next step (lockstep), so
a run is deterministic. Used by tests, parameter sweeps and the benchmark.

Perturbations for robustness studies (none by default): the controller's and
observer's model masses and inertias scaled (``model.mass_scale``,
``model.inertia_scale`` in the node sections), plant friction (``sim_node
friction``), position and velocity noise (``sim_node position_noise``...),
and ``delay_steps``: the command computed from state k is applied from step
k + delay_steps on (a one-step transport delay).

Computed torque on a PR-structure robot, the usual case of a sweep, runs its ticks in one
compiled loop (:mod:`uam_experiments.fused_loop`) while nothing in the run needs the
Python objects (:func:`~uam_experiments.fused_offline.fused_blocker` says what does), and
hands the state back to them where something does (an actuator fault strikes, a later
goal is sent, a residual crosses its threshold): same result to the bit, several times
faster. ``fused=False`` runs every tick in Python.
"""

from __future__ import annotations

import copy
import math
import numbers
import time as _time
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from uam_control.controller.controller_core import ControllerCore
from uam_control.controller.controller_parameters import (CONTROLLER_PARAMETERS,
                                                         model_calibration_from)
from uam_experiments import fused_loop
from uam_experiments.experiment_config import Experiment, experiment_from_document
from uam_experiments.fused_offline import ABORT_REASONS, FUSED_START, fused_blocker, \
    run_fused, runs_in_loop, stop_time
from uam_control.faults.fault_monitor import FaultMonitor
from uam_control.faults.fault_settings import fault_settings_from
from uam_control.faults.fault_supervision import FaultSupervision
from uam_control.supervisor.goal_validation import validate_goal
from uam_control.kernels import compile_all
from uam_control.laws.registry import make_law, prepare_laws
from uam_control.laws.settings import law_settings_from
from uam_control.models.model_settings import ModelSettings
from uam_common.settings import settings_from
from uam_control.laws.law_request import LawError
from uam_control.supervisor.goal_settings import GoalSettings, RegulateSettings
from uam_control.supervisor.phase_machine import PhaseMachine, goal_reached_message
from uam_control.supervisor.supervisor_parameters import SUPERVISOR_PARAMETERS, goal_defaults
from uam_sim.engine import SimEngine
from uam_common.parameters import validate_parameters
from uam_sim.sim_parameters import SIM_PARAMETERS, per_joint, steps_per_publish


@dataclass
class OfflineResult:
    """What an offline run produced (arrays in robot order, SI units, sim time)."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray                  # applied by the plant
    phases: list = field(default_factory=list)    # (time, law, phase) at each change
    faults: list = field(default_factory=list)    # FaultReport
    goal_success: bool = False
    goal_message: str = ""
    goal_time: float = float("nan")
    compute_times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # s per evaluation
    wall_time: float = 0.0
    max_abs_effort: np.ndarray = field(default_factory=lambda: np.zeros(0))
    goal_check_time: float = float("nan")    # s of wall time the supervisor's checks took
    #: every goal's end, in order: (sim time s, success, message), a refused later goal
    #: (which leaves the running one) and one not sent before the end included; the last
    #: accepted goal's end is also ``goal_success`` / ``goal_message`` / ``goal_time``
    goal_ends: list = field(default_factory=list)
    law_build_times: list = field(default_factory=list)   # s of wall time per law built
    kernel_compile_time: float = 0.0   # s of wall time compiling (or loading) the kernels
    #: the plant's state when the run stopped (also when ``record_every`` skipped it)
    final_position: np.ndarray = field(default_factory=lambda: np.zeros(0))
    final_velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: ticks run by the compiled loop (their law evaluations are not in ``compute_times``)
    fused_ticks: int = 0
    #: the compiled loop's story: why it did not run, or its first hand-back to Python, or
    #: a give-way; its ticks, stretches and hand-backs if it ran more; what kept the run in
    #: Python at the end ("" if it ran from its start to the end)
    fused_note: str = ""

    @property
    def sim_time(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0


def _node_values(experiment: Experiment, node: str, specs) -> dict:
    values = dict(experiment.nodes.get(node, {}))
    values.setdefault("robot", experiment["robot"])
    known = {s.name for s in specs}
    return validate_parameters(specs, {k: v for k, v in values.items() if k in known})


def run_offline(experiment: Experiment, *, delay_steps: int = 0, noise_seed: int | None = None,
                overrides: dict | None = None, record_every: int = 1,
                stop_after_goal: float = 0.5, then=(), fused: bool = True) -> OfflineResult:
    """Run ``experiment`` offline.

    Parameters
    ----------
    experiment : Experiment
    delay_steps : int
        Commands reach the plant this many control periods late.
    noise_seed : int, optional
        Seed of the sensor noise (default: the sim section's ``noise_seed``).
    overrides : dict, optional
        ``{"sim_node": {...}, "controller_node": {...}, "supervisor_node": {...}}``
        parameter values on top of the experiment's.
    record_every : int
        Keep every N-th state in the result.
    stop_after_goal : float
        s of sim time simulated after the goal ended (at least until the experiment's
        ``run_until``).
    then : sequence of (float, dict)
        Goals sent later, as a user would: ``(sim time s, goal)`` with the experiment's
        ``goal`` fields (``action``, ``positions``, ``duration``, tolerances). Each is
        checked from the state at that time and replaces the goal running then (the
        action's preemption: the old goal ends "preempted"); a refused one leaves it.
    fused : bool
        Let the compiled loop take the ticks it can (same result); False: Python only.
    """
    if isinstance(record_every, bool) or not isinstance(record_every, numbers.Integral) \
            or record_every < 1:
        raise ValueError(f"record_every: must be an integer >= 1, got {record_every!r}")
    overrides = overrides or {}
    robot = experiment.robot
    sim_p = _node_values(experiment, "sim_node", SIM_PARAMETERS)
    sim_p.update(overrides.get("sim_node", {}))
    ctl_p = _node_values(experiment, "controller_node", CONTROLLER_PARAMETERS)
    ctl_p.update(overrides.get("controller_node", {}))
    sup_p = _node_values(experiment, "supervisor_node", SUPERVISOR_PARAMETERS)
    sup_p.update(overrides.get("supervisor_node", {}))

    steps = steps_per_publish(sim_p["physics_dt"], sim_p["publish_rate"])
    period = steps * sim_p["physics_dt"]
    engine = SimEngine(robot, physics_dt=sim_p["physics_dt"],
                       friction=per_joint(sim_p, "friction", robot),
                       effort_limit=per_joint(sim_p, "effort_limits", robot))
    engine.reset(experiment["start.position"], experiment["start.velocity"] or None)
    for fault in experiment.faults:
        engine.inject_fault(fault["joint"], fault["kind"], fault["fraction"], fault["at_time"])
    rng = np.random.default_rng(sim_p["noise_seed"] if noise_seed is None else noise_seed)

    law_settings = law_settings_from(ctl_p)
    prepare_laws(robot, law_settings)
    compile_time = compile_all()    # before the loop: no kernel compiles in it

    builds = []

    def factory(r, effective, request, t, q, qdot):
        began = _time.perf_counter()
        try:
            return make_law(r, effective, request, t, q, qdot, law_settings,
                            1.0 / ctl_p["control_rate"])
        finally:
            builds.append(_time.perf_counter() - began)

    core = ControllerCore(robot, ctl_p["control_rate"], factory,
                          brake_damping=ctl_p["brake.damping"],
                          position_filter_bandwidth=ctl_p["position_filter_bandwidth"],
                          calibration=model_calibration_from(ctl_p, robot))
    machine = PhaseMachine(robot, settings_from(GoalSettings, sup_p, "goal."),
                           settings_from(RegulateSettings, sup_p))
    faults = None
    detection, pairing = fault_settings_from(sup_p)
    if pairing.enabled:
        monitor = FaultMonitor(settings_from(ModelSettings, sup_p, "model.").believed(robot),
                               detection)
        # Lockstep: every command answers the state before it, exactly.
        faults = FaultSupervision(monitor, replace(pairing, exact_in_lockstep=True))
        faults.pair_exactly(True)

    result = OfflineResult(np.zeros(0), np.zeros((0, robot.n)), np.zeros((0, robot.n)),
                           np.zeros((0, robot.n)))
    result.fused_note = "" if fused else "fused=False"
    defaults = goal_defaults(sup_p)
    kind = experiment["goal.action"]
    started = _time.perf_counter()
    try:
        goal = validate_goal(
            robot, machine.effective, kind, [], experiment["goal.positions"],
            position_tolerance=experiment["goal.position_tolerance"],
            velocity_tolerance=experiment["goal.velocity_tolerance"],
            timeout=experiment["goal.timeout"] or (experiment["duration"] if kind == "regulate"
                                                   else 0.0),
            defaults=defaults, now=0.0, duration=experiment["goal.duration"],
            compensator_start=experiment["goal.compensator_start"],
            compensator_end=experiment["goal.compensator_end"],
            open_loop=experiment["goal.open_loop"], plan_start=experiment["goal.plan_start"],
            q_now=engine.q, qdot_now=engine.qdot, stuck=machine.stuck)
    except LawError as error:
        result.goal_message = str(error)
        result.goal_check_time = _time.perf_counter() - started
        return result
    result.goal_check_time = _time.perf_counter() - started
    result.law_build_times = builds
    result.kernel_compile_time = compile_time

    def finish(t, success, message):
        result.goal_ends.append((t, bool(success), message))
        result.goal_success, result.goal_message, result.goal_time = success, message, t

    running = [True]     # a goal is running (its end not yet recorded)

    def apply(actions, t):
        for action in actions:
            if action.kind == "command":
                core.request_law(action.request)
            elif action.kind == "finish" and running[0]:
                running[0] = False
                finish(t, action.success, action.message)
    apply(machine.start_goal(goal, 0.0), 0.0)
    schedule = sorted(((float(at), dict(g)) for at, g in then), key=lambda e: e[0])

    def send(t, g, q, v):
        """A later goal, checked from the state now (the goal server's ``_execute``)."""
        kind = g.get("action", "regulate")
        try:
            new = validate_goal(
                robot, machine.effective, kind, [], g["positions"],
                position_tolerance=g.get("position_tolerance", 0.0),
                velocity_tolerance=g.get("velocity_tolerance", 0.0),
                timeout=g.get("timeout", 0.0), defaults=defaults, now=t,
                duration=g.get("duration", 0.0), q_now=q, qdot_now=v, stuck=machine.stuck)
        except LawError as error:
            result.goal_ends.append((t, False, f"refused: {error}"))
            return
        if running[0]:
            finish(t, False, f"preempted by a new {kind} goal")
        running[0] = True
        result.goal_time = math.nan
        apply(machine.start_goal(new, t), t)

    pending = deque()
    times, qs, vs, es, computes = [], [], [], [], []
    last_phase = None
    k = 0
    end_time = experiment["duration"]
    limit_peak = np.zeros(robot.n)
    fused_compile = 0.0
    # The tick at which the compiled loop is tried next (None: never again).
    try_fused = FUSED_START if fused else None
    notes = _FusedNotes() if fused else None
    outside = None      # a law object the loop does not run: no try while it is in force
    while engine.time <= end_time + 1e-9:
        if k == try_fused and core.law is outside:
            try_fused = k + RETRY_TICKS
        elif k == try_fused:
            try_fused = None
            why = fused_blocker(engine=engine, core=core, faults=faults, machine=machine,
                                steps=steps, running=running[0])
            if not why:
                stretch = run_fused(
                    engine=engine, core=core, faults=faults, machine=machine, steps=steps,
                    k=k, record_every=record_every, end_time=end_time,
                    goal_time=result.goal_time,
                    # (a later goal to send: the run goes on after this one's end)
                    stop_after_goal=math.inf if schedule else stop_after_goal,
                    run_until=experiment["run_until"],
                    last_phase_done=last_phase == (core.law_name, "hold"),
                    limit_peak=limit_peak, rng=rng, position_noise=sim_p["position_noise"],
                    velocity_noise=sim_p["velocity_noise"], pending=pending,
                    delay_steps=delay_steps, stop=stop_time(engine, schedule, steps))
                fused_compile += stretch.compile_time   # (once per process, before its loop)
                if stretch.reason in (0, 11):
                    _take_stretch(stretch, result, core, times, qs, vs, es)
                    if stretch.finished is not None:
                        t_end, e_max, v_max = stretch.finished
                        running[0] = False
                        finish(t_end, True, goal_reached_message(t_end, e_max, v_max))
                    limit_peak, k = stretch.limit_peak, stretch.last_tick
                    if stretch.reason == 0:
                        notes.ran(k)
                        result.fused_note = notes.text(result.fused_ticks)
                        break
                    # Handed back: Python goes on from the tick the loop stopped at, with
                    # the noise it drew and the delay line it left.
                    _skip_noise(rng, stretch.ticks, robot.n, sim_p["position_noise"],
                                sim_p["velocity_noise"])
                    if stretch.pending is not None:
                        pending = deque(stretch.pending)
                    if stretch.ticks:
                        last_phase = (core.law_name, core._last.output.phase)
                    notes.ran(k, stretch.why)
                else:
                    notes.gave_way(k, ABORT_REASONS[stretch.reason])
            else:
                notes.blocked(why)
                if not runs_in_loop(core):
                    outside = core.law
            # Back in the loop once Python has done what it was for (sent the later goal
            # and switched to its law, decided the next steering command...), if it can;
            # not after it gave way at its first tick: what stopped it there may hold at
            # every tick, and each try would cost a stretch's set-up.
            if not notes.gave_up:
                try_fused = k + RETRY_TICKS
            result.fused_note = notes.text(result.fused_ticks)
        t = engine.time
        q_true, v_true = engine.q, engine.qdot
        q = q_true + (rng.normal(0.0, sim_p["position_noise"], robot.n)
                      if sim_p["position_noise"] > 0 else 0.0)
        v = v_true + (rng.normal(0.0, sim_p["velocity_noise"], robot.n)
                      if sim_p["velocity_noise"] > 0 else 0.0)
        tick = core.on_state(t, q, v)
        if tick.evaluated:
            computes.append(tick.compute_time)
        effort = tick.effort
        if faults is not None:
            for report in faults.on_state(t, q, v):
                result.faults.append(report)
            faults.on_command(t, effort)
            group = faults.ready_group(t)
            if group:
                apply(machine.on_fault(group, t), t)
        status = tick.output
        apply(machine.on_controller_status(core.law_name, status.phase, status.iteration,
                                           status.done, t, core.request.sequence,
                                           core.fallback_note or status.note), t)
        apply(machine.on_state(t, q, v), t)
        while schedule and t >= schedule[0][0] - 1e-9:
            send(t, schedule.pop(0)[1], q, v)
        phase = (core.law_name, status.phase)
        if phase != last_phase:
            result.phases.append((t, *phase))
            last_phase = phase
        if k % record_every == 0:
            times.append(t)
            qs.append(q_true)
            vs.append(v_true)
            es.append(engine.applied_effort)
        pending.append(effort)
        if len(pending) > delay_steps:
            engine.set_command(pending.popleft())
        limit_peak = np.maximum(limit_peak, np.abs(engine.applied_effort))
        engine.step(steps)
        k += 1
        if (not schedule and not running[0]
                and t >= max(result.goal_time + stop_after_goal,
                             experiment["run_until"])):
            break
    result.wall_time = _time.perf_counter() - started - fused_compile
    result.kernel_compile_time += fused_compile
    result.t = np.array(times)
    result.position = np.array(qs)
    result.velocity = np.array(vs)
    result.effort = np.array(es)
    result.compute_times = np.array(computes)
    result.max_abs_effort = limit_peak
    result.final_position, result.final_velocity = engine.q, engine.qdot
    if running[0]:
        result.goal_success, result.goal_time = False, math.nan
        result.goal_message = "no result within the experiment's duration"
    for at, _ in schedule:
        result.goal_ends.append((at, False, "not sent: after the experiment's duration"))
    return result


#: Ticks after a hand-back, or a try the loop could not take, at which it is tried again
#: (the blocker is cheap: at every tick).
RETRY_TICKS = 1


class _FusedNotes:
    """``OfflineResult.fused_note``: the first try's outcome (why the loop could not run,
    or its first hand-back, or a give-way); then, if the loop ran more than that, its
    ticks, stretches and hand-backs; and what kept the run in Python at the last try, if
    it was the last event. "" for a run the loop took from its start to its end."""

    def __init__(self):
        self.first, self.last = None, ""
        self.stretches = self.hand_backs = 0
        self.gave_up = False

    def ran(self, k, why=None):
        """A stretch ran; ``why``: what it handed back for (None: it ran to the end)."""
        self.stretches += 1
        self.last = ""
        if why is not None:
            self.hand_backs += 1
            if self.first is None:
                self.first = f"handed back to Python at tick {k}: {why}"

    def gave_way(self, k, why):
        self.last = f"gave way at tick {k}: {why}"
        self.gave_up = True
        if self.first is None:
            self.first = self.last

    def blocked(self, why):
        self.last = why
        if self.first is None:
            self.first = why

    def text(self, ticks) -> str:
        if self.first is None:
            return ""
        parts = [self.first]
        if self.stretches > 1 or (self.stretches and not self.first.startswith("handed")):
            parts.append(f"{ticks} ticks compiled in {self.stretches} stretches, "
                         f"{self.hand_backs} hand-backs")
        if self.last and self.last != self.first:
            parts.append(f"then in Python: {self.last}")
        return "; ".join(parts)


def _skip_noise(rng, ticks, n, position_noise, velocity_noise) -> None:
    """Draw from ``rng`` the sensor noise of ``ticks`` ticks, as the runner would have
    (the compiled loop drew it from a copy)."""
    parts = (position_noise > 0) + (velocity_noise > 0)
    if ticks and parts:
        rng.standard_normal((ticks, parts * n))


def _take_stretch(stretch, result, core, times, qs, vs, es) -> None:
    """Append what the compiled loop recorded to the run's (the phases as the loop's
    ``(time, law, phase)`` changes would have been)."""
    times.extend(stretch.t.tolist())
    qs.extend(stretch.position)
    vs.extend(stretch.velocity)
    es.extend(stretch.effort)
    for t, done in stretch.phase_flips:
        result.phases.append((t, core.law_name, "hold" if done else "regulation"))
    result.fused_ticks += stretch.ticks


#: A short computed-torque regulation of ``pr_full`` (0.3 s of sim time) that runs the loop.
_WARM_UP = {"experiment": {
    "name": "compiled_loop_warm_up", "robot": "pr_full", "mode": "lockstep", "duration": 0.3,
    "figures": "pr", "start": {"position": [0.1, 0.1]},
    "goal": {"action": "regulate", "positions": [0.0, 0.0], "position_tolerance": 1e-3,
             "velocity_tolerance": 1e-3}},
    "supervisor_node": {"ros__parameters": {"regulate_duration": 0.2}}}


def warm_up_compiled_loop() -> float:
    """Compile the offline compiled loop, or load it from numba's cache, by running it
    once (a short computed-torque run); returns the s the kernels and the loop took
    (about 0 once the process has them). ``make build`` calls it to fill the cache."""
    if not fused_loop.AVAILABLE:
        return 0.0
    experiment = experiment_from_document(copy.deepcopy(_WARM_UP), "compiled loop warm-up")
    result = run_offline(experiment, record_every=100)
    assert result.fused_ticks > 0, result.fused_note
    return result.kernel_compile_time
