# (XY)_a (RRR)_u robot: the CP-hinged chain of ref [30] (Table I, last rows), vertical
# plane (gravity along -y). x, y: actuated prisms carrying the base of link 3; q3, q4, q5: passive hinges, each
# angle relative to the previous link. Link 4 sits at the centre of percussion of link 3 and
# link 5 at that of link 4 (hinged_at_cp): m = 1 kg, d = 0.5 m, I3 = I4 = 0.25 kg m^2 give
# k3 = k4 = 1 m; I5 = 1/12 kg m^2 gives k5 = 2/3 m, the CP of the last link (the flat output).
/**:
  ros__parameters:
    robot:
      name: xyrrr_vertical
      joint_names: [x, y, q3, q4, q5]
      joint_types: [slide_x, slide_y, hinge, hinge, hinge]
      actuated: [true, true, false, false, false]
      link_mass: [1.0, 1.0, 1.0, 1.0, 1.0]          # kg
      link_com: [0.0, 0.0, 0.5, 0.5, 0.5]           # m, joint axis to centre of mass along the body
      link_inertia: [0.0, 0.0, 0.25, 0.25, 0.0833333333333333333]       # kg m^2, centroidal
      link_length: [0.0, 0.0, 0.0, 0.0, 1.0]        # m; 0 where the next joint sits at the centre of percussion
      effort_limit: [400.0, 400.0, 0.0, 0.0, 0.0]    # N or N m; 0 on passive joints
      position_min: [-20.0, -20.0, -1.0e+9, -1.0e+9, -1.0e+9]
      position_max: [20.0, 20.0, 1.0e+9, 1.0e+9, 1.0e+9]
      viscous_friction: [0.0, 0.0, 0.0, 0.0, 0.0]
      hinged_at_cp: [false, false, false, true, true]
      gravity: [0.0, -9.81]         # m/s^2 in the plane (x, y)
