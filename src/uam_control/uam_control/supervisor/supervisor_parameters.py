"""Parameters of ``supervisor_node``, declared once (type, default, unit, range).

The families read through typed settings (``model.*``, ``dfl.*``, ``reset_detection.*``,
``fault_detection.*``) are derived from their settings classes; the rest is declared here.
"""

from __future__ import annotations

from uam_common.parameters import ParameterSpec
from uam_common.settings import parameter_specs, settings_from
from uam_control.supervisor.goal_settings import GoalSettings, RegulateSettings
from uam_control.faults.fault_settings import FAULT_DETECTION_PARAMETERS
from uam_control.faults.state_jump import ResetDetectionSettings
from uam_control.laws.dfl.settings import DflSettings
from uam_control.models.model_settings import ModelSettings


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
    *parameter_specs(GoalSettings, "goal."),
    *parameter_specs(RegulateSettings),
    # The DFL defaults its trial plans use and the model its observer uses: the
    # controller's declarations, so that the two nodes cannot disagree on a default.
    *(spec for spec in parameter_specs(DflSettings, "dfl.")
      if spec.name in ("dfl.compensator_start", "dfl.compensator_end")),
    *parameter_specs(ModelSettings, "model."),
    *parameter_specs(ResetDetectionSettings, "reset_detection."),
    ParameterSpec("realtime_overrun_policy", "str", "abort", "",
                  "while sim_node or controller_node report realtime_state 'overrun' on "
                  "/diagnostics: abort = refuse goals and abort the running one (ERROR); "
                  "warn = only say so (WARN), for runs that accept a degraded period",
                  choices=("abort", "warn")),
    ParameterSpec("overrun_report_timeout", "float", 5.0, "s",
                  "steady time after which a realtime_state 'overrun' that a node has not "
                  "repeated on /diagnostics is forgotten (a node that stopped reporting)",
                  min=0.1, max=3600.0),
    *FAULT_DETECTION_PARAMETERS,
)


def goal_defaults(p) -> dict:
    """What :func:`uam_control.supervisor.goal_validation.validate_goal` takes from the supervisor's
    parameters ``p`` (validated values) for the fields a goal leaves at 0 or empty."""
    return {"position_tolerance": p["goal.position_tolerance"],
            "velocity_tolerance": p["goal.velocity_tolerance"],
            "timeout": p["goal.timeout"], "timeout_margin": p["goal.timeout_margin"],
            "regulate_duration": p["regulate_dfl_duration"],
            "compensator_start": p["dfl.compensator_start"],
            "compensator_end": p["dfl.compensator_end"],
            # the model the trial plan is made with: the controller's, as the supervisor
            # knows it (model.*, as for the fault observer)
            "model": settings_from(ModelSettings, p, "model.", validate=False)}
