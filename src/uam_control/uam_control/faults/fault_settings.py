"""``fault_detection.*``: the settings of the fault detector and of its supervision (no rclpy).

Two frozen families share the prefix: :class:`FaultDetectionSettings` (the detector:
thresholds, persistence, onset and kind estimates) and :class:`FaultSupervisionSettings`
(how the supervisor pairs the states with the commands it sees, and groups the
reports). Each field is the parameter's one declaration (type, default, unit, range);
the ROS specs are derived from them (:data:`FAULT_DETECTION_PARAMETERS`).

The detector's thresholds are not tuned per robot or experiment: they follow from what
the supervisor is told about its model (``*_uncertainty``) and its sensors
(``*_noise``), see :mod:`uam_control.faults.residual_bounds`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from uam_common.parameters import ParameterError, ParameterSpec
from uam_common.settings import parameter_specs, per_joint_map, setting, settings_from
from uam_control.estimation.momentum_observer import DEFAULT_GAIN

__all__ = ["FaultDetectionSettings", "FaultSupervisionSettings", "FAULT_DETECTION_PREFIX",
           "FAULT_DETECTION_PARAMETERS", "PER_JOINT", "fault_settings_from"]

FAULT_DETECTION_PREFIX = "fault_detection."

#: Detector fields given as one value for every joint or one per joint (robot order).
PER_JOINT = ("gain", "friction_uncertainty")

_EACH = " (one value, or one per joint)"


@dataclass(frozen=True)
class FaultDetectionSettings:
    """The detector's settings (see :mod:`uam_control.faults.fault_detection`).

    ``gain`` and ``friction_uncertainty`` hold one value (every joint) or one per
    joint; the code reads them by joint name (:meth:`per_joint`).
    """

    gain: tuple = setting("float_list", [DEFAULT_GAIN], "1/s",
                          "momentum residual gain K" + _EACH, min=0.0)
    mass_uncertainty: float = setting("float", 0.1, "",
                                      "relative error each link mass of the model may have "
                                      "(0.1: +-10 %)", min=0.0, max=0.9)
    inertia_uncertainty: float = setting("float", 0.1, "",
                                         "relative error each link inertia of the model may "
                                         "have", min=0.0, max=0.9)
    friction_uncertainty: tuple = setting("float_list", [0.05], "N s/m or N m s/rad",
                                          "viscous friction the model may miss" + _EACH,
                                          min=0.0)
    position_noise: float = setting("float", 1.0e-4, "m or rad",
                                    "std of the measured positions' noise", min=0.0, max=1.0)
    velocity_noise: float = setting("float", 1.0e-4, "m/s or rad/s",
                                    "std of the measured velocities' noise", min=0.0,
                                    max=10.0)
    noise_sigmas: float = setting("float", 6.0, "",
                                  "thresholds hold this many noise stds of the residual",
                                  min=1.0, max=100.0)
    bound_margin: float = setting("float", 1.5, "",
                                  "model-error bound times this (the bound is taken at the "
                                  "predicted and the measured mean acceleration, neither "
                                  "exactly the true one)", min=1.0, max=100.0)
    threshold_floor: float = setting("float", 0.005, "N or N m",
                                     "smallest threshold (integration error is ~1e-5)",
                                     min=1.0e-9, max=1.0e3)
    persistence: int = setting("int", 5, "samples", "consecutive samples above threshold",
                               min=0.0)
    onset_band: float = setting("float", 0.25, "",
                                "noise band for the onset, fraction of threshold", min=0.0)
    onset_search: int = setting("int", 20, "samples",
                                "samples searched back for the onset (change point)", min=0.0)
    classification_window: float = setting("float", 0.02, "s",
                                           "wait after detection before the kind", min=0.0)
    loss_fraction: float = setting("float", 0.2, "",
                                   "delivered fraction below which: torque_loss", min=0.0)
    partial_margin: float = setting("float", 0.1, "",
                                    "delivered fraction above 1 - this: not partial", min=0.0)
    stuck_ratio: float = setting("float", 0.25, "",
                                 "stuck fit must beat the gain fit by this (squared error "
                                 "ratio)", min=0.0)
    inhibit_on_mismatch: bool = setting("bool", False, "",
                                        "stop reporting once a passive joint flags a model "
                                        "mismatch")

    def per_joint(self, name: str, joint_names: Sequence[str]) -> Mapping[str, float]:
        """``{joint name: value}`` of the per-joint field ``name`` (one value: every joint).

        Raises ValueError naming the field when the number of values is neither 1 nor
        ``len(joint_names)``.
        """
        value = getattr(self, name)
        values = np.atleast_1d(np.asarray(value, dtype=float))
        n = len(joint_names)
        if values.ndim != 1 or values.size not in (1, n):
            raise ValueError(f"{name}: expected a number or {n} numbers, got {value!r}")
        if values.size == 1:
            values = np.full(n, values[0])
        return per_joint_map(joint_names, [float(v) for v in values])

    def checked(self, joint_names: Sequence[str]) -> "FaultDetectionSettings":
        """Check every field for a robot with ``joint_names`` (ValueError naming the
        field; also the bounds a ParameterSpec cannot say, e.g. open intervals); self."""
        def joint_values(name):
            return np.array(list(self.per_joint(name, joint_names).values()))

        k = joint_values("gain")
        if not np.all(np.isfinite(k)) or np.any(k <= 0.0):
            raise ValueError(f"gain: must be finite and > 0 (1/s), got {self.gain!r}")
        friction = joint_values("friction_uncertainty")
        if not np.all(np.isfinite(friction)) or np.any(friction < 0.0):
            raise ValueError(f"friction_uncertainty: must be finite and >= 0, got "
                             f"{self.friction_uncertainty!r}")
        for name in ("mass_uncertainty", "inertia_uncertainty"):
            v = getattr(self, name)
            if not _is_number(v) or not 0.0 <= v <= 0.9:
                raise ValueError(f"{name}: must be in [0.0, 0.9], got {v!r}")
        for name in ("position_noise", "velocity_noise"):
            v = getattr(self, name)
            if not _is_number(v) or not math.isfinite(v) or v < 0.0:
                raise ValueError(f"{name}: must be a finite std >= 0, got {v!r}")
        for name, lowest in (("noise_sigmas", 1.0), ("bound_margin", 1.0),
                             ("threshold_floor", 0.0)):
            v = getattr(self, name)
            if not _is_number(v) or not math.isfinite(v) or v < lowest or v <= 0.0:
                raise ValueError(f"{name}: must be finite and >= {lowest} (and > 0), "
                                 f"got {v!r}")
        _check_int("persistence", self.persistence, 1)
        for name in ("onset_band", "loss_fraction", "partial_margin", "stuck_ratio"):
            v = getattr(self, name)
            if not _is_number(v) or not 0.0 < v < 1.0:
                raise ValueError(f"{name}: must be in (0.0, 1.0), got {v!r}")
        w = self.classification_window
        if not _is_number(w) or not math.isfinite(w) or w < 0.0:
            raise ValueError(f"classification_window: must be a finite time >= 0 s, got {w!r}")
        _check_int("onset_search", self.onset_search, 0)
        return self


@dataclass(frozen=True)
class FaultSupervisionSettings:
    """How the supervisor feeds the detector (see
    :mod:`uam_control.faults.fault_supervision`); the defaults are for realtime runs."""

    enabled: bool = setting("bool", True, "", "run the generalized-momentum fault detector")
    grouping_window: float = setting("float", 0.02, "s",
                                     "faults isolated within this of the first are handled "
                                     "together", min=0.0, max=1.0)
    stall_guard: float = setting("float", 0.04, "s",
                                 "a gap between two /effort_command arrivals longer than this "
                                 "(steady clock; keep it below the simulator's "
                                 "command_timeout) means the simulator may have braked: that "
                                 "stretch is not judged", min=0.001, max=600.0)
    max_command_gap: float = setting("float", 0.01, "s",
                                     "realtime: a missing command may be stood in for by one "
                                     "at most this older", min=0.0, max=1.0)
    exact_in_lockstep: bool = setting("bool", True, "",
                                      "when the simulator reports mode lockstep on "
                                      "/diagnostics, pair states and commands exactly "
                                      "(command_lag 0, pairing_margin 0, by stamp) whatever "
                                      "those say, and count as a controller stall only gaps "
                                      "of 1 s (the simulator waits for each command); they "
                                      "apply in realtime")
    lockstep_delay_cover: int = setting("int", 1, "state periods",
                                        "lockstep (exact pairing): thresholds grow by the "
                                        "spread of the last 1 + N commands, so that a plant "
                                        "that applies a command up to N periods late (a "
                                        "transport delay) is not taken for a fault; 0: none",
                                        min=0, max=10)
    command_lag: int = setting("int", 1, "state periods",
                               "the command held over [t_k-1, t_k] answers state k-1-lag: 1 "
                               "in realtime (a command lands during the period after its "
                               "state), 0 in lockstep", min=0, max=10)
    pair_by_arrival: bool = setting("bool", True, "",
                                    "realtime: take as held the command that reached the "
                                    "supervisor last before the state did (DDS receive "
                                    "times), replaying the simulator's staleness rule and "
                                    "watchdog; false: by stamp, any of the last "
                                    "pairing_window commands")
    sim_max_command_age: float = setting("float", 0.02, "s",
                                         "pair_by_arrival: the simulator's max_command_age "
                                         "(older commands are not held)", min=0.0, max=10.0)
    sim_command_timeout: float = setting("float", 0.05, "s",
                                         "pair_by_arrival: the simulator's command_timeout "
                                         "(after it, it brakes)", min=0.001, max=10.0)
    pairing_window: int = setting("int", 20, "commands",
                                  "realtime, pair_by_arrival false: any of the last N "
                                  "commands may be the one the simulator held (a command "
                                  "lands 1-5 periods late, 10-20 at the p99 of a loaded "
                                  "2-core machine)", min=2, max=1000)
    pairing_margin: float = setting("float", 1.5, "",
                                    "thresholds grow by this times the (filtered) step change "
                                    "of the command, for commands whose timing is known to a "
                                    "step (realtime); 0 in lockstep", min=0.0, max=100.0)


#: The ``fault_detection.*`` declarations: the supervision's, then the detector's.
FAULT_DETECTION_PARAMETERS: tuple[ParameterSpec, ...] = (
    parameter_specs(FaultSupervisionSettings, FAULT_DETECTION_PREFIX)
    + parameter_specs(FaultDetectionSettings, FAULT_DETECTION_PREFIX))


def fault_settings_from(values: Mapping[str, Any], validate: bool = True
                        ) -> tuple[FaultDetectionSettings, FaultSupervisionSettings]:
    """Both families from flat parameters (names outside ``fault_detection.`` ignored).

    Raises
    ------
    ParameterError
        Naming an unknown ``fault_detection.*`` parameter, or (``validate``) a value
        its declaration refuses.
    """
    known = {spec.name for spec in FAULT_DETECTION_PARAMETERS}
    for name in values:
        if name.startswith(FAULT_DETECTION_PREFIX) and name not in known:
            raise ParameterError(name, f"unknown parameter; known: {sorted(known)}")
    return (settings_from(FaultDetectionSettings, values, FAULT_DETECTION_PREFIX, validate),
            settings_from(FaultSupervisionSettings, values, FAULT_DETECTION_PREFIX, validate))


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_int(name: str, value, lowest: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < lowest:
        raise ValueError(f"{name}: must be an integer >= {lowest}, got {value!r}")
