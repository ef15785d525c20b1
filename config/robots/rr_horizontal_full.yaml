# Fully actuated variant of rr_horizontal (fault scenario: losing the elbow).
/**:
  ros__parameters:
    robot:
      name: rr_horizontal_full
      joint_names: [q1, q2]
      joint_types: [hinge, hinge]
      actuated: [true, true]
      link_mass: [1.0, 1.0]          # kg
      link_com: [0.5, 0.5]           # m, joint axis to centre of mass along the body
      link_inertia: [0.0833333333333333333, 0.0833333333333333333]       # kg m^2, centroidal
      link_length: [1.0, 1.0]        # m; 0 where the next joint sits at the centre of percussion
      effort_limit: [20.0, 20.0]    # N or N m; 0 on passive joints
      position_min: [-1.0e+9, -1.0e+9]
      position_max: [1.0e+9, 1.0e+9]
      viscous_friction: [0.0, 0.0]
      hinged_at_cp: [false, false]
      gravity: [0.0, 0.0]         # m/s^2 in the plane (x, y)
