"""The optimized swing-up plans, computed once per arm and kept (no rclpy).

:func:`~uam_control.laws.gravity.swingup_trajectory.optimize_swingup` takes 5-10 s on
this machine (more on a slower one): too long to run inside a control loop when a goal
arrives. A plan depends only on the controller's model, the motor and its limit, so
:func:`swingup_plan` keeps each one in memory and on disk (``$UAM_CACHE_DIR``, default
``~/.cache/uam/swingup``), keyed by a hash of everything it depends on, and the
controller computes the plan of its robot when it starts (:func:`prepare`). A plan read
from disk is re-simulated from rest and used only if it still ends at the upright (a
file from another version of the optimizer, or a damaged one, is computed again).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import threading
from dataclasses import asdict
from pathlib import Path

import numpy as np

import uam_control.laws.gravity.swingup_trajectory as _optimizer
import uam_control.laws.gravity.tvlqr as _simulator
from uam_control.laws.gravity.swingup_trajectory import SwingUpTrajectory, optimize_swingup
from uam_control.laws.gravity.tvlqr import simulate
from uam_control.models.rr_model import RRModel

__all__ = ["swingup_plan", "cache_dir", "plan_key", "PLAN_VERSION"]

#: Bumped whenever the optimizer's result for the same arguments changes.
PLAN_VERSION = "1"
#: rad, rad/s: a plan read from disk must still end this close to the upright.
STORED_PLAN_TOLERANCE = 1e-6

_plans: dict[str, SwingUpTrajectory] = {}
_lock = threading.Lock()


def cache_dir() -> Path:
    """Where plans are kept: ``$UAM_CACHE_DIR/swingup`` or ``~/.cache/uam/swingup``
    (the temp directory's when there is no home)."""
    root = os.environ.get("UAM_CACHE_DIR")
    if not root:
        try:
            root = Path.home() / ".cache" / "uam"
        except RuntimeError:
            root = Path(tempfile.gettempdir()) / "uam-cache"
    return Path(root) / "swingup"


def _optimizer_source() -> bytes:
    """The optimizer's and its simulator's code: a changed optimizer is a new key."""
    return b"".join(Path(m.__file__).read_bytes() for m in (_optimizer, _simulator))


def plan_key(model: RRModel, actuated: int, effort_limit: float, l2: float) -> str:
    """A hash of everything the plan depends on (hex, 16 characters): the model, the
    motor, its limit, the link length, and the optimizer's code."""
    fields = {k: v for k, v in asdict(model).items()}
    text = json.dumps([PLAN_VERSION, fields, int(actuated), float(effort_limit), float(l2)],
                      sort_keys=True, default=list)
    return hashlib.sha256(text.encode() + _optimizer_source()).hexdigest()[:16]


def _save(path: Path, plan: SwingUpTrajectory) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"actuated": plan.actuated, "objective": plan.objective, "cost": plan.cost,
            "criteria": plan.criteria, "terminal_error": plan.terminal_error,
            "duration": plan.duration, "elapsed": plan.elapsed}
    # Written next to its place and renamed: a reader never sees half a file.
    with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".npz", delete=False) as f:
        try:
            np.savez(f, t=plan.t, x=plan.x, u=plan.u, coefficients=plan.coefficients,
                     meta=json.dumps(meta))
        except BaseException:
            os.unlink(f.name)
            raise
    os.replace(f.name, path)


def _load(path: Path, model: RRModel) -> SwingUpTrajectory | None:
    try:
        with np.load(path) as data:
            meta = json.loads(str(data["meta"]))
            plan = SwingUpTrajectory(t=data["t"], x=data["x"], u=data["u"],
                                     actuated=int(meta["actuated"]),
                                     objective=meta["objective"],
                                     coefficients=data["coefficients"], cost=meta["cost"],
                                     criteria=meta["criteria"],
                                     terminal_error=meta["terminal_error"],
                                     duration=meta["duration"], elapsed=meta["elapsed"],
                                     history=[{"read_from": str(path)}])
    except Exception:  # noqa: BLE001 - a damaged file of any kind is computed again
        return None
    if len(plan.t) < 2:
        return None
    dt = float(plan.t[1] - plan.t[0])
    end = simulate(model, np.zeros(4), plan.u[:-1], dt, plan.actuated)[-1]
    off = np.array([np.remainder(end[0], 2 * np.pi) - np.pi, np.remainder(
        end[1] + np.pi, 2 * np.pi) - np.pi, end[2], end[3]])
    return plan if float(np.abs(off).max()) <= STORED_PLAN_TOLERANCE else None


def swingup_plan(model: RRModel, actuated: int, effort_limit: float, l2: float,
                 compute: bool = True) -> SwingUpTrajectory | None:
    """The optimized swing-up from hanging at rest: from memory, from disk, or computed
    (and kept); None when it is neither kept nor ``compute``. Thread-safe: a second
    caller waits for the first's computation."""
    key = plan_key(model, actuated, effort_limit, l2)
    with _lock:
        plan = _plans.get(key)
        if plan is not None:
            return plan
        path = cache_dir() / f"{key}.npz"
        try:
            plan = _load(path, model) if path.exists() else None
        except OSError:
            plan = None
        if plan is None and not compute:
            return None
        if plan is None:
            plan = optimize_swingup(model, int(actuated), effort_limit=float(effort_limit),
                                    l2=float(l2))
            try:
                _save(path, plan)
            except OSError:
                pass      # a read-only home: the plan is kept in memory only
        _plans[key] = plan
        return plan
