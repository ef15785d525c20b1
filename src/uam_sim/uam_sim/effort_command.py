"""Validation of an incoming effort command for ``sim_node`` (pure, no rclpy).

``/effort_command`` is a ``sensor_msgs/msg/JointState`` carrying ``name``,
``effort`` and ``header.stamp``. :func:`validate_effort_command` turns one
into the full effort vector the engine holds, or rejects it with a
:class:`CommandRejected` whose ``reason`` is one of :data:`REASONS` (the sim
node counts rejections per reason in ``/diagnostics``).

Policy (what a command may contain)
-----------------------------------
* It names only actuated joints, each at most once, in any order; ``effort``
  has one entry per name. ``position`` and ``velocity`` are ignored.
* Actuated joints it does not name get effort 0 for this command (never the
  previous value: a controller that stops mentioning a joint releases it).
* Efforts are not range-checked here: the engine saturates them at
  ``±effort_limit``, as a drive would. They must be finite.
* The stamp is in the receiver's clock (sim time under ``use_sim_time``). A
  command is ``stale`` if ``now - stamp > max_age`` and from the ``future``
  if ``stamp > now + max_age``; an unstamped (zero) stamp is therefore stale
  once ``now > max_age``.

Checks run in the order of :data:`REASONS`; the first failure is reported.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from uam_common.robot_spec import RobotSpec

#: Rejection reason codes, in the order they are checked.
REASONS = ("empty", "length_mismatch", "unknown_joint", "passive_joint", "duplicate_joint",
           "not_finite", "stale", "future")


class CommandRejected(ValueError):
    """An effort command was rejected.

    Attributes
    ----------
    reason : str
        One of :data:`REASONS`.
    message : str
        Human-readable, naming the message field (``name[i]``, ``effort[i]``,
        ``header.stamp``) and the joint when there is one.
    field : str
        The offending field, e.g. ``"name[1]"``.
    joint : str or None
        The joint concerned, if any.
    """

    def __init__(self, reason_code: str, message: str, field: str = "",
                 joint: str | None = None):
        if reason_code not in REASONS:
            raise ValueError(f"unknown reason code {reason_code!r}")
        super().__init__(f"{reason_code}: {message}")
        self.reason = reason_code
        self.message = message
        self.field = field
        self.joint = joint


def validate_effort_command(spec: RobotSpec, names: Sequence[str], efforts: Sequence[float],
                            stamp: float, now: float, max_age: float) -> np.ndarray:
    """Check one effort command and expand it to all joints.

    Parameters
    ----------
    spec : RobotSpec
        The simulated robot (its current actuated set: after a simulated
        fault the robot keeps its actuators, so the set does not change).
    names : sequence of str
        ``JointState.name``.
    efforts : sequence of float
        ``JointState.effort``, N or N m, one per name.
    stamp : float
        ``header.stamp`` in s.
    now : float
        The receiver's current time in s (same clock as ``stamp``).
    max_age : float
        Largest accepted ``|now - stamp|`` in s, > 0.

    Returns
    -------
    ndarray, shape (n,)
        Efforts in ``spec.joint_names`` order; 0 on passive and unnamed joints.

    Raises
    ------
    CommandRejected
        With the first failing reason of :data:`REASONS`.
    ValueError
        If ``now`` or ``max_age`` are not valid (a bug in the caller, not in
        the command).
    """
    if not (math.isfinite(now) and math.isfinite(max_age) and max_age > 0.0):
        raise ValueError(f"now/max_age: need finite now and max_age > 0, got {now!r}, "
                         f"{max_age!r}")
    names = list(names)
    efforts = list(efforts)
    if not names and not efforts:
        raise CommandRejected("empty", "name and effort are empty: the command names no joint",
                              field="name")
    if len(names) != len(efforts):
        raise CommandRejected("length_mismatch",
                              f"name has {len(names)} entries but effort has {len(efforts)}",
                              field="effort")
    out = np.zeros(spec.n)
    seen: dict[str, int] = {}
    for k, name in enumerate(names):
        field = f"name[{k}]"
        if not isinstance(name, str) or name not in spec.joint_names:
            raise CommandRejected(
                "unknown_joint", f"{field}: unknown joint {name!r}; actuated joints are "
                f"{[spec.joint_names[i] for i in spec.actuated_indices]}", field=field,
                joint=name if isinstance(name, str) else None)
        i = spec.joint_names.index(name)
        if not spec.actuated[i]:
            raise CommandRejected(
                "passive_joint", f"{field}: joint '{name}' is passive and cannot take an effort",
                field=field, joint=name)
        if name in seen:
            raise CommandRejected(
                "duplicate_joint", f"{field}: joint '{name}' already given as "
                f"name[{seen[name]}]", field=field, joint=name)
        seen[name] = k
    for k, (name, value) in enumerate(zip(names, efforts)):
        try:
            value = float(value)
        except (TypeError, ValueError):
            value = math.nan
        if not math.isfinite(value):
            raise CommandRejected(
                "not_finite", f"effort[{k}] (joint '{name}'): must be finite, got "
                f"{efforts[k]!r}", field=f"effort[{k}]", joint=name)
        out[spec.joint_names.index(name)] = value
    try:
        stamp = float(stamp)
    except (TypeError, ValueError):
        stamp = math.nan
    if not math.isfinite(stamp):
        raise CommandRejected("not_finite", f"header.stamp: must be finite, got {stamp!r}",
                              field="header.stamp")
    if now - stamp > max_age:
        raise CommandRejected(
            "stale", f"header.stamp: {stamp:.6f} s is {now - stamp:.6f} s old "
            f"(max_age {max_age} s, now {now:.6f} s)", field="header.stamp")
    if stamp > now + max_age:
        raise CommandRejected(
            "future", f"header.stamp: {stamp:.6f} s is {stamp - now:.6f} s in the future "
            f"(max_age {max_age} s, now {now:.6f} s)", field="header.stamp")
    return out
