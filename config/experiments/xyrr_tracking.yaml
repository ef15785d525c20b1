# Paper Sect. VI-A, Fig. 7: the same motion from an off-trajectory start (the
# base of link 3 placed 5 cm off): the output errors decay as the designed
# linear error dynamics (18) predict.
experiment:
  name: xyrr_tracking
  description: "(XY)_a(RR)_u tracking from an off-trajectory start, base 5 cm off"
  paper_figures: "Fig. 7"
  robot: xyrr
  mode: lockstep
  duration: 40.0
  start:
    position: [1.05, 1.0, 0.0, 0.39269908169872414]
  goal:
    action: track
    positions: [1.0, 2.0, 0.0, 0.7853981633974483]
    duration: 10.0
    plan_start: [1.0, 1.0, 0.0, 0.39269908169872414]   # the plan starts 5 cm away in x
  figures: xyrr
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
    output_error_at_end_max: 1.0e-3
