# Paper Sect. VI-A, Figs. 3-6: rest-to-rest planning and tracking of the
# (XY)_a(RR)_u robot by dynamic feedback linearization, from
# q0 = (1, 1, 0, pi/8) to qd = (1, 2, 0, pi/4) in T = 10 s. (q4 here is
# relative to link 3; at both ends q3 = 0, so it equals the paper's absolute angle.)
experiment:
  name: xyrr_dfl
  description: "(XY)_a(RR)_u rest-to-rest motion in T = 10 s by dynamic feedback linearization"
  paper_figures: "Figs. 3-6"
  robot: xyrr
  mode: lockstep
  duration: 40.0
  start:
    position: [1.0, 1.0, 0.0, 0.39269908169872414]
  goal:
    action: track
    positions: [1.0, 2.0, 0.0, 0.7853981633974483]
    duration: 10.0
  figures: xyrr
  criteria:
    final_position_error_max: 1.0e-4
    final_velocity_max: 1.0e-3
    output_error_at_end_max: 1.0e-4
