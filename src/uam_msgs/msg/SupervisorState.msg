# State of the supervisor node (topic /supervisor/state), published at a fixed rate.
# Per-joint arrays are in the order of joint_names; units are SI.

string PHASE_IDLE=idle
string PHASE_ALIGNMENT=alignment
string PHASE_TRANSITION=transition
string PHASE_CONTRACTION=contraction
string PHASE_REALIGNMENT=realignment
string PHASE_TRACKING=tracking
string PHASE_SWINGUP=swingup     # gravity arms: swinging up toward the upright
string PHASE_CATCH=catch         # inside the LQR's estimated region of attraction, converging
string PHASE_BALANCE=balance     # balancing upright within tolerance
string PHASE_HOLD=hold
string PHASE_DONE=done
string PHASE_FAULT=fault

std_msgs/Header header           # stamp: sim time of the last joint state seen
string phase                     # one of PHASE_*
string active_law                # ControllerStatus.LAW_* the controller is told to run
string goal_kind                 # "regulate", "track" or "" (no goal)
uint32 iteration                 # contraction iteration reported by the controller
string[] joint_names             # all joints, robot order
float64[] goal_position          # m or rad (empty without a goal)
float64[] position_error         # goal - measured, m or rad (empty without a goal)
float64[] velocity_error         # -measured velocity, m/s or rad/s
float64 error_norm               # Euclidean norm of (position_error, velocity_error)
string[] passive_joints          # joints the active controller treats as passive
string[] failed_joints           # actuators detected as failed
float64[] residuals              # generalized-momentum residuals r, N or N m, robot order
float64[] residual_thresholds    # detection thresholds, N or N m
bool joint_states_ok             # /joint_states arrived within its timeout (steady clock)
bool controller_ok               # /controller/status arrived within its timeout (steady clock)
string message                   # human-readable summary of the last transition
