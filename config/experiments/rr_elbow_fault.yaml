# Fault scenario of issue 15 on the horizontal 2R arm: rr_horizontal_full heads to
# (1.0, 0.8) rad under computed torque (a 3 s rest-to-rest quintic); at t = 1 s the elbow
# actuator loses all torque while the arm moves. The momentum residuals isolate q2, and
# the supervisor switches to iterative steering of the R_a R_u arm that remains.
experiment:
  name: rr_elbow_fault
  description: "rr_horizontal_full under computed torque loses the elbow at t = 1 s; switched to elbow steering"
  paper_figures: "Sect. VIII (conclusion), Table I row 2"
  robot: rr_horizontal_full
  mode: lockstep
  duration: 150.0
  start:
    position: [0.0, 0.0]
  goal:
    action: regulate
    positions: [1.0, 0.8]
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
    regulate_duration: 3.0         # computed torque: 3 s quintic
