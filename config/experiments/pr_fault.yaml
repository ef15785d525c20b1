# The paper's conclusion: the fully actuated PR robot heads to a set point
# under computed torque; at t = 1 s the actuator of joint 2 loses all torque.
# The supervisor detects and isolates the fault from generalized-momentum
# residuals, marks q2 passive and switches to iterative steering for the
# P_a R_u robot that remains, which reaches the set point.
experiment:
  name: pr_fault
  description: "pr_full under computed torque loses q2's actuator at t = 1 s; detected, isolated, switched to iterative steering"
  paper_figures: "Sect. VIII (conclusion)"
  robot: pr_full
  mode: lockstep
  duration: 300.0
  start:
    position: [1.0, -0.7853981633974483]
  goal:
    action: regulate
    positions: [0.0, 0.7853981633974483]
    position_tolerance: 1.0e-3
    velocity_tolerance: 1.0e-3
  faults:
    joints: [q2]
    kinds: [torque_loss]
    at_times: [1.0]
    fractions: [0.0]
  figures: pr
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
    expected_faults: [q2]
    fault_detection_delay_max: 0.05
supervisor_node:
  ros__parameters:
    regulate_duration: 4.0    # computed torque moves along a 4 s rest-to-rest quintic
