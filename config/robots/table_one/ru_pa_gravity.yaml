# R_u P_a of Table I (row 7) in the vertical plane, gravity along -y (Table I has no such row).
# q1: a passive base hinge carrying a uniform 1 m link of 1 kg (d = 0.5 m, I = 1/12
# kg m^2); q2: an actuated slide along that link (q2 = 0 at its tip, 1 m from q1)
# carrying a 1 kg block centred on the slide (link_com 0, I = 1/12 kg m^2).
/**:
  ros__parameters:
    robot:
      name: ru_pa_gravity
      joint_names: [q1, q2]
      joint_types: [hinge, slide_x]
      actuated: [false, true]
      link_mass: [1.0, 1.0]               # kg
      link_com: [0.5, 0.0]                # m, joint axis to centre of mass along the body
      link_inertia: [0.0833333333333333333, 0.0833333333333333333]  # kg m^2, centroidal
      link_length: [1.0, 1.0]             # m, joint i to joint i+1 (drawing only for the last)
      effort_limit: [0.0, 100.0]           # N or N m; 0 on passive joints
      position_min: [-1.0e+9, -0.5]       # m or rad; hinges unlimited
      position_max: [1.0e+9, 0.5]
      viscous_friction: [0.0, 0.0]
      gravity: [0.0, -9.81]              # m/s^2 in the plane (x, y)
