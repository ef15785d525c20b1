# The fully actuated PR robot to a set point under computed torque (a 1 s rest-to-rest
# quintic), the fault observer watching a healthy robot: no fault may be reported.
# The base of the 200-case sweep of the benchmark (config/sweeps/ct_start_grid.yaml).
experiment:
  name: pr_full_regulate
  description: "pr_full to a set point under computed torque, the fault observer on; no fault"
  paper_figures: ""
  robot: pr_full
  mode: lockstep
  duration: 5.0
  start:
    position: [0.5, -0.7853981633974483]
  goal:
    action: regulate
    positions: [0.0, 0.7853981633974483]
    position_tolerance: 1.0e-3
    velocity_tolerance: 1.0e-3
  figures: pr
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
supervisor_node:
  ros__parameters:
    regulate_duration: 1.0    # computed torque moves along a 1 s rest-to-rest quintic
