# (XY)_a R_u robot of Table I, horizontal plane: x, y actuated prisms carry the base of a
# passive link (m3 = 1 kg, d3 = 0.5 m, I3 = 1/12 kg m^2, so its centre of percussion is at
# k3 = (I3 + m3 d3^2)/(m3 d3) = 2/3 m). The CP is the flat output of the DFL law (refs [21], [22]).
/**:
  ros__parameters:
    robot:
      name: xyr
      joint_names: [x, y, q3]
      joint_types: [slide_x, slide_y, hinge]
      actuated: [true, true, false]
      link_mass: [1.0, 1.0, 1.0]          # kg
      link_com: [0.0, 0.0, 0.5]           # m, joint axis to centre of mass along the body
      link_inertia: [0.0, 0.0, 0.0833333333333333333]       # kg m^2, centroidal
      link_length: [0.0, 0.0, 1.0]        # m; 0 where the next joint sits at the centre of percussion
      effort_limit: [400.0, 400.0, 0.0]    # N or N m; 0 on passive joints
      position_min: [-20.0, -20.0, -1.0e+9]
      position_max: [20.0, 20.0, 1.0e+9]
      viscous_friction: [0.0, 0.0, 0.0]
      hinged_at_cp: [false, false, false]
      gravity: [0.0, 0.0]         # m/s^2 in the plane (x, y)
