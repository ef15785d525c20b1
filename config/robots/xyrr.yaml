# (XY)_a(RR)_u robot of the paper (Sect. VI-A, Fig. 2), horizontal plane, no gravity.
# x, y: actuated prisms moving the base of link 3; q3, q4: passive revolute joints.
# Joint positions are what encoders measure: q4 here is link 4 relative to link 3
# (the paper's absolute angle of link 4 is q3 + q4). Link 4 is hinged at the centre
# of percussion of link 3: k3 = (I3 + m3 d3^2)/(m3 d3) = l3 = 1 m; k4 = 2/3 m;
# lambda34 = m4 l3 d4/(m3 d3 + m4 l3) = 1/3 m.
/**:
  ros__parameters:
    robot:
      name: xyrr
      joint_names: [x, y, q3, q4]
      joint_types: [slide_x, slide_y, hinge, hinge]
      actuated: [true, true, false, false]
      link_mass: [1.0, 1.0, 1.0, 1.0]          # kg: x carriage, y carriage, m3, m4
      link_com: [0.0, 0.0, 0.5, 0.5]           # m: d3, d4
      link_inertia: [0.0, 0.0, 0.25, 0.0833333333333333333]  # kg m^2: I3, I4 = 1/12
      link_length: [0.0, 0.0, 1.0, 1.0]        # m: l3, l4
      effort_limit: [400.0, 400.0, 0.0, 0.0]   # N
      position_min: [-20.0, -20.0, -1.0e+9, -1.0e+9]
      position_max: [20.0, 20.0, 1.0e+9, 1.0e+9]
      viscous_friction: [0.0, 0.0, 0.0, 0.0]
