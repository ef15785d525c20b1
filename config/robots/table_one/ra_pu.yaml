# R_a P_u of Table I (row 8), horizontal plane, no gravity.
# q1: an actuated base hinge carrying a uniform 1 m link of 1 kg (d = 0.5 m, I = 1/12
# kg m^2); q2: a passive slide along that link (q2 = 0 at its tip, 1 m from q1)
# carrying a 1 kg block centred on the slide (link_com 0, I = 1/12 kg m^2).
/**:
  ros__parameters:
    robot:
      name: ra_pu
      joint_names: [q1, q2]
      joint_types: [hinge, slide_x]
      actuated: [true, false]
      link_mass: [1.0, 1.0]               # kg
      link_com: [0.5, 0.0]                # m, joint axis to centre of mass along the body
      link_inertia: [0.0833333333333333333, 0.0833333333333333333]  # kg m^2, centroidal
      link_length: [1.0, 1.0]             # m, joint i to joint i+1 (drawing only for the last)
      effort_limit: [20.0, 0.0]           # N or N m; 0 on passive joints
      position_min: [-1.0e+9, -0.5]       # m or rad; hinges unlimited
      position_max: [1.0e+9, 0.5]
      viscous_friction: [0.0, 0.0]
      gravity: [0.0, 0.0]              # m/s^2 in the plane (x, y)
