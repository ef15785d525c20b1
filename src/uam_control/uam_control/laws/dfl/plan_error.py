"""Refusal of a DFL plan, and the argument checks that raise it (no rclpy)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PlanError", "as_vector", "as_duration", "as_magnitudes"]


class PlanError(ValueError):
    """A plan was refused.

    Attributes
    ----------
    parameter : str
        The argument or condition at fault (``"duration"``, ``"xi_start"``,
        ``"qdot_start"``, ``"regularity.xi1"``, ``"regularity.psi"``,
        ``"regularity.c34"``, ``"effort_limit"``, ``"position_limit"``,
        ``"xi_search"``, ...).
    time : float or None
        Plan time (s) where the condition fails, when it is a condition along the path.
    reasons : dict
        After a search that accepted nothing: condition -> (count, first message).
    """

    def __init__(self, parameter: str, message: str, time: float | None = None,
                 reasons: dict | None = None):
        where = f" at t = {time:.6g} s" if time is not None else ""
        super().__init__(f"{parameter}: {message}{where}")
        self.parameter = parameter
        self.time = time
        self.reasons = {} if reasons is None else reasons


def as_vector(name: str, value, n: int) -> np.ndarray:
    """``value`` as a finite float array of shape (n,), or PlanError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise PlanError(name, f"must be {n} numbers, got {value!r}") from None
    if arr.size != n:
        raise PlanError(name, f"must have length {n}, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise PlanError(name, f"must be finite, got {arr.tolist()}")
    return arr


def as_duration(duration) -> float:
    """T (s), finite and > 0, or PlanError naming ``duration``."""
    try:
        T = float(duration)
    except (TypeError, ValueError):
        raise PlanError("duration", f"must be a number, got {duration!r}") from None
    if not math.isfinite(T) or T <= 0.0:
        raise PlanError("duration", f"must be finite and > 0, got {duration!r}")
    return T


def as_magnitudes(xi1_values) -> list:
    """Candidate |xi1| of a search (m/s^2), positive floats, or PlanError naming them."""
    vals = [float(v) for v in xi1_values]
    if not vals or any(not math.isfinite(v) or v <= 0.0 for v in vals):
        raise PlanError("xi1_values", f"must be positive numbers, got {xi1_values!r}")
    return vals
