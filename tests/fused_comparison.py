"""What the compiled-loop tests share: an experiment with changed values, a run in the
compiled loop beside the Python run, their comparison to the bit, and the Python objects'
states at a tick of each run (attribute by attribute)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from uam_experiments import offline_runner
from uam_experiments.experiment_config import load_experiment
from uam_experiments.offline_runner import run_offline

RESULT_ARRAYS = ("t", "position", "velocity", "effort", "max_abs_effort", "final_position",
                 "final_velocity")


def experiment_with(name="pr_full_regulate", start=None, **values):
    """config/experiments/``name``.yaml with its start position and ``experiment.*``
    values (``goal.positions=...``) changed."""
    experiment = load_experiment(f"config/experiments/{name}.yaml")
    changed = dict(experiment.values)
    if start is not None:
        changed["experiment.start.position"] = list(start)
    for key, value in values.items():
        changed[f"experiment.{key}"] = value
    return dataclasses.replace(experiment, values=changed)


def assert_same_run(fused, python) -> None:
    """Every array of the two results equal to the bit, and the same events."""
    for name in RESULT_ARRAYS:
        a, b = getattr(fused, name), getattr(python, name)
        assert a.shape == b.shape and np.array_equal(a, b), name
    assert fused.phases == python.phases
    assert fused.goal_ends == python.goal_ends
    assert (fused.goal_success, fused.goal_message) == (python.goal_success, python.goal_message)
    assert fused.goal_time == python.goal_time or (math.isnan(fused.goal_time)
                                                   and math.isnan(python.goal_time))
    # (every field, to the bit: the fits of a report made after a hand-back read the
    # detector's history the loop kept)
    assert [repr(r) for r in fused.faults] == [repr(r) for r in python.faults]


def both_runs(experiment, **kwargs):
    """``(fused, python)``: :func:`run_offline` with the compiled loop and in Python."""
    fused = run_offline(experiment, **kwargs)
    python = run_offline(experiment, fused=False, **kwargs)
    assert python.fused_ticks == 0 and python.fused_note == "fused=False"
    return fused, python


def object_state(obj, seen=None, depth=0) -> object:
    """An object's attributes, recursively, as plain values (arrays to the bit)."""
    seen = set() if seen is None else seen
    if isinstance(obj, np.ndarray):
        return ("array", obj.dtype.str, obj.shape, obj.tobytes())
    if isinstance(obj, float) and math.isnan(obj):
        return "nan"
    if obj is None or isinstance(obj, (bool, int, float, str, np.generic)):
        return obj
    if isinstance(obj, dict):
        return {k: object_state(v, seen, depth + 1) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)) or type(obj).__name__ == "deque":
        return [object_state(v, seen, depth + 1) for v in obj]
    if id(obj) in seen or depth > 6 or callable(obj) and not hasattr(obj, "__dict__"):
        return type(obj).__name__
    seen.add(id(obj))
    attributes = getattr(obj, "__dict__", None)
    if attributes is None and dataclasses.is_dataclass(obj):
        attributes = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    if not isinstance(attributes, dict) or type(obj).__module__.startswith("numba"):
        return type(obj).__name__
    return {k: object_state(v, seen, depth + 1) for k, v in attributes.items()}


#: What the hand-back leaves as it is, and why it may: the store of past commands keeps
#: only the last (pairing reads the newest; lockstep has no lag), the compiled ticks have
#: no compute time (nor deadlines missed by one: the machine's pace), and the law's
#: objects are compared on their own (steering) or are the same in both runs.
NOT_HANDED_BACK = {"_commands", "_command_times", "compute_time_max", "missed_deadlines",
                   "clock", "factory", "law", "_law_scales", "switch_log"}
#: Wall-clock times measured in Python (a plan's search time), wherever they are kept (the
#: two runs measure their own).
WALL_CLOCK = {"plan_time_s"}


def _without_wall_clock(state):
    if isinstance(state, dict):
        return {k: _without_wall_clock(v) for k, v in state.items() if k not in WALL_CLOCK}
    if isinstance(state, list):
        return [_without_wall_clock(v) for v in state]
    return state


def states_at(monkeypatch, at, run):
    """The controller core (with its law if ``"law"`` is asked), the fault supervision and
    the phase machine, as :func:`object_state`, at the start of the tick at sim time ``at``, in
    each run ``run()`` makes (``run`` returns its results)."""
    kept = {"core": [], "faults": [], "machine": []}
    snapshots = []

    def keep(name, base):
        class Kept(base):
            def __init__(self, *args, **kwargs):
                super().__init__(*args, **kwargs)
                kept[name].append(self)
        Kept.__name__ = base.__name__
        monkeypatch.setattr(offline_runner, base.__name__, Kept)
        return Kept

    keep("faults", offline_runner.FaultSupervision)
    keep("machine", offline_runner.PhaseMachine)
    Core = keep("core", offline_runner.ControllerCore)
    on_state = Core.on_state

    def spying(self, stamp, q, qdot):
        if abs(stamp - at) < 5e-7 and len(snapshots) < len(kept["core"]):
            state = {name: object_state(objects[-1]) for name, objects in kept.items()}
            state["law"] = object_state(self.law)
            for part in state.values():
                for key in NOT_HANDED_BACK:
                    part.pop(key, None)
            state["core"]["_last"].pop("compute_time")     # (no compute time: as above)
            snapshots.append(_without_wall_clock(state))
        return on_state(self, stamp, q, qdot)

    monkeypatch.setattr(Core, "on_state", spying)
    results = run()
    assert len(snapshots) == 2
    for name in snapshots[0]:
        a, b = snapshots[0][name], snapshots[1][name]
        differ = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
        assert not differ, (name, differ)
    return results
