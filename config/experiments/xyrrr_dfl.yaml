# Table I, (XY)_a (nR)_u with CP_i hinged (ref [30]): rest-to-rest planning and tracking of
# the three-passive-link chain xyrrr by dynamic feedback linearization (flat output: the
# CP of link 5, z^(8) = v through a 6-state compensator), from q0 = (1, 1, 0, 0.3, 0.2) to
# qd = (2, 2, 1, 0.5, -0.3) in T = 10 s, horizontal plane.
experiment:
  name: xyrrr_dfl
  description: "(XY)_a (RRR)_u CP-hinged chain: rest-to-rest motion in T = 10 s by dynamic feedback linearization"
  paper_figures: "Table I, (XY)_a (nR)_u, ref [30]"
  robot: xyrrr
  mode: lockstep
  duration: 40.0
  start:
    position: [1.0, 1.0, 0.0, 0.3, 0.2]
  goal:
    action: track
    positions: [2.0, 2.0, 1.0, 0.5, -0.3]
    duration: 10.0
  figures: chain
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
    output_error_at_end_max: 1.0e-3
