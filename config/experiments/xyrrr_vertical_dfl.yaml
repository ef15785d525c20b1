# Table I, last row ((XY)_a (nR)_u + gravity, CP_i hinged, ref [30]): the three-link chain
# in the vertical plane (gravity along -y), carried 1 m sideways and 0.5 m up in T = 5 s by
# dynamic feedback linearization, from hanging rest to hanging rest. Under gravity a link
# at rest hangs (or stands), and hanging rest is a regular point of the compensator.
experiment:
  name: xyrrr_vertical_dfl
  description: "(XY)_a (RRR)_u under gravity: hanging rest to hanging rest in T = 5 s by dynamic feedback linearization"
  paper_figures: "Table I, (XY)_a (nR)_u + gravity, ref [30]"
  robot: xyrrr_vertical
  mode: lockstep
  duration: 20.0
  start:
    position: [0.0, 0.0, -1.5707963267948966, 0.0, 0.0]
  goal:
    action: track
    positions: [1.0, 0.5, -1.5707963267948966, 0.0, 0.0]
    duration: 5.0
  figures: chain
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
    output_error_at_end_max: 1.0e-3
