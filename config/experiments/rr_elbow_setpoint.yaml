# Table I, row 2 (ref [19]): set-point regulation of the horizontal 2R arm with a passive
# elbow (R_a R_u) by iterative steering on the nilpotent approximation at the goal:
# alignment of the shoulder, transition of the elbow into the contraction region, then
# cyclic inputs that contract the elbow's error geometrically, from q0 = (0, 0) at rest to
# qd = (0.5, 1.0) rad.
experiment:
  name: rr_elbow_setpoint
  description: "R_a R_u set-point regulation by iterative steering (nilpotent approximation, cyclic input, contraction)"
  paper_figures: "Table I row 2, ref [19]"
  robot: rr_horizontal
  mode: lockstep
  duration: 120.0
  start:
    position: [0.0, 0.0]
  goal:
    action: regulate
    positions: [0.5, 1.0]
    position_tolerance: 1.0e-3
    velocity_tolerance: 1.0e-3
  figures: pr
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
    phases_in_order: [alignment, contraction]
