"""Parameters of ``sim_node``, declared once (type, default, unit, range)."""

from __future__ import annotations

from typing import Any

from uam_common.parameters import ParameterError, ParameterSpec
from uam_common.realtime_priority import REALTIME_BUDGET_PARAMETER, REALTIME_PRIORITY_PARAMETER
from uam_common.realtime_rate import RATE_MONITOR_PARAMETERS
from uam_common.robot_spec import RobotSpec

SIM_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("robot", "str", "pr", "",
                  "robot name in config/robots (pr, pr_full, xyrr, xyrr_full, pendubot, "
                  "acrobot, rr_full) or a path"),
    ParameterSpec("physics_dt", "float", 0.001, "s", "MuJoCo integration step",
                  min=1e-6, max=0.01),
    ParameterSpec("publish_rate", "float", 1000.0, "Hz",
                  "rate of /joint_states and /clock; a whole number of physics steps per period",
                  min=1.0, max=10000.0),
    ParameterSpec("mode", "str", "realtime", "",
                  "realtime: paced to the wall clock; lockstep: step k waits for command k",
                  choices=("realtime", "lockstep")),
    ParameterSpec("initial_position", "float_list", [], "m or rad",
                  "initial joint positions, robot order (empty: zeros)"),
    ParameterSpec("initial_velocity", "float_list", [], "m/s or rad/s",
                  "initial joint velocities, robot order (empty: zeros)"),
    ParameterSpec("friction", "float_list", [], "N s/m or N m s/rad",
                  "viscous friction per joint (empty: the robot file's)", min=0.0),
    ParameterSpec("effort_limits", "float_list", [], "N or N m",
                  "actuator effort bounds per joint, 0 on passive (empty: the robot file's)",
                  min=0.0),
    ParameterSpec("command_timeout", "float", 0.05, "s",
                  "realtime: steady-clock time without a valid command before the watchdog "
                  "brakes", min=0.001, max=10.0),
    ParameterSpec("lockstep_command_timeout", "float", 2.0, "s",
                  "lockstep: the same (sim time stands still while the simulator waits, so "
                  "a slow controller on a loaded machine costs no motion; only a silent one "
                  "is braked)", min=0.001, max=600.0),
    ParameterSpec("max_command_age", "float", 0.02, "s",
                  "a command stamped more than this before (or after) the sim time is stale",
                  min=1e-6, max=10.0),
    ParameterSpec("brake_damping", "float", 20.0, "N s/m or N m s/rad",
                  "watchdog safe state: tau = -damping * qdot on actuated joints, clipped",
                  min=0.0, max=1e6),
    ParameterSpec("publish_clock", "bool", True, "", "publish /clock (sim time)"),
    ParameterSpec("clock_decimation", "int", 1, "",
                  "publish /clock with every N-th state (nodes time their work on the steady "
                  "clock and the state stamps, so /clock may be coarser)", min=1, max=100000),
    ParameterSpec("position_noise", "float", 0.0, "m or rad",
                  "std of Gaussian noise added to published positions", min=0.0, max=1.0),
    ParameterSpec("velocity_noise", "float", 0.0, "m/s or rad/s",
                  "std of Gaussian noise added to published velocities", min=0.0, max=10.0),
    ParameterSpec("noise_seed", "int", 0, "", "seed of the sensor-noise generator", min=0),
    ParameterSpec("diagnostics_period", "float", 1.0, "s", "period of /diagnostics",
                  min=0.05, max=60.0),
    ParameterSpec("lockstep_resend_period", "float", 0.1, "s",
                  "lockstep: while waiting, re-publish the current state this often (steady)",
                  min=0.001, max=10.0),
    ParameterSpec("lockstep_supervisor_lag", "float", 0.01, "s",
                  "lockstep: a step waits while the supervisor's reported progress "
                  "(/supervisor/progress) is more than this behind, so that its decisions "
                  "land within this much sim time whatever the machine load", min=0.0),
    ParameterSpec("lockstep_supervisor_timeout", "float", 1.0, "s",
                  "lockstep: stop waiting for a supervisor silent this long (steady clock)",
                  min=0.01, max=600.0),
    REALTIME_PRIORITY_PARAMETER,
    REALTIME_BUDGET_PARAMETER,
    *RATE_MONITOR_PARAMETERS,
    ParameterSpec("latency_log", "str", "", "",
                  "on shutdown, write the state-to-command latencies (s, one per accepted "
                  "command) to this .npy file (benchmarks)"),
    ParameterSpec("viewer", "bool", False, "", "open the MuJoCo viewer (needs a display)"),
)


def steps_per_publish(physics_dt: float, publish_rate: float) -> int:
    """Physics steps per published state; raises if the rate is not a whole multiple."""
    ratio = 1.0 / (publish_rate * physics_dt)
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-6 * ratio:
        raise ParameterError("publish_rate",
                             f"1/(publish_rate*physics_dt) = {ratio:g} must be a whole number >= 1")
    return steps


def per_joint(values: dict[str, Any], name: str, robot: RobotSpec):
    """A per-joint list parameter, or None when empty; raises naming it on a wrong length."""
    value = values[name]
    if not value:
        return None
    if len(value) != robot.n:
        raise ParameterError(name, f"expected {robot.n} values (one per joint "
                                   f"{list(robot.joint_names)}), got {len(value)}")
    return value
