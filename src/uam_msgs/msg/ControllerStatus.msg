# State of the controller node, one message per control tick.
# Speaks in reference / feedback / error / output, as ros2_controllers' state messages do.
# All per-joint arrays are in the order of joint_names; units are SI (m, rad, s, N, N m).

string LAW_IDLE=idle                         # no law: zero effort on every joint
string LAW_HOLD=hold                         # PD hold of the actuated joints at their current/goal positions
string LAW_BRAKE=brake                       # damping of the actuated joints (safe state)
string LAW_COMPUTED_TORQUE=computed_torque   # fully actuated robots: set-point regulation
string LAW_ITERATIVE_STEERING=iterative_steering   # P_a R_u robot: Sect. VII-A
string LAW_DFL_TRACKING=dfl_tracking         # (XY)_a(nR)_u CP-hinged chains, n = 1..3, with or without gravity: Sect. VI-A, tracking law (18)
string LAW_DFL_OPEN_LOOP=dfl_open_loop       # (XY)_a(RR)_u robot: the plan's input without feedback
string LAW_ELBOW_STEERING=elbow_steering     # R_a R_u horizontal 2R (passive elbow): iterative steering, ref [19]
string LAW_SWINGUP=swingup                   # Pendubot, Acrobot: swing-up, LQR catch and balance upright

std_msgs/Header header           # stamp: sim time of the joint state this tick used
string law                       # one of LAW_*
string phase                     # the law's phase, e.g. alignment, transition, contraction, realignment, tracking, hold
uint32 iteration                 # contraction iteration of the steering law, 0 otherwise
uint32 command_sequence          # sequence number of the ControllerCommand in force

string[] joint_names             # all joints, robot order
float64[] reference_position     # m or rad; NaN where the law has no reference for a joint
float64[] reference_velocity     # m/s or rad/s; NaN where the law has no reference
float64[] feedback_position      # m or rad, as measured in /joint_states
float64[] feedback_velocity      # m/s or rad/s, as measured
float64[] error_position         # reference - feedback, m or rad (NaN where no reference)
float64[] error_velocity         # reference - feedback, m/s or rad/s
float64[] output_effort          # commanded effort, N or N m (0 on passive joints)

string[] actuated_joint_names    # joints the law treats as actuated, robot order
float64[] output_acceleration    # PFL input a of those joints, m/s^2 or rad/s^2 (empty if the law has none)

bool saturated                   # an effort was clipped to its limit this tick
bool goal_reached                # the law is at its goal within tolerance
float64 compute_time             # s, wall time spent computing this tick
float64 compute_time_max         # s, largest compute_time so far
uint64 ticks                     # control ticks computed so far
uint64 missed_deadlines          # ticks whose computation overran the control period, cumulative
string note                      # why the law did something unusual this tick (empty otherwise)
