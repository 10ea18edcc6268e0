# HCT-ROV prototype in LIRMM's pool (Attia, Simetti, Gouttefarde, CAMS 2024).
# ROS 2 parameters file: `--ros-args --params-file config/lirmm_pool.yaml`.
# The `/**` block is read by every node: the shared model and each node's parameters
# (docs/parameters.md says which node reads which). A block named after a node (e.g.
# `allocator_node:`) may follow it, for that node alone.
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
      # The sensors' calibration: what each encoder reads beyond the paid-out length [m], and
      # what each load cell reads at no tension [N] and per newton (docs/estimation.md).
      # Scalars or one per cable; these are an uncalibrated rig's.
      encoder_offsets: 0.0
      load_cell_bias: 0.0
      load_cell_scale: 1.0

    imu:
      # The heading the IMU reads when base_link's x is along the pool's x [rad]
      # (docs/estimation.md).
      heading_offset: 0.0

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
      # The pool's water, for the pressure (depth) sensor: p = surface_pressure
      # + water_density * gravity * (surface_height - z).
      water_density: 1000.0        # [kg/m^3], fresh water  # assumed
      surface_height: 1.0          # [m] in `pool` (the paper: a one-metre-deep pool)
      surface_pressure: 101325.0   # [Pa] absolute  # assumed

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
      # A scenario succeeds when the vehicle gets this close to the goal and home [m].
      tolerance: 0.05
      # A goal (MoveTo, `hct-rov goal --wait`) is reached once the estimate has stayed within
      # the tolerance, moving slower than settle_speed [m/s], for settle_time [s].
      settle_speed: 0.02
      settle_time: 0.5
      # trajectory_node also refuses a goal or mission on which the loss of any single
      # actuator would leave the payload beyond capacity (docs/capacity.md).
      require_fault_tolerance: false

    capacity:
      # Disturbance box half widths [FX, FY, FZ, MX, MY, MZ] [N, N m]: the pre-flight check
      # (trajectory_node, `hct-rov check-mission`) and the live capacity (allocator_node) hold
      # every corner of it besides the payload (docs/capacity.md).  # assumed
      margin: [10.0, 10.0, 10.0, 2.0, 2.0, 2.0]

    safety:
      # The supervisor (docs/faults.md), on the capacity model with `capacity.margin`: an
      # object beyond the capacity of the healthy actuators is refused at the grasp and let
      # go of while carrying ("release"); "hold" never does: the mission is abandoned and
      # the pose held with what is left (the paper's controller).
      overload_response: release
      # Cable floor in hct mode [N], above health.cable_min_command, so that a cable that
      # breaks on the way down is found before the grasp (at 5 N it is not: its load cell
      # reads noise), and one that breaks under a light object is found at once.
      proof_tension: 25.0
      # Cable floor while the IMU is out of the estimate [N]: taut cables give the
      # kinetostatics the orientation.
      imu_out_tension: 50.0
      # While an object is held, its capacity is re-checked this often, and on a fault [s].
      check_period: 1.0
      # A held object whose estimated mass stays under this share of the expected one for
      # drop_time [s] has fallen off (a light one leaves the cables taut).
      drop_fraction: 0.3
      drop_time: 1.0

    control:
      # PD on the SE(3) pose error, acceleration gains per world axis [x y z rx ry rz]:
      # critically damped at 3 rad/s.  # assumed
      kp: [9.0, 9.0, 9.0, 9.0, 9.0, 9.0]     # [1/s^2]
      kd: [6.0, 6.0, 6.0, 6.0, 6.0, 6.0]     # [1/s]
      # The pose error asks for at most these speeds: far from the reference (a restart
      # mid-move) the vehicle comes back at the planner's limits.  # assumed
      max_approach_speed: 0.1                # [m/s]
      max_approach_rate: 0.2                 # [rad/s]
      # The winches' pay-out speed: a reference twist that would move a cable faster (the
      # approach's speeds added) is scaled down to it (the mock's sim.winch_max_speed).
      max_cable_speed: 0.5                   # [m/s]
      # The world-aware controller (docs/simulation.md).
      # Disturbance observer (the wrench the model does not explain, fed forward).
      disturbance_bandwidth: 2.0             # [rad/s]; 0: off (the paper's PD alone)
      # Weigh hold: drums locked while a payload's weight transfers and this long after;
      # the weighed mass replaces the plan's (a prior). false: fly on the plan's.
      weigh_payload: true
      weigh_settle: 0.5                      # [s]

    allocation:
      cable_weight: 1.0        # H diagonal per cable
      thruster_weight: 100.0   # H diagonal per thruster: the cables carry the load
      slack_weight: 1.0e+8      # rho: price of wrench error
      slack_weight_best_effort: 1.0e+5
      smoothing_weight: 0.0    # lambda: pull toward the previous solution
      wrench_tolerance: 1.0e-3 # [N, N m]

    health:
      # The actuator monitor (docs/faults.md); read at start-up only.
      detection_time: 0.1            # disagreement this long declares a failure [s]
      cable_min_command: 20.0        # a cable commanded less is not judged [N]
      cable_loss_fraction: 0.2       # a cable reading under this share of its command: lost
      thrust_tolerance: 1.5          # thrust disagreement tolerated [N], plus ...
      thrust_tolerance_fraction: 0.2 # ... this share of the expected force
      thrust_settle_time: 0.1        # a thruster waits this much longer [s]
      thruster_time_constant: 0.05   # the T200's spin-up lag the telemetry follows [s]
      abort_time: 0.5                # degraded and short of the wrench this long: abandon [s]
      abort_force_tolerance: 5.0     # short only by more than this on a force axis [N] ...
      abort_moment_tolerance: 1.0    # ... or on a moment axis [N m]
      abort_position_error: 0.05     # ... or by any amount this far off track [m]
      arming_time: 1.0               # after a safe hold or a driver outage, no judging [s]
      telemetry_latency: 0.25        # a sample may answer a command this old [s]
      max_gap: 0.05                  # samples or commands further apart: a gap [s] (> telemetry period)
      sample_timeout: 0.3            # a sample older than this is no evidence [s]
      take_up_time: 2.0              # a cable out of slack is judged once taut, or after this [s]
      retest_time: 5.0               # a failed thruster is put on trial after this, doubling [s]
      recovery_time: 1.0             # consistent this long on trial: back in the allocation [s]
      thruster_probe_force: 4.0      # a thruster on trial is held near this force [N]

    esc:
      # Thrust -> ESC pulse width for a real T200 driver (hct_rov_control/esc.py).
      # assumed placeholder, NOT T200 data: replace with Blue Robotics' published curve at
      # your supply voltage.
      force_N: [-70.0, 0.0, 0.0, 60.0]
      pwm_us: [1100.0, 1475.0, 1525.0, 1900.0]

    state_filter:
      # estimator_node flies on a Kalman filter fusing the kinetostatic pose, the IMU's rate
      # and the dynamics (docs/simulation.md); false: the kinetostatic
      # pose and its differenced, low-passed twist (`twist_cutoff`).
      enabled: true

    sim:
      dt: 0.001                # plant step [s] (1 kHz)
      control_rate: 100.0      # in-process control loop [Hz]
      settle_time: 5.0         # simulated after the mission [s]
      # Environment: the paper's simplifications (still water, no disturbance).
      current: [0.0, 0.0, 0.0]                          # [m/s], world
      disturbance: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]       # [N, N m], world
      wave_amplitude: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]    # [N, N m]
      wave_period: 4.0                                  # [s]
      floor_z: -0.5            # stiff floor for the body origin [m]  # assumed
      # Pool walls for the body origin [x_min, x_max, y_min, y_max] [m]: the frame's sides
      # less half the hull.  # assumed
      walls: [0.25, 2.95, 0.25, 4.17]
      # Box hull [length, width, height] [m] and its centre in base_link [m]: below the cable
      # attachments, just submerged at home; buoyancy falls as it breaches the surface
      # (environment.surface_height).  # assumed
      hull_size: [0.9, 0.9, 0.6]
      hull_center: [0.0, 0.0, -0.31]
      # The water's damping on the plant, body axes: linear [N s/m, N m s/rad] and quadratic
      # [N s^2/m^2, N m s^2/rad^2], of the order of a BlueROV2 Heavy scaled to 76 kg. The
      # controller's model (vehicle.damping_*) neglects it, as the paper does.  # assumed
      damping_linear: [20.0, 25.0, 30.0, 4.0, 4.0, 3.0]
      damping_quadratic: [120.0, 150.0, 180.0, 8.0, 8.0, 6.0]
      # Actuators.  # assumed (no T200 or winch data in the paper)
      thruster_time_constant: 0.05   # [s]
      thruster_deadband: 0.5         # [N]
      cable_axial_stiffness: 1.2e+6   # EA [N], 4 mm Dyneema-like
      cable_damping_ratio: 0.02
      winch_bandwidth: 20.0          # tension/length loop [Hz]
      winch_max_speed: 0.5           # [m/s]
      winch_max_acceleration: 2.0    # [m/s^2]
      winch_slack_margin: 0.2        # [m]
      # A driven drum (tension or length mode) yields at tension_max (1 + winch_overload),
      # its peak torque; a holding brake slips at tension_max. These drives are current-
      # limited at the cable's rating, as the brakes are: no true tension passes it. (With
      # 25 % of headroom, a winch slipping under 250 kg let the other three yield at
      # 1.25 kN and drop the vehicle 0.27 m, which then rose at 0.44 m/s once let go of.)
      winch_overload: 0.0
      noise:  # standard deviations  # assumed
        encoder_resolution: 1.5e-4   # [m] per count
        encoder_noise: 1.0e-4        # [m]
        load_cell_noise: 2.0         # [N], 0.2 % of 1 kN
        load_cell_bias: 0.0          # [N]
        imu_angle_noise: 1.75e-3     # [rad], 0.1 deg
        imu_rate_noise: 2.0e-3       # [rad/s]
        depth_noise: 2.0e-3          # [m]
        seed: 1
