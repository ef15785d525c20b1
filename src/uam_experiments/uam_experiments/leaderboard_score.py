"""The RealAI Gym leaderboard's criteria and Real AI Score of a swing-up (issue 16), no rclpy.

The simulation leaderboard of dfki-ric-underactuated-lab scores a 10 s swing-up of the
Pendubot or the Acrobot, sampled every 2 ms, from the samples ``T`` (s), ``X = (q1, q2,
q1', q2')`` (q = 0 hanging, q2 relative) and the applied torques ``U`` (N m, both joints,
0 on the passive one). Written here from the leaderboard's definitions:

* success: the end effector, at height ``y = -l1 cos q1 - l2 cos(q1 + q2)`` above the
  mount, is strictly above ``0.9 (l1 + l2)`` on the last unbroken run of samples that
  ends at the second-to-last sample (the last one is not looked at); the swing-up time
  is the time of that run's first sample. Never up there: the time is ``T[-1]``, a
  failure, and the score is 0;
* energy ``sum_j sum_k |dq_j,k tau_j,k|`` (the torque held over each step, the last
  sample's torque unused), integrated torque ``sum_j sum_k |tau_j,k| dt_k``, torque cost
  ``sum_k u_k^T u_k dt_k``, torque smoothness ``sum_j std(diff(tau_j))``, velocity cost
  ``sum_k qdot_k^T qdot_k dt_k``, peak torque ``max |tau|``; all over the whole run;
* score v1 (the archived tables the issue quotes): ``success (1 - sum_i w_i c_i / n_i)``
  with ``V1_WEIGHTS``, ``V1_NORMALIZE``; v2 (the current tables): ``success (1 - (1/5)
  sum_i tanh(pi c_i / n_i))`` over the five criteria of ``V2_NORMALIZE``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["swingup_time", "criteria", "score", "V1_WEIGHTS", "V1_NORMALIZE",
           "V2_NORMALIZE", "HEIGHT_FRACTION", "HORIZON", "PUBLISHED_BEST", "run_samples",
           "leaderboard_summary"]

#: The end effector must be above this fraction of the reach l1 + l2.
HEIGHT_FRACTION = 0.9
V1_WEIGHTS = {"swingup_time": 0.2, "max_tau": 0.1, "energy": 0.1, "integ_tau": 0.1,
              "tau_cost": 0.1, "tau_smoothness": 0.2, "velocity_cost": 0.2}
V1_NORMALIZE = {"swingup_time": 10.0, "max_tau": 6.0, "energy": 100.0, "integ_tau": 60.0,
                "tau_cost": 360.0, "tau_smoothness": 12.0, "velocity_cost": 1000.0}
V2_NORMALIZE = {"swingup_time": 20.0, "energy": 60.0, "tau_cost": 20.0,
                "tau_smoothness": 0.1, "velocity_cost": 400.0}


def end_effector_height(X, l1: float, l2: float) -> np.ndarray:
    """Height of the tip above the mount (m), shape (N,), for samples ``X`` (N, >=2)."""
    X = np.asarray(X, dtype=float)
    return -l1 * np.cos(X[:, 0]) - l2 * np.cos(X[:, 0] + X[:, 1])


def swingup_time(T, X, l1: float, l2: float) -> tuple[float, bool]:
    """``(time, success)``: the start (s) of the last run above the height, as the module
    docstring says, and whether there is one."""
    T = np.asarray(T, dtype=float)
    up = end_effector_height(X, l1, l2) > HEIGHT_FRACTION * (l1 + l2)
    index = len(T) - 1
    for i in range(len(T) - 2, 0, -1):
        if not up[i]:
            break
        index = i
    time = float(T[index])
    return time, time < float(T[-1])


def criteria(T, X, U, l1: float, l2: float) -> dict:
    """Every criterion of the module docstring (SI units), and ``success``."""
    T = np.asarray(T, dtype=float)
    X = np.asarray(X, dtype=float)
    U = np.asarray(U, dtype=float)
    dt = np.diff(T)
    time, success = swingup_time(T, X, l1, l2)
    held = U[:-1]
    return {
        "success": bool(success),
        "swingup_time": time,
        "max_tau": float(np.max(np.abs(U))),
        "energy": float(np.sum(np.abs(np.diff(X[:, :2], axis=0) * held))),
        "integ_tau": float(np.sum(np.abs(held) * dt[:, None])),
        "tau_cost": float(np.sum(np.sum(held * held, axis=1) * dt)),
        "tau_smoothness": float(sum(np.std(np.diff(U[:, j])) for j in range(U.shape[1]))),
        "velocity_cost": float(np.sum(np.sum(X[:-1, 2:] ** 2, axis=1) * dt)),
    }


def score(values: dict, version: str = "v1") -> float:
    """The Real AI Score of ``criteria(...)``: 0 for a failed swing-up."""
    if not values["success"]:
        return 0.0
    if version == "v1":
        return 1.0 - sum(w * values[k] / V1_NORMALIZE[k] for k, w in V1_WEIGHTS.items())
    if version == "v2":
        return 1.0 - sum(math.tanh(math.pi * values[k] / n)
                         for k, n in V2_NORMALIZE.items()) / len(V2_NORMALIZE)
    raise ValueError(f"version: 'v1' or 'v2', got {version!r}")


#: s: the leaderboard's run.
HORIZON = 10.0

#: The best published simulation scores (version -> (score, entry)). v2: the current
#: tables on the model the robot files carry (design_C.1/model_1.0); History SAC's
#: entries are in the repository's per-controller scores.csv, not yet in the tables.
#: v1: the archived tables the issue quotes, on older models (pendubot design_A.0,
#: acrobot design_C.0), so a v1 comparison is across models.
PUBLISHED_BEST = {
    "pendubot": {"v2": (0.6823779743749803, "History SAC"), "v1": (0.891, "MC-PILCO + LQR")},
    "acrobot": {"v2": (0.6552699844147534, "History SAC"), "v1": (0.869, "MC-PILCO + LQR")},
}


def run_samples(t, position, velocity, applied, start: float = 0.0,
                horizon: float = HORIZON):
    """``(T, X, U)`` of a recorded run as the leaderboard samples it.

    Parameters
    ----------
    t : array, shape (N,)
        State times, s (one per control step).
    position, velocity : arrays, shape (N, 2)
    applied : array, shape (N, 2)
        The effort a state reports as applied: the one held over the step *before* it
        (the simulator publishes a state before its command arrives), so the leaderboard's
        ``U[k]``, held over ``[T[k], T[k+1]]``, is ``applied[k + 1]``.
    start, horizon : float
        The scored window ``[start, start + horizon]``, s (from the goal's start).

    Returns
    -------
    T (M,), X (M, 4), U (M, 2), with ``T`` from 0; the last sample's torque (unused by
    every criterion but the peak) is the one after it, when recorded, else repeated.
    """
    t = np.asarray(t, dtype=float)
    keep = np.flatnonzero((t >= start - 1e-9) & (t <= start + horizon + 1e-9))
    if keep.size < 2:
        raise ValueError(f"t: fewer than 2 states in [{start}, {start + horizon}] s")
    X = np.column_stack([np.asarray(position, dtype=float)[keep],
                         np.asarray(velocity, dtype=float)[keep]])
    applied = np.asarray(applied, dtype=float)
    after = np.minimum(keep + 1, len(t) - 1)
    return t[keep] - t[keep[0]], X, applied[after]


def leaderboard_summary(robot_name: str, T, X, U, l1: float, l2: float) -> dict:
    """Criteria, both scores and the published bests (``summary.json["leaderboard"]``)."""
    values = criteria(T, X, U, l1, l2)
    best = PUBLISHED_BEST.get(robot_name, {})
    return {"criteria": values, "score_v1": score(values, "v1"),
            "score_v2": score(values, "v2"),
            "published_best": {v: {"score": s, "entry": e} for v, (s, e) in best.items()},
            "horizon_s": float(T[-1] - T[0]), "samples": int(len(T))}
