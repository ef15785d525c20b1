"""Helpers the tests share: integration under a held input, angle errors, the CP4 point,
a steering law built from keyword arguments, and a model calibration's state as text.

The plant, angle and CP4 helpers are the tests' own, independent of the code under
test: a plant integrated here by RK4 is the truth a law is judged against.
"""

from __future__ import annotations

import math

import numpy as np

from uam_control.laws.steering.iterative_steering import IterativeSteering
from uam_control.laws.steering.settings import SteeringSettings
from uam_control.laws.steering.tuning import SteeringTuning

#: The paper's (XY)_a(RR)_u constants (Sect. VI-A): l3 = k3 = 1 m, k4 = 2/3 m.
XYRR_L3, XYRR_K4 = 1.0, 2.0 / 3.0


def rk4_held(derivative, x, dt: float, substeps: int = 1) -> np.ndarray:
    """Advance ``x`` by ``dt`` s with classic RK4 in ``substeps`` equal steps.

    ``derivative(x) -> xdot`` closes over the input, which is therefore held over
    ``dt`` (a zero-order hold, as a sampled controller applies it).
    """
    x = np.asarray(x, dtype=float)
    h = dt / substeps
    for _ in range(substeps):
        k1 = derivative(x)
        k2 = derivative(x + 0.5 * h * k1)
        k3 = derivative(x + 0.5 * h * k2)
        k4 = derivative(x + h * k3)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def angle_error(a: float, b: float) -> float:
    """``a - b`` (rad) wrapped to [-pi, pi]."""
    return math.remainder(a - b, 2.0 * math.pi)


def xyrr_joint_error(q, goal) -> float:
    """Largest ``|q - goal|`` of an XYRR configuration (m for x, y; rad, wrapped, for q3, q4)."""
    d = np.asarray(q, dtype=float) - np.asarray(goal, dtype=float)
    d[2:] = [angle_error(v, 0.0) for v in d[2:]]
    return float(np.abs(d).max())


def cp4(q) -> np.ndarray:
    """Eq. (12): the centre of percussion of link 4 (m) from joint coordinates, q4 relative."""
    th3, th4 = q[2], q[2] + q[3]
    return np.array([q[0] + XYRR_L3 * math.cos(th3) + XYRR_K4 * math.cos(th4),
                     q[1] + XYRR_L3 * math.sin(th3) + XYRR_K4 * math.sin(th4)])


def steering(model, goal, effort_limit=100.0, q1_limits=None, adapt_k2=False, **kw):
    """IterativeSteering with the paper's fixed k2 unless ``adapt_k2``; ``kw`` are fields
    of SteeringSettings or SteeringTuning."""
    settings = {k: kw.pop(k) for k in list(kw) if k in SteeringSettings.__dataclass_fields__}
    return IterativeSteering(model, goal, SteeringSettings(adapt_k2=adapt_k2, **settings),
                             effort_limit=effort_limit, control_period=1e-3,
                             q1_limits=q1_limits, tuning=SteeringTuning(**kw))


def calibration_state(cal) -> str:
    """Everything a ModelCalibration has gathered (its open window, the rows not yet
    counted, the sums), as text: arrays to the bit, by the repr of their lists."""
    def plain(x):
        if isinstance(x, np.ndarray):
            return x.tolist()
        if isinstance(x, dict):
            return {k: plain(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [plain(v) for v in x]
        return x
    return repr(plain([cal._window, cal._normal, cal._rhs, cal._yy, cal._rows,
                       list(cal._recent)]))

