# Fully actuated PR robot (pr with an actuator on joint 2), for fault scenarios.
# Joint 1 (q1) is an actuated prism along x; joint 2 (q2) is a revolute (actuated in this variant)
# joint at the carriage, q2 measured from the x axis. k2 = (I2 + m2 d2^2)/(m2 d2) = 2.5 m.
/**:
  ros__parameters:
    robot:
      name: pr_full
      joint_names: [q1, q2]
      joint_types: [slide_x, hinge]        # slide_x | slide_y | hinge (about z)
      actuated: [true, true]
      link_mass: [1.0, 1.0]                # kg, m1 (carriage), m2
      link_com: [0.0, 0.5]                 # m, joint axis to centre of mass, along the link (d2)
      link_inertia: [0.0, 1.0]             # kg m^2, centroidal, about z (I2)
      link_length: [0.0, 1.0]              # m, joint i to joint i+1 (drawing only for the last)
      effort_limit: [100.0, 50.0]          # N, N m
      position_min: [-10.0, -1.0e+9]        # m or rad; hinge joints are unlimited
      position_max: [10.0, 1.0e+9]
      viscous_friction: [0.0, 0.0]         # N s/m or N m s/rad (b1, b2); overridable in sim_node
