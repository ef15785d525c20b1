# Table I, (XY)_a R_u + gravity: rest-to-rest planning and tracking by dynamic feedback
# linearization with the CP of the last link as flat output (the chain family's one
# implementation, docs/dfl_chains.md); vertical plane (gravity along -y), hanging rest to hanging rest; T = 3.0 s.
experiment:
  name: xyr_vertical_dfl
  description: "(XY)_a R_u + gravity: rest-to-rest motion in T = 3.0 s by dynamic feedback linearization"
  paper_figures: "Table I, (XY)_a R_u + gravity"
  robot: xyr_vertical
  mode: lockstep
  duration: 30.0
  start:
    position: [0.0, 0.0, -1.5707963267948966]
  goal:
    action: track
    positions: [1.0, 0.5, -1.5707963267948966]
    duration: 3.0
  figures: chain
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
    output_error_at_end_max: 1.0e-3
