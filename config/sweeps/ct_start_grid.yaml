# The benchmark's 200-case sweep (bench/sweep_scale.py): pr_full_regulate from a
# 20 x 10 grid of start positions (q1 in m, q2 in rad), the fault observer on.
# Every case must reach its goal with no fault reported.
sweep:
  name: ct_start_grid
  description: "computed torque on pr_full from 200 start positions, no false alarm"
  experiments: [pr_full_regulate]
  record_every: 100
  axes:
    start.q1: {from: -1.0, to: 1.0, num: 20}
    start.q2: {from: -3.0, to: 3.0, num: 10}
  figure: {x: start.q1, y: start.q2}
