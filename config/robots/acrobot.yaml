# Acrobot (R_u R_a, Table I row 3): the elbow is driven, the shoulder passive.
# Vertical plane: gravity along +x, so q = (0, 0) hangs down and (pi, 0) is upright (the
# RealAI Gym leaderboard's convention); q2 is relative to link 1. Parameters: the
# leaderboard's current (v2) simulation model, double_pendulum design_C.1/model_1.0 with
# friction and motor inertia zeroed as its simulation does: m = (0.5234602302310271,
# 0.6255677234174437) kg, l = (0.2, 0.3) m, r = (0.2, 0.25569305436052964) m, inertias about
# the joint axes (0.031887199591513114, 0.05086984812807257) kg m^2, here centroidal
# (I - m r^2). Its v1 acrobot model (design_C.0/model_3.1) has I2 = 0.0539 about the axis,
# below m2 r2^2 = 0.0582: a negative centroidal inertia, which no rigid body (nor MuJoCo) has.
/**:
  ros__parameters:
    robot:
      name: acrobot
      joint_names: [q1, q2]
      joint_types: [hinge, hinge]
      actuated: [false, true]
      link_mass: [0.5234602302310271, 0.6255677234174437]       # kg
      link_com: [0.2, 0.25569305436052964]                      # m, joint axis to centre of mass
      link_inertia: [0.01094879038227203, 0.009970894693799519] # kg m^2, centroidal
      link_length: [0.2, 0.3]                                   # m
      effort_limit: [0.0, 6.0]                                   # N m; 0 on passive joints
      position_min: [-1.0e+9, -1.0e+9]                          # rad: unlimited
      position_max: [1.0e+9, 1.0e+9]
      viscous_friction: [0.0, 0.0]                              # N m s/rad
      gravity: [9.81, 0.0]                                      # m/s^2 in the plane (x, y)
