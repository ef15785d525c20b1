# What the supervisor tells the controller node to run (topic /controller/command,
# reliable, transient local: a controller that starts late still gets the last one).
# The controller applies a command once, identified by its sequence number, and
# reports the sequence in force in ControllerStatus.command_sequence.

std_msgs/Header header           # stamp: sim time when the supervisor issued it
uint32 sequence                  # increases with every new command
string law                       # one of ControllerStatus.LAW_*
string[] joint_names             # order of goal_position (empty: robot order)
float64[] goal_position          # m or rad; set point (regulation) or rest goal (tracking)
float64 duration                 # s, motion time T of a planned rest-to-rest motion (tracking only)
float64[] compensator_start      # DFL compensator (xi1, xi1', xi1'', xi1''') at t = 0 (empty: default)
float64[] compensator_end        # the same at t = T (empty: default)
float64[] plan_start             # rest configuration a planned motion starts from (empty: measured)
string[] passive_joints          # joints to treat as passive: the robot's own, failed or stuck actuators, idled ones
string[] derated_joints          # actuated joints whose actuator delivers only a fraction of the command
float64[] delivered_fractions    # per derated_joints: delivered / commanded effort, in (0, 1]; the law
                                 # sees the limit fraction * effort_limit, the controller sends output / fraction
