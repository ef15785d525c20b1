"""Parameters of ``supervisor_node``, declared once (type, default, unit, range)."""

from __future__ import annotations

from uam_control.faults.fault_detection import FAULT_DETECTION_PARAMETERS
from uam_control.faults.state_jump import STATE_JUMP_DEFAULTS
from uam_common.parameters import ParameterSpec
from uam_common.settings import parameter_specs
from uam_control.laws.dfl.settings import DflSettings
from uam_control.models.model_settings import ModelSettings


PER_JOINT = ("fault_detection.gain", "fault_detection.threshold_base",
             "fault_detection.threshold_relative")


def _fault_detection_specs() -> tuple[ParameterSpec, ...]:
    specs = []
    for name, default, unit, description in FAULT_DETECTION_PARAMETERS:
        if name in PER_JOINT:
            # One value for every joint, or one per joint (robot order).
            specs.append(ParameterSpec(name, "float_list", [float(default)], unit,
                                       description + " (one value, or one per joint)",
                                       min=0.0))
            continue
        if isinstance(default, bool):
            kind = "bool"
        elif isinstance(default, int):
            kind = "int"
        else:
            kind = "float"
        specs.append(ParameterSpec(name, kind, default, unit, description,
                                   min=None if kind == "bool" else 0.0))
    return tuple(specs)


