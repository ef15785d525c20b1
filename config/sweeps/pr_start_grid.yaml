# Where iterative steering gets the P_a R_u robot to its set point from: a grid of
# start positions (q1 in m, q2 in rad) to the goal of pr_setpoint, offline.
sweep:
  name: pr_start_grid
  description: "pr_setpoint from a 10 x 10 grid of start positions"
  experiments: [pr_setpoint]
  record_every: 100
  axes:
    start.q1: {from: -1.0, to: 1.0, num: 10}
    start.q2: {from: -3.0, to: 3.0, num: 10}
  figure: {x: start.q1, y: start.q2}
