"""Actuator fault models (pure functions, no rclpy, no MuJoCo).

A fault changes what an actuator applies, not what the controller commands.
Three kinds, see :data:`FAULT_KINDS`:

``torque_loss``
    The actuator applies 0: the joint becomes passive.
``partial``
    It applies ``fraction * commanded`` with ``fraction`` in [0, 1) (a gain
    loss; ``fraction = 0`` is the same as ``torque_loss``).
``stuck``
    It keeps applying the effort it was applying when the fault struck,
    whatever is commanded afterwards.

Time is discrete: the simulator evaluates :func:`apply_faults` at the start
of every physics step ``t_k`` and holds the result over ``[t_k, t_k + dt)``.
A fault with onset ``t_on`` is active from the first step whose
``t_k >= t_on`` (up to a rounding tolerance ``tol``); ``onset=None`` means
active at every step evaluated. "The effort it was applying" for ``stuck`` is
the ``previous`` vector passed in, the effort held over the step before
onset, so the function needs no hidden state: once stuck, an actuator applies
``previous[j]``, which is its own stuck value at every later step.

Effort vectors are ndarray of shape (n,), in the robot's joint order, in N
(slide joints) or N m (hinges).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

#: The fault kinds, as named in ``uam_msgs/srv/InjectFault``.
FAULT_KINDS = ("torque_loss", "partial", "stuck")


@dataclass(frozen=True)
class ActuatorFault:
    """One actuator fault.

    Attributes
    ----------
    joint : int
        Index of the joint in the robot's joint order.
    kind : str
        One of :data:`FAULT_KINDS`.
    fraction : float
        For ``partial``: the share of the command still applied, in [0, 1).
        Ignored by the other kinds.
    onset : float or None
        Simulation time (s) from which the fault is active; ``None`` = from
        the first evaluation on.
    joint_name : str
        The joint's name, for messages and logs ("" if unknown).
    """

    joint: int
    kind: str
    fraction: float = 0.0
    onset: float | None = None
    joint_name: str = ""

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"kind: must be one of {list(FAULT_KINDS)}, got {self.kind!r}")
        if not 0.0 <= self.fraction < 1.0:  # also False for NaN
            raise ValueError(f"fraction: must be in [0, 1), got {self.fraction!r}")
        if self.onset is not None and not np.isfinite(self.onset):
            raise ValueError(f"onset: must be finite or None, got {self.onset!r}")

    def active(self, time: float, tol: float = 0.0) -> bool:
        """Whether the fault acts at the step starting at ``time`` (s)."""
        return self.onset is None or time >= self.onset - tol


def apply_faults(faults: Sequence[ActuatorFault], commanded: np.ndarray, time: float,
                 previous: np.ndarray, out: np.ndarray | None = None,
                 tol: float = 0.0) -> np.ndarray:
    """Efforts the actuators apply over the step starting at ``time``.

    Parameters
    ----------
    faults : sequence of ActuatorFault
        At most one per joint (applied in order otherwise).
    commanded : ndarray, shape (n,)
        What the actuators are told to apply (already clipped to the limits;
        0 on passive joints), N or N m.
    time : float
        Start time of the step, s.
    previous : ndarray, shape (n,)
        The efforts applied over the previous step (what a ``stuck``
        actuator freezes at). Must not be the same array as ``out``.
    out : ndarray, shape (n,), optional
        Where to write the result (may be ``commanded`` itself); a new array
        otherwise.
    tol : float
        Onset tolerance in s: a step starting within ``tol`` before the onset
        counts as at the onset (absorbs rounding of ``k * dt``).

    Returns
    -------
    ndarray, shape (n,)
        The applied efforts, N or N m.
    """
    if out is None:
        out = np.array(commanded, dtype=float)
    elif out is not commanded:
        out[:] = commanded
    for fault in faults:
        if not fault.active(time, tol):
            continue
        j = fault.joint
        if fault.kind == "torque_loss":
            out[j] = 0.0
        elif fault.kind == "partial":
            out[j] *= fault.fraction
        else:  # stuck
            out[j] = previous[j]
    return out


def pending(faults: Sequence[ActuatorFault], time: float, tol: float = 0.0) -> bool:
    """Whether some fault has not struck yet at the step starting at ``time``."""
    return any(not f.active(time, tol) for f in faults)