SUPERVISOR_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("robot", "str", "pr", "", "robot name in config/robots or a path"),
    ParameterSpec("state_timeout", "float", 0.5, "s",
                  "steady-clock time without /joint_states before the robot is declared lost "
                  "(a lockstep simulator re-publishes while it waits, every 0.1 s)",
                  min=0.001, max=60.0),
    ParameterSpec("controller_timeout", "float", 0.1, "s",
                  "sim time the joint states may advance without an /effort_command before the "
                  "controller is declared lost (in lockstep, time only advances without "
                  "commands once the simulator's watchdog free-runs)", min=0.001, max=60.0),
    ParameterSpec("controller_steady_timeout", "float", 5.0, "s",
                  "steady-clock time without /controller/status before the controller is "
                  "declared lost (a frozen lockstep loop)", min=0.01, max=600.0),
    ParameterSpec("state_publish_rate", "float", 50.0, "Hz", "rate of /supervisor/state",
                  min=0.1, max=1000.0),
    ParameterSpec("progress_period", "float", 0.005, "s",
                  "sim-time period of /supervisor/progress (std_msgs/Header: the sim time "
                  "processed), which a lockstep simulator waits on", min=0.0005, max=10.0),
    ParameterSpec("stream_intake", "str", "executor", "",
                  "/joint_states and /effort_command: executor = one rclpy callback per "
                  "message; poll = a timer takes everything that arrived every "
                  "stream_poll_period, in DDS reception order (at 1 kHz a fraction of the "
                  "executor's wake-ups and CPU; decisions up to one period later)",
                  choices=("executor", "poll")),
    ParameterSpec("stream_poll_period", "float", 0.002, "s",
                  "stream_intake=poll: steady time between two takes", min=0.0002, max=0.05),
    ParameterSpec("goal.position_tolerance", "float", 1e-3, "m or rad",
                  "default per-joint position tolerance of a goal", min=0.0,
                  exclusive_min=True),
    ParameterSpec("goal.velocity_tolerance", "float", 1e-3, "m/s or rad/s",
                  "default per-joint velocity tolerance of a goal", min=0.0,
                  exclusive_min=True),
    ParameterSpec("goal.timeout", "float", 300.0, "s", "default /regulate timeout (sim time)",
                  min=0.0, exclusive_min=True),
    ParameterSpec("goal.timeout_margin", "float", 20.0, "s",
                  "default /track timeout = duration + this", min=0.0),
    ParameterSpec("goal.settle_time", "float", 0.2, "s",
                  "errors must stay within tolerance this long before success", min=0.0),
    ParameterSpec("goal.long_settle_time", "float", 5.0, "s",
                  "within tolerance this long counts as success even if the law does not "
                  "report done (noisy measurements)", min=0.0),
    ParameterSpec("regulate_duration", "float", 4.0, "s",
                  "/regulate by computed torque: motion time of its rest-to-rest quintic",
                  min=0.0, exclusive_min=True),
    ParameterSpec("regulate_dfl_duration", "float", 10.0, "s",
                  "/regulate by DFL ((XY)_a(RR)_u robot): motion time of the planned motion",
                  min=0.0, exclusive_min=True),
    # The DFL defaults its trial plans use and the model its observer uses: the
    # controller's declarations, so that the two nodes cannot disagree on a default.
    *(spec for spec in parameter_specs(DflSettings, "dfl.")
      if spec.name in ("dfl.compensator_start", "dfl.compensator_end")),
    *parameter_specs(ModelSettings, "model."),
    ParameterSpec("reset_detection.max_acceleration", "float", STATE_JUMP_DEFAULTS[0],
                  "m/s^2 or rad/s^2",
                  "a state whose change from the last one needs a larger acceleration than "
                  "this was set (/sim/reset), not reached: the fault observer restarts "
                  "there and a running goal is aborted", min=0.0),
    ParameterSpec("reset_detection.position_tolerance", "float", STATE_JUMP_DEFAULTS[1],
                  "m or rad", "position change allowed beyond max_acceleration (sensor noise)",
                  min=0.0),
    ParameterSpec("reset_detection.velocity_tolerance", "float", STATE_JUMP_DEFAULTS[2],
                  "m/s or rad/s", "velocity change allowed beyond max_acceleration (sensor "
                  "noise)", min=0.0),
    ParameterSpec("reset_detection.settle", "float", 0.05, "s",
                  "sim time after a reset the fault observer does not judge (the command "
                  "held across a reset answered the old state)", min=0.0, max=10.0),
    ParameterSpec("realtime_overrun_policy", "str", "abort", "",
                  "while sim_node or controller_node report realtime_state 'overrun' on "
                  "/diagnostics: abort = refuse goals and abort the running one (ERROR); "
                  "warn = only say so (WARN), for runs that accept a degraded period",
                  choices=("abort", "warn")),
    ParameterSpec("overrun_report_timeout", "float", 5.0, "s",
                  "steady time after which a realtime_state 'overrun' that a node has not "
                  "repeated on /diagnostics is forgotten (a node that stopped reporting)",
                  min=0.1, max=3600.0),
    ParameterSpec("fault_detection.enabled", "bool", True, "",
                  "run the generalized-momentum fault detector"),
    ParameterSpec("fault_detection.grouping_window", "float", 0.02, "s",
                  "faults isolated within this of the first are handled together", min=0.0,
                  max=1.0),
    ParameterSpec("fault_detection.stall_guard", "float", 0.04, "s",
                  "a gap between two /effort_command arrivals longer than this (steady clock; "
                  "keep it below the simulator's command_timeout) means the simulator may "
                  "have braked: that stretch is not judged", min=0.001, max=600.0),
    ParameterSpec("fault_detection.max_command_gap", "float", 0.01, "s",
                  "realtime: a missing command may be stood in for by one at most this "
                  "older", min=0.0, max=1.0),
    ParameterSpec("fault_detection.command_lag", "int", 1, "state periods",
                  "the command held over [t_k-1, t_k] answers state k-1-lag: 1 in realtime "
                  "(a command lands during the period after its state), 0 in lockstep",
                  min=0, max=10),
    ParameterSpec("fault_detection.pair_by_arrival", "bool", True, "",
                  "realtime: take as held the command that reached the supervisor last before "
                  "the state did (DDS receive times), replaying the simulator's staleness rule "
                  "and watchdog; false: by stamp, any of the last pairing_window commands"),
    ParameterSpec("fault_detection.sim_max_command_age", "float", 0.02, "s",
                  "pair_by_arrival: the simulator's max_command_age (older commands are not held)",
                  min=0.0, max=10.0),
    ParameterSpec("fault_detection.sim_command_timeout", "float", 0.05, "s",
                  "pair_by_arrival: the simulator's command_timeout (after it, it brakes)",
                  min=0.001, max=10.0),
    ParameterSpec("fault_detection.pairing_window", "int", 20, "commands",
                  "realtime, pair_by_arrival false: any of the last N commands may be the "
                  "one the simulator held (a command lands 1-5 periods late, 10-20 at the "
                  "p99 of a loaded 2-core machine)", min=2, max=1000),
    ParameterSpec("fault_detection.pairing_margin", "float", 1.5, "",
                  "thresholds grow by this times the (filtered) step change of the command, "
                  "for commands whose timing is known to a step (realtime); 0 in lockstep",
                  min=0.0, max=100.0),
) + _fault_detection_specs()


def goal_defaults(p) -> dict:
    """What :func:`uam_control.supervisor.goal_validation.validate_goal` takes from the supervisor's
    parameters ``p`` (validated values) for the fields a goal leaves at 0 or empty."""
    return {"position_tolerance": p["goal.position_tolerance"],
            "velocity_tolerance": p["goal.velocity_tolerance"],
            "timeout": p["goal.timeout"], "timeout_margin": p["goal.timeout_margin"],
            "regulate_duration": p["regulate_dfl_duration"],
            "compensator_start": p["dfl.compensator_start"],
            "compensator_end": p["dfl.compensator_end"]}
