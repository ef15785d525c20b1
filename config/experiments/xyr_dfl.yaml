# Table I, (XY)_a R_u: rest-to-rest planning and tracking by dynamic feedback
# linearization with the CP of the last link as flat output (the chain family's one
# implementation, docs/dfl_chains.md); horizontal plane; flat output the CP of link 3, z^(4) = v through a 2-state compensator; T = 10.0 s.
experiment:
  name: xyr_dfl
  description: "(XY)_a R_u: rest-to-rest motion in T = 10.0 s by dynamic feedback linearization"
  paper_figures: "Table I, (XY)_a R_u"
  robot: xyr
  mode: lockstep
  duration: 30.0
  start:
    position: [1.0, 1.0, 0.0]
  goal:
    action: track
    positions: [1.0, 2.0, 0.7853981633974483]
    duration: 10.0
  figures: chain
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
    output_error_at_end_max: 1.0e-3
