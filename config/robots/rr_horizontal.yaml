# R_a R_u: the planar 2R arm with a passive elbow (Table I, row 2; ref [19]), horizontal
# plane, no gravity. q1 actuated shoulder, q2 passive elbow, relative to link 1.
# Two uniform 1 m links of 1 kg: d = 0.5 m, I = 1/12 kg m^2.
/**:
  ros__parameters:
    robot:
      name: rr_horizontal
      joint_names: [q1, q2]
      joint_types: [hinge, hinge]
      actuated: [true, false]
      link_mass: [1.0, 1.0]          # kg
      link_com: [0.5, 0.5]           # m, joint axis to centre of mass along the body
      link_inertia: [0.0833333333333333333, 0.0833333333333333333]       # kg m^2, centroidal
      link_length: [1.0, 1.0]        # m; 0 where the next joint sits at the centre of percussion
      effort_limit: [20.0, 0.0]    # N or N m; 0 on passive joints
      position_min: [-1.0e+9, -1.0e+9]
      position_max: [1.0e+9, 1.0e+9]
      viscous_friction: [0.0, 0.0]
      hinged_at_cp: [false, false]
      gravity: [0.0, 0.0]         # m/s^2 in the plane (x, y)
