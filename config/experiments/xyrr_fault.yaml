# The paper's conclusion on the XYRR robot: the fully actuated xyrr_full heads
# to a rest configuration under computed torque (a 3 s rest-to-rest quintic);
# at t = 1 s both distal actuators (q3, q4) lose all torque while the links
# are moving. Both are isolated from generalized-momentum residuals, and the
# supervisor switches to dynamic feedback linearization of the (XY)_a(RR)_u
# robot that remains, planned from the measured (moving) state to the goal.
experiment:
  name: xyrr_fault
  description: "xyrr_full under computed torque loses q3 and q4 at t = 1 s; switched to DFL from the moving state"
  paper_figures: "Sect. VIII (conclusion), Sect. VI-A"
  robot: xyrr_full
  mode: lockstep
  duration: 60.0
  start:
    position: [1.0, 1.0, 0.0, 0.39269908169872414]
  goal:
    action: regulate
    positions: [2.0, 2.0, 1.0, 0.5]
    position_tolerance: 1.0e-3
    velocity_tolerance: 1.0e-3
  faults:
    joints: [q3, q4]
    kinds: [torque_loss, torque_loss]
    at_times: [1.0, 1.0]
    fractions: [0.0, 0.0]
  figures: xyrr
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
    expected_faults: [q3, q4]
    fault_detection_delay_max: 0.05
supervisor_node:
  ros__parameters:
    regulate_duration: 3.0         # computed torque: 3 s quintic
    regulate_dfl_duration: 10.0    # after the fault: DFL motion of 10 s
