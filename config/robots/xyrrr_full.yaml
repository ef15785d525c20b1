# Fully actuated (XY) RRR arm (fault scenarios: losing q3, q4, q5 leaves xyrrr).
/**:
  ros__parameters:
    robot:
      name: xyrrr_full
      joint_names: [x, y, q3, q4, q5]
      joint_types: [slide_x, slide_y, hinge, hinge, hinge]
      actuated: [true, true, true, true, true]
      link_mass: [1.0, 1.0, 1.0, 1.0, 1.0]          # kg
      link_com: [0.0, 0.0, 0.5, 0.5, 0.5]           # m, joint axis to centre of mass along the body
      link_inertia: [0.0, 0.0, 0.25, 0.25, 0.0833333333333333333]       # kg m^2, centroidal
      link_length: [0.0, 0.0, 0.0, 0.0, 1.0]        # m; 0 where the next joint sits at the centre of percussion
      effort_limit: [400.0, 400.0, 100.0, 100.0, 100.0]    # N or N m; 0 on passive joints
      position_min: [-20.0, -20.0, -1.0e+9, -1.0e+9, -1.0e+9]
      position_max: [20.0, 20.0, 1.0e+9, 1.0e+9, 1.0e+9]
      viscous_friction: [0.0, 0.0, 0.0, 0.0, 0.0]
      hinged_at_cp: [false, false, false, true, true]
      gravity: [0.0, 0.0]         # m/s^2 in the plane (x, y)
