# HCT-ROV prototype in LIRMM's pool (Attia, Simetti, Gouttefarde, CAMS 2024).
# ROS 2 parameters file: `--ros-args --params-file config/lirmm_pool.yaml`.
# The `/**` block is the shared model every node loads; node blocks follow it.
# SI units everywhere, angles in rad. Values the paper does not give are marked `# assumed`.
#
# Frames (REP-103): `pool` has z up, its origin on the floor under anchor A1, x along the
# 3.20 m side, y along the 4.42 m side; floor z = 0, water surface z = 1.0.
# `base_link` is FLU at the vehicle's centre of mass (also its centre of buoyancy).
/**:
  ros__parameters:
    frame_id: pool

    cables:
      names: [cable1, cable2, cable3, cable4]
      # Anchor points A_i in `pool` [m], flat x,y,z per cable.  # assumed: read from the paper's
      # [3.20, 3.34, 4.42] m cuboid as x-span 3.20, y-span 4.42, anchors 3.34 m above the floor.
      anchors: [0.0,  0.0,  3.34,
                3.20, 0.0,  3.34,
                3.20, 4.42, 3.34,
                0.0,  4.42, 3.34]
      # Attachment points B_i in `base_link` [m]: 0.45 m radius, 0.30 m above the origin, each
      # pointing horizontally at its anchor at the home yaw.  # assumed
      attachments: [-0.1346, -0.4294, 0.30,
                     0.3658, -0.2621, 0.30,
                     0.1348,  0.4293, 0.30,
                    -0.3659,  0.2619, 0.30]
      # Tension limits [N]. The paper gives 0..1000 N; t_min > 0 keeps the cables taut.
      tension_min: 5.0  # assumed
      tension_max: 1000.0

    thrusters:
      names: [t1, t2, t3, t4, t5, t6, t7, t8]
      # Thruster positions C_j in `base_link` [m].  # assumed (BlueROV2-Heavy-like layout)
      positions: [ 0.35, -0.30, 0.00,
                   0.35,  0.30, 0.00,
                  -0.35, -0.30, 0.00,
                  -0.35,  0.30, 0.00,
                   0.30,  0.35, 0.10,
                   0.30, -0.35, 0.10,
                  -0.30,  0.35, 0.10,
                  -0.30, -0.35, 0.10]
      # Unit thrust directions in `base_link`.  # assumed
      directions: [0.70711,  0.70711, 0.0,
                   0.70711, -0.70711, 0.0,
                   0.70711, -0.70711, 0.0,
                   0.70711,  0.70711, 0.0,
                   0.0, 0.0, 1.0,
                   0.0, 0.0, 1.0,
                   0.0, 0.0, 1.0,
                   0.0, 0.0, 1.0]
      # T200 force limits [N] (paper, Table 1).
      force_min: -70.0
      force_max: 60.0

    vehicle:
      # Dry mass [kg] and inertia about the COM in `base_link` [kg m^2] (paper, Table 1).
      mass: 76.35
      inertia: [13.14, 12.91, 16.72, 0.09, -0.001, -0.08]  # [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]
      # Gripper (payload attachment) point in `base_link` [m].  # assumed
      gripper: [0.0, 0.0, -0.35]
      # Mass of water displaced [kg]; equal to `mass` means neutrally buoyant (paper).
      displaced_mass: 76.35
      # Centre of mass and of buoyancy in `base_link` [m] (paper: coinciding, at the origin).
      com: [0.0, 0.0, 0.0]
      cob: [0.0, 0.0, 0.0]
      # Added mass, diagonal [kg, kg, kg, kg m^2, kg m^2, kg m^2] or a full row-major 6x6.
      # The paper neglects it.
      added_mass: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      # Linear [N s/m, N m s/rad] and quadratic [N s^2/m^2, N m s^2/rad^2] body-axis damping.
      # The paper neglects it.
      damping_linear: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      damping_quadratic: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

    environment:
      gravity: 9.81  # [m/s^2]

    workspace:
      # Box the vehicle origin may be sent to, in `pool` [m]: 0.3 m clear of the frame's
      # sides, from the floor to 0.5 m above the surface.  # assumed
      min: [0.3, 0.3, 0.0]
      max: [2.9, 4.12, 1.5]
      max_roll_pitch: 0.35  # [rad]  # assumed

    trajectory:
      # Limits for the shortest quintic duration.  # assumed
      max_linear_velocity: 0.1        # [m/s]
      max_angular_velocity: 0.2       # [rad/s]
      max_linear_acceleration: 0.05   # [m/s^2]
      max_angular_acceleration: 0.1   # [rad/s^2]
      min_duration: 1.0               # [s]

    mission:
      # Home pose [X, Y, Z, roll, pitch, yaw] in `pool` [m, rad] (paper, section 3.1).
      home: [1.6, 2.211, 1.0, 0.0, 0.0, -0.322645]
