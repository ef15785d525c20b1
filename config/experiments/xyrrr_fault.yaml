# Fault scenario of issue 15 on the CP-hinged chain: the fully actuated (XY) RRR arm
# xyrrr_full heads to a rest configuration under computed torque (a 3 s rest-to-rest
# quintic); at t = 1 s its three revolute actuators (q3, q4, q5) lose all torque while the
# links move. The momentum residuals isolate the three, and the supervisor switches to
# dynamic feedback linearization of the (XY)_a (RRR)_u chain that remains, planned from
# the measured (moving) state to the goal (stretched to 20 s when 10 s does not fit).
experiment:
  name: xyrrr_fault
  description: "xyrrr_full under computed torque loses q3, q4, q5 at t = 1 s; switched to the chain's DFL from the moving state"
  paper_figures: "Sect. VIII (conclusion), Table I (XY)_a (nR)_u, ref [30]"
  robot: xyrrr_full
  mode: lockstep
  duration: 80.0
  start:
    position: [1.0, 1.0, 0.0, 0.3, 0.2]
  goal:
    action: regulate
    positions: [2.0, 2.0, 1.0, 0.5, -0.3]
    position_tolerance: 1.0e-3
    velocity_tolerance: 1.0e-3
  faults:
    joints: [q3, q4, q5]
    kinds: [torque_loss, torque_loss, torque_loss]
    at_times: [1.0, 1.0, 1.0]
    fractions: [0.0, 0.0, 0.0]
  figures: chain
  criteria:
    final_position_error_max: 1.0e-3
    final_velocity_max: 1.0e-3
    expected_faults: [q3, q4, q5]
    fault_detection_delay_max: 0.05
supervisor_node:
  ros__parameters:
    regulate_duration: 3.0         # computed torque: 3 s quintic
    regulate_dfl_duration: 10.0    # after the fault: a DFL motion of 10 s (or 2x, 4x)
    controller_steady_timeout: 60.0   # see below
# The switch builds the plan from the moving state in place (lockstep: switch times do not
# depend on the machine), a search that takes ~3 s on this machine: the simulator and the
# supervisor wait for the controller that long instead of braking / declaring it lost.
sim_node:
  ros__parameters:
    lockstep_command_timeout: 60.0
