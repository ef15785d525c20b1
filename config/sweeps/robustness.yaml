# The robustness sweep of the benchmark (bench/robustness_sweep.py runs it):
# pr_setpoint and pr_fault under perturbations, offline and deterministic.
# Categories in the spirit of the double_pendulum benchmark's robustness scores.
# A case succeeds by its experiment's criteria (sweeps/sweep_case.py): goal reached,
# exactly the expected faults isolated (pr_fault: q2 within 50 ms; pr_setpoint: none).
sweep:
  name: robustness
  description: "pr_setpoint and pr_fault under model mismatch, friction, noise and delay"
  experiments: [pr_setpoint, pr_fault]
  record_every: 100
  categories:
    model_mismatch:          # the controller's and the observer's models off by +-10 %
      mass_scale: [0.9, 1.1]
      inertia_scale: [0.9, 1.1]
    unmodelled_friction:     # viscous friction in the plant only, N m s/rad and N s/m
      friction: [0.02, 0.05]
    position_noise:          # Gaussian, m and rad
      position_noise: [1.0e-4, 1.0e-3]
    delay:                   # every command one control period late
      delay_steps: [1]
  figure: {x: mass_scale, y: inertia_scale}
