# Paper Sect. VII-A, Figs. 12-14: the same regulation with viscous friction
# b1 = b2 = 0.02 in the simulated robot; the controller does not know it and
# re-aligns the prism between contractions.
experiment:
  name: pr_setpoint_friction
  description: "P_a R_u iterative steering with unmodelled viscous friction b1 = b2 = 0.02"
  paper_figures: "Figs. 12-14"
  robot: pr
  mode: lockstep
  duration: 400.0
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
    require_realignment: true
sim_node:
  ros__parameters:
    friction: [0.02, 0.02]
