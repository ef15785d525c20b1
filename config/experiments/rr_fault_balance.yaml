# Issue 16's fault scenario: a fully actuated vertical two-link arm (rr_full, the
# leaderboard's model with a motor on each joint) is brought to the upright under
# computed torque; at t = 2 s, 0.1 rad from the upright and still moving, the elbow
# motor loses all torque. The generalized-momentum residuals detect and isolate it,
# and the supervisor switches to the Pendubot's law (shoulder motor only): the LQR
# catches the arm inside its region of attraction and balances it upright.
experiment:
  name: rr_fault_balance
  description: "rr_full under computed torque to the upright loses the elbow motor at t = 2 s; switched to the Pendubot's LQR catch and balance"
  paper_figures: "Sect. VIII (conclusion); Table I row 4"
  robot: rr_full
  mode: lockstep
  duration: 20.0
  start:
    position: [2.641592653589793, 0.3]
  goal:
    action: regulate
    positions: [3.141592653589793, 0.0]
    position_tolerance: 1.0e-2
    velocity_tolerance: 1.0e-2
  faults:
    joints: [q2]
    kinds: [torque_loss]
    at_times: [2.0]
    fractions: [0.0]
  figures: gravity
  criteria:
    final_position_error_max: 1.0e-2
    final_velocity_max: 1.0e-2
    expected_faults: [q2]
    fault_detection_delay_max: 0.05
    phases_in_order: [regulation, catch, balance]
supervisor_node:
  ros__parameters:
    regulate_duration: 3.0     # computed torque: a 3 s rest-to-rest quintic to the upright
