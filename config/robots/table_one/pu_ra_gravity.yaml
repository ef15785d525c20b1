# P_u R_a of Table I (row 5) in the vertical plane, gravity along -y (Table I has no such row).
# q1: a passive 1 kg carriage sliding along x; q2: an actuated hinge on it carrying a
# uniform 1 m link of 1 kg (d = 0.5 m, I = 1/12 kg m^2).
# The slide is horizontal: gravity does no work on the passive q1.
/**:
  ros__parameters:
    robot:
      name: pu_ra_gravity
      joint_names: [q1, q2]
      joint_types: [slide_x, hinge]
      actuated: [false, true]
      link_mass: [1.0, 1.0]               # kg
      link_com: [0.0, 0.5]                # m, joint axis to centre of mass along the body
      link_inertia: [0.0, 0.0833333333333333333]  # kg m^2, centroidal
      link_length: [0.0, 1.0]             # m, joint i to joint i+1 (drawing only for the last)
      effort_limit: [0.0, 20.0]           # N or N m; 0 on passive joints
      position_min: [-10.0, -1.0e+9]       # m or rad; hinges unlimited
      position_max: [10.0, 1.0e+9]
      viscous_friction: [0.0, 0.0]
      gravity: [0.0, -9.81]              # m/s^2 in the plane (x, y)
