# R_u R_a of Table I (row 1), horizontal plane, no gravity.
# Shoulder q1 passive, elbow q2 actuated (relative to link 1). Two uniform 1 m links
# of 1 kg: d = 0.5 m, I = 1/12 kg m^2.
/**:
  ros__parameters:
    robot:
      name: ru_ra
      joint_names: [q1, q2]
      joint_types: [hinge, hinge]
      actuated: [false, true]
      link_mass: [1.0, 1.0]               # kg
      link_com: [0.5, 0.5]                # m, joint axis to centre of mass along the body
      link_inertia: [0.0833333333333333333, 0.0833333333333333333]  # kg m^2, centroidal
      link_length: [1.0, 1.0]             # m, joint i to joint i+1 (drawing only for the last)
      effort_limit: [0.0, 20.0]           # N or N m; 0 on passive joints
      position_min: [-1.0e+9, -1.0e+9]       # m or rad; hinges unlimited
      position_max: [1.0e+9, 1.0e+9]
      viscous_friction: [0.0, 0.0]
      gravity: [0.0, 0.0]              # m/s^2 in the plane (x, y)
