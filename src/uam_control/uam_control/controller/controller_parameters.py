"""Parameters of ``controller_node``, declared once (type, default, unit, range).

The law-specific gains are grouped by law (``steering.*``, ``dfl.*``,
``computed_torque.*``, ``hold.*``, ``brake.*``) and declared with their laws
(:mod:`uam_control.laws.settings`). ``law``, ``goal_position``
and ``duration`` say what to run when the node is started alone; under the
supervisor, ``/controller/command`` overrides them.
"""

from __future__ import annotations

from uam_control.estimation.model_calibration import CalibrationSettings, ModelCalibration
from uam_control.laws.law_request import LAWS
from uam_control.laws.settings import LAW_PARAMETERS
from uam_control.models.model_settings import ModelSettings
from uam_common.parameters import ParameterSpec
from uam_common.realtime_priority import REALTIME_BUDGET_PARAMETER, REALTIME_PRIORITY_PARAMETER
from uam_common.realtime_rate import RATE_MONITOR_PARAMETERS
from uam_common.settings import parameter_specs, settings_from

CONTROLLER_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("robot", "str", "pr", "", "robot name in config/robots or a path"),
    ParameterSpec("control_rate", "float", 1000.0, "Hz",
                  "law evaluations per second of sim time (every state still gets a command)",
                  min=1.0, max=10000.0),
    ParameterSpec("law", "str", "idle", "", "law to run at start", choices=LAWS),
    ParameterSpec("goal_position", "float_list", [], "m or rad",
                  "goal of the start law, robot order (empty: none)"),
    ParameterSpec("duration", "float", 10.0, "s", "motion time T of the start law (DFL)",
                  min=0.0, exclusive_min=True, max=1000.0),
    ParameterSpec("passive_joints", "str_list", [], "",
                  "joints to treat as passive on top of the robot's own (failed actuators)"),
    ParameterSpec("position_filter_bandwidth", "float", 50.0, "rad/s",
                  "the laws see positions through a complementary filter with the measured "
                  "velocities of this bandwidth (encoder noise); 0: raw positions", min=0.0),
    ParameterSpec("build_laws_in_background", "bool", False, "",
                  "realtime: build a requested law (a DFL plan from a moving state takes "
                  "~0.1 s) on a worker thread while the running law keeps answering, so the "
                  "simulator's watchdog does not brake; false (lockstep): switch at a state "
                  "that does not depend on machine speed"),
    ParameterSpec("wait_for_command", "bool", False, "",
                  "answer no state before the first /controller/command (an experiment's "
                  "lockstep simulator then waits at t = 0 until the goal starts)"),
    ParameterSpec("state_timeout", "float", 0.5, "s",
                  "steady-clock time without /joint_states before diagnostics report ERROR",
                  min=0.001, max=60.0),
    REALTIME_PRIORITY_PARAMETER,
    REALTIME_BUDGET_PARAMETER,
    *RATE_MONITOR_PARAMETERS,
    ParameterSpec("status_decimation", "int", 10, "",
                  "publish /controller/status every N evaluated ticks (a status costs ~0.2 ms "
                  "in rclpy: 1 kHz of them would eat the control period)", min=1, max=10000),
    ParameterSpec("diagnostics_period", "float", 1.0, "s", "period of /diagnostics",
                  min=0.05, max=60.0),
    ParameterSpec("plan_sample_period", "float", 0.02, "s",
                  "spacing of the points of /planned_trajectory", min=0.001, max=1.0),
    *LAW_PARAMETERS,
    *parameter_specs(CalibrationSettings, "calibration."),
)


def model_calibration_from(values, robot):
    """The controller's :class:`ModelCalibration` of flat parameters, or None if disabled.

    ``robot`` is the robot as built; the calibration starts from it as the laws believe
    it (``model.*`` applied).
    """
    settings = settings_from(CalibrationSettings, values, "calibration.")
    if not settings.enabled:
        return None
    return ModelCalibration(settings_from(ModelSettings, values, "model.").believed(robot),
                            settings)
