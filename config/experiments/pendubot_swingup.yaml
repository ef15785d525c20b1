# The Pendubot (R_a R_u under gravity, Table I row 4) swings up from hanging at rest
# to the upright on its shoulder motor and balances there: the RealAI Gym simulation
# leaderboard's task (10 s, 2 ms steps, 6 N m, success when the end effector stays
# above 0.45 m), scored with the leaderboard's criteria in summary.json.
experiment:
  name: pendubot_swingup
  description: "Pendubot from hanging at rest to upright: swing-up, LQR catch, balance; RealAI Gym score"
  paper_figures: "Table I row 4 (R_a R_u under gravity); RealAI Gym leaderboard"
  robot: pendubot
  mode: lockstep
  duration: 12.0
  run_until: 10.0
  start:
    position: [0.0, 0.0]
  goal:
    action: regulate
    positions: [3.141592653589793, 0.0]
    position_tolerance: 1.0e-2
    velocity_tolerance: 1.0e-2
  figures: gravity
  criteria:
    final_position_error_max: 1.0e-2
    final_velocity_max: 1.0e-2
    leaderboard_score_min: 0.6823779743749803   # History SAC, the best published (v2)
sim_node:
  ros__parameters:
    physics_dt: 0.002          # the leaderboard's step (MuJoCo RK4, as its simulator)
    publish_rate: 500.0
controller_node:
  ros__parameters:
    control_rate: 500.0        # one torque per 2 ms step, held over it
