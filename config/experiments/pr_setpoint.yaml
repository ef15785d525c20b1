# Paper Sect. VII-A, Figs. 9-11: set-point regulation of the P_a R_u robot by
# iterative steering, from q0 = (1 m, -pi/4) at rest to qd = (0, pi/4).
experiment:
  name: pr_setpoint
  description: "P_a R_u set-point regulation by iterative steering: alignment, transition, contraction"
  paper_figures: "Figs. 9-11"
  robot: pr
  mode: lockstep
  duration: 300.0                 # s of sim time, at most
  start:
    position: [1.0, -0.7853981633974483]
  goal:
    action: regulate
    positions: [0.0, 0.7853981633974483]
    position_tolerance: 1.0e-3
    velocity_tolerance: 1.0e-3
  figures: pr
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
    phases_in_order: [alignment, transition, contraction]
