# One detected and isolated actuator fault (topic /faults), published once per fault; a
# joint checked again after its report that shows another kind or fraction is published
# again with the refined estimate (its message says it refines the earlier report).
# Detection uses only /joint_states positions and velocities and the commanded
# efforts of /effort_command (generalized-momentum residuals, De Luca and Mattone).

uint8 KIND_UNKNOWN=0
uint8 KIND_TORQUE_LOSS=1         # the actuator delivers (almost) no effort: the joint is passive
uint8 KIND_PARTIAL=2             # the actuator delivers a fraction of the commanded effort
uint8 KIND_STUCK=3               # the actuator delivers a constant effort whatever is commanded

std_msgs/Header header           # stamp: sim time of the sample at which the fault was isolated
string joint_name                # the joint whose actuator failed
uint8 kind                       # KIND_*, estimated from the residual
float64 onset_time               # s, sim time the residual first left its noise band (estimate)
float64 detection_time           # s, sim time the residual crossed its threshold
float64 residual                 # N or N m, residual of that joint at detection
float64 threshold                # N or N m, its threshold
float64 delivered_fraction       # estimated fraction of the commanded effort still delivered
float64 stuck_effort             # N or N m, estimated constant effort of a stuck actuator (NaN otherwise)
string new_law                   # ControllerStatus.LAW_* switched to
string message                   # human-readable description
