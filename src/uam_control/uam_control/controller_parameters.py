"""Parameters of ``controller_node``, declared once (type, default, unit, range).

The law-specific gains are grouped by law (``steering.*``, ``dfl.*``,
``computed_torque.*``, ``hold.*``, ``brake.*``). ``law``, ``goal_position``
and ``duration`` say what to run when the node is started alone; under the
supervisor, ``/controller/command`` overrides them.
"""

from __future__ import annotations

from uam_control.law_request import LAWS
from uam_sim.parameters import ParameterSpec
from uam_sim.realtime_priority import REALTIME_BUDGET_PARAMETER, REALTIME_PRIORITY_PARAMETER
from uam_sim.realtime_rate import RATE_MONITOR_PARAMETERS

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
    # The controller's own model: scaled copies of the robot file's values, so that a
    # model mismatch can be studied without editing the robot the simulator uses.
    ParameterSpec("model.mass_scale", "float", 1.0, "",
                  "controller model masses = robot masses x this", min=0.1, max=10.0),
    ParameterSpec("model.inertia_scale", "float", 1.0, "",
                  "controller model inertias = robot inertias x this", min=0.1, max=10.0),
    ParameterSpec("hold.kp", "float", 100.0, "1/s^2", "hold: PD stiffness per unit mass",
                  min=0.0, exclusive_min=True),
    ParameterSpec("hold.kd", "float", 20.0, "1/s", "hold: PD damping per unit mass",
                  min=0.0, exclusive_min=True),
    ParameterSpec("brake.damping", "float", 20.0, "N s/m or N m s/rad",
                  "brake (and fallback) damping", min=0.0),
    ParameterSpec("computed_torque.kp", "float", 25.0, "1/s^2", "computed torque stiffness",
                  min=0.0, exclusive_min=True),
    ParameterSpec("computed_torque.kd", "float", 10.0, "1/s", "computed torque damping",
                  min=0.0, exclusive_min=True),
    ParameterSpec("computed_torque.tolerance", "float", 1e-3, "m or rad",
                  "computed torque: at the goal within this", min=0.0, exclusive_min=True),
    ParameterSpec("steering.kp", "float", 36.0, "1/s^2", "alignment PD stiffness (eq. 19)",
                  min=0.0, exclusive_min=True),
    ParameterSpec("steering.kd", "float", 12.0, "1/s", "alignment PD damping (eq. 19)",
                  min=0.0, exclusive_min=True),
    ParameterSpec("steering.eta1", "float", 0.2, "",
                  "position contraction parameter of eq. (21) (ERRATA 3: eta1 <= "
                  "(3 eta2 - 1)/(1 + eta2))", min=0.0, exclusive_min=True, max=1.0),
    ParameterSpec("steering.eta2", "float", 0.5, "",
                  "velocity contraction parameter of eq. (22) (ERRATA 3: eta2 > 1/3)",
                  min=0.0, exclusive_min=True, max=1.0),
    ParameterSpec("steering.tolerance", "float", 1e-4, "m or rad",
                  "steering: done when every position error is below this",
                  min=0.0, exclusive_min=True),
    ParameterSpec("steering.velocity_tolerance", "float", 2e-5, "m/s or rad/s",
                  "steering: done when every velocity is below this",
                  min=0.0, exclusive_min=True),
    ParameterSpec("steering.adapt_k2", "bool", True, "",
                  "steering: estimate k2 online from the passive joint's response "
                  "(robust to a model off by 10 %); false: the model's k2, as in the paper"),
    ParameterSpec("dfl.pole", "float", 2.0, "1/s",
                  "tracking law (18): all poles of each error chain at -pole", min=0.0,
                  exclusive_min=True, max=1000.0),
    ParameterSpec("dfl.compensator_start", "float_list", [0.4, 0.0, 0.0, 0.0],
                  "m/s^2, m/s^3, m/s^4, m/s^5",
                  "default (xi1, xi1', xi1'', xi1''') at t = 0 (ERRATA 8)", length=4),
    ParameterSpec("dfl.compensator_end", "float_list", [0.2, 0.0, 0.0, 0.0],
                  "m/s^2, m/s^3, m/s^4, m/s^5", "default (xi1, ...) at t = T", length=4),
    ParameterSpec("dfl.open_loop_input", "str", "zoh", "",
                  "open loop: hold-consistent (zoh) or sampled plan effort",
                  choices=("zoh", "sampled")),
)
